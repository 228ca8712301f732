#include "server/http/ws_protocol.h"

#include <gtest/gtest.h>

namespace okrobot::server {
namespace {

class Collector : public EventSubscriber {
 public:
  void deliver(const Message& message) override { received.push_back(*message); }
  std::vector<std::string> received;
};

std::vector<nlohmann::json> run(EventHub& hub, const std::shared_ptr<Collector>& subscriber, const std::string& text) {
  std::vector<nlohmann::json> replies;
  handleClientMessage(text, hub, subscriber, [&](Message m) { replies.push_back(nlohmann::json::parse(*m)); });
  return replies;
}

TEST(WsProtocol, NonStringOpsAreErrorsNotCrashes) {
  EventHub hub(nullptr, 8);
  auto client = std::make_shared<Collector>();
  for (const char* text : {R"({"op":5})", R"({"op":null})", R"({"op":{}})", "[]", "7", "", "{", "\xff"}) {
    const auto replies = run(hub, client, text);
    ASSERT_EQ(replies.size(), 1u) << text;
    EXPECT_EQ(replies[0]["op"], "error") << text;
  }
  EXPECT_EQ(run(hub, client, R"({"op":"ping"})")[0]["op"], "pong");
}

TEST(WsProtocol, SinceMustBeANonNegativeInt64) {
  EventHub hub(nullptr, 8);
  auto client = std::make_shared<Collector>();
  for (const char* since : {"9223372036854775808", "-1", "1.5", "\"3\""}) {
    const auto replies = run(hub, client, std::string(R"({"op":"subscribe","topics":["jobs"],"since":)") + since + "}");
    ASSERT_EQ(replies.size(), 1u);
    EXPECT_EQ(replies[0]["op"], "error") << since;
    EXPECT_EQ(replies[0]["field"].get<std::string>().substr(0, 5), "since") << since;
  }
}

TEST(WsProtocol, SubscriptionsPerClientAreCappedAndUnusedTopicsCostNothing) {
  EventHub hub(nullptr, 8);
  auto client = std::make_shared<Collector>();
  nlohmann::json topics = nlohmann::json::array();
  for (int i = 0; i < 64; ++i) topics.push_back("t" + std::to_string(i));
  EXPECT_EQ(run(hub, client, nlohmann::json({{"op", "subscribe"}, {"topics", topics}}).dump())[0]["op"], "subscribed");
  const auto more = run(hub, client, R"({"op":"subscribe","topics":["t64"]})");
  EXPECT_EQ(more[0]["op"], "error");
  EXPECT_EQ(hub.topicCount(), 0u);  // subscribing allocated no topic state
  hub.remove(client.get());
  EXPECT_EQ(hub.subscriberCount(), 0u);
}

TEST(WsProtocol, ResumeDeliversTheBacklogAfterTheAck) {
  EventHub hub(nullptr, 8);
  for (int i = 0; i < 3; ++i) hub.publish("jobs", {{"i", i}});
  auto client = std::make_shared<Collector>();
  const auto replies = run(hub, client, R"({"op":"subscribe","topics":["jobs"],"since":1})");
  ASSERT_EQ(replies.size(), 1u);
  EXPECT_EQ(replies[0]["seq"]["jobs"], 3);
  ASSERT_EQ(client->received.size(), 2u);
  EXPECT_EQ(nlohmann::json::parse(client->received[0])["seq"], 2);
  EXPECT_EQ(nlohmann::json::parse(client->received[1])["seq"], 3);
}

}  // namespace
}  // namespace okrobot::server
