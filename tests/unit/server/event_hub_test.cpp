#include "server/event_hub.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "engine/store/store.h"

namespace okrobot::server {
namespace {

struct Recorder : EventSubscriber {
  void deliver(const Message& message) override { frames.push_back(nlohmann::json::parse(*message)); }
  std::vector<std::int64_t> seqs() const {
    std::vector<std::int64_t> out;
    for (const auto& f : frames) out.push_back(f["seq"].get<std::int64_t>());
    return out;
  }
  std::vector<nlohmann::json> frames;
};

TEST(EventHub, SeqIsPerTopicAndFramesAreWellFormed) {
  EventHub hub(nullptr, 16);
  EXPECT_EQ(hub.publish("jobs", {{"a", 1}}), 1);
  EXPECT_EQ(hub.publish("jobs", {{"a", 2}}), 2);
  EXPECT_EQ(hub.publish("maps/m1", {{"b", 1}}), 1);
  auto rec = std::make_shared<Recorder>();
  hub.subscribe(rec, {"jobs"}, {{"jobs", 0}});
  ASSERT_EQ(rec->frames.size(), 2u);
  EXPECT_EQ(rec->frames[0]["op"], "event");
  EXPECT_EQ(rec->frames[0]["topic"], "jobs");
  EXPECT_EQ(rec->frames[1]["data"]["a"], 2);
}

TEST(EventHub, ResumeFromRingHasNoGapNoDuplicate) {
  EventHub hub(nullptr, 16);
  for (int i = 0; i < 10; ++i) hub.publish("jobs", {{"i", i}});
  auto rec = std::make_shared<Recorder>();
  auto seqs = hub.subscribe(rec, {"jobs"}, {{"jobs", 7}});
  EXPECT_EQ(seqs["jobs"], 10);
  hub.publish("jobs", {{"i", 10}});
  EXPECT_EQ(rec->seqs(), (std::vector<std::int64_t>{8, 9, 10, 11}));
}

TEST(EventHub, RingIsBoundedAndStoreFillsTheGap) {
  const auto dir = std::filesystem::temp_directory_path() / store::newId("okrobot-hub");
  std::filesystem::create_directories(dir);
  {
    store::Store db((dir / "db").string());
    EventHub hub(&db, 16);
    for (int i = 0; i < 100; ++i) hub.publish("jobs", {{"i", i}});
    auto rec = std::make_shared<Recorder>();
    hub.subscribe(rec, {"jobs"}, {{"jobs", 10}});
    ASSERT_EQ(rec->frames.size(), 90u);
    EXPECT_EQ(rec->seqs().front(), 11);
    EXPECT_EQ(rec->seqs().back(), 100);
    for (std::size_t i = 1; i < rec->frames.size(); ++i) EXPECT_EQ(rec->seqs()[i], rec->seqs()[i - 1] + 1);
  }
  {
    // After a restart seq continues from the store.
    store::Store db((dir / "db").string());
    EventHub hub(&db, 16);
    EXPECT_EQ(hub.lastSeq("jobs"), 100);
    EXPECT_EQ(hub.publish("jobs", {}), 101);
  }
  std::filesystem::remove_all(dir);
}

TEST(EventHub, RobotTopicsAreNotPersisted) {
  const auto dir = std::filesystem::temp_directory_path() / store::newId("okrobot-hub");
  std::filesystem::create_directories(dir);
  store::Store db((dir / "db").string());
  EventHub hub(&db, 16);
  hub.publish("robot", {{"battery", 0.9}});
  hub.publish("jobs", {});
  EXPECT_TRUE(db.eventsAfter("robot", 0, 10).empty());
  EXPECT_EQ(db.eventsAfter("jobs", 0, 10).size(), 1u);
  std::filesystem::remove_all(dir);
}

TEST(EventHub, WildcardsUnsubscribeAndExpiredSubscribers) {
  EventHub hub(nullptr, 16);
  auto rec = std::make_shared<Recorder>();
  hub.subscribe(rec, {"maps/*"}, {});
  hub.publish("maps/a", {});
  hub.publish("maps/b", {});
  hub.publish("mapsx", {});
  hub.publish("jobs", {});
  EXPECT_EQ(rec->frames.size(), 2u);
  hub.unsubscribe(rec, {"maps/*"});
  hub.publish("maps/a", {});
  EXPECT_EQ(rec->frames.size(), 2u);
  {
    auto gone = std::make_shared<Recorder>();
    hub.subscribe(gone, {"jobs"}, {});
  }
  hub.publish("jobs", {});  // the expired subscriber is pruned, not called
  EXPECT_EQ(hub.subscriberCount(), 1u);
  hub.remove(rec.get());
  EXPECT_EQ(hub.subscriberCount(), 0u);
}

TEST(EventHub, TopicNames) {
  EXPECT_TRUE(EventHub::validTopic("jobs"));
  EXPECT_TRUE(EventHub::validTopic("maps/map_1f2e"));
  EXPECT_TRUE(EventHub::validTopic("maps/*"));
  EXPECT_FALSE(EventHub::validTopic(""));
  EXPECT_FALSE(EventHub::validTopic("Jobs"));
  EXPECT_FALSE(EventHub::validTopic("/jobs"));
  EXPECT_FALSE(EventHub::validTopic("a b"));
  EXPECT_FALSE(EventHub::validTopic(std::string(200, 'a')));
}

}  // namespace
}  // namespace okrobot::server
