#include "server/event_hub.h"

#include <spdlog/spdlog.h>

#include "engine/core/error.h"
#include "engine/store/store.h"

namespace okrobot::server {

namespace {
bool ephemeral(const std::string& topic) { return topic == "robot" || topic.rfind("robot/", 0) == 0; }
}  // namespace

EventHub::EventHub(store::Store* store, int ring_size) : store_(store), ring_size_(static_cast<std::size_t>(ring_size)) {
  if (store_)
    for (const auto& [topic, seq] : store_->lastSeqs()) topics_[topic].seq = seq;
}

bool EventHub::validTopic(const std::string& topic) {
  if (topic.empty() || topic.size() > 128) return false;
  std::string body = topic;
  if (body.size() > 2 && body.compare(body.size() - 2, 2, "/*") == 0) body.resize(body.size() - 2);
  for (char c : body)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '/' || c == '-')) return false;
  return !body.empty() && body.front() != '/' && body.back() != '/';
}

Message EventHub::frame(const std::string& topic, std::int64_t seq, double time, const std::string& data_json) {
  // Assembled by hand so stored payload text is sent byte for byte.
  std::string text = R"({"op":"event","topic":)" + nlohmann::json(topic).dump() + ",\"seq\":" + std::to_string(seq) +
                     ",\"time\":" + nlohmann::json(time).dump() + ",\"data\":" + data_json + "}";
  return std::make_shared<const std::string>(std::move(text));
}

bool EventHub::matches(const std::set<std::string>& patterns, const std::string& topic) {
  if (patterns.count(topic)) return true;
  for (const auto& pattern : patterns) {
    if (pattern.size() > 2 && pattern.compare(pattern.size() - 2, 2, "/*") == 0 &&
        topic.compare(0, pattern.size() - 1, pattern, 0, pattern.size() - 1) == 0)
      return true;
  }
  return false;
}

std::int64_t EventHub::publish(const std::string& topic, const nlohmann::json& data) {
  const double time = store::nowSeconds();
  const std::string data_json = data.dump();
  std::lock_guard lock(mutex_);
  auto& state = topics_[topic];
  const std::int64_t seq = ++state.seq;
  if (store_ && !ephemeral(topic)) {
    try {
      store_->appendEvent({topic, seq, time, data_json});
      if (++published_since_trim_ >= 1000) {
        store_->trimEvents(static_cast<int>(ring_size_) * 10);
        published_since_trim_ = 0;
      }
    } catch (const Error& e) {
      spdlog::warn("event {}#{} not persisted: {}", topic, seq, e.what());
    }
  }
  auto message = frame(topic, seq, time, data_json);
  state.ring.emplace_back(seq, message);
  while (state.ring.size() > ring_size_) state.ring.pop_front();
  for (auto it = subscriptions_.begin(); it != subscriptions_.end();) {
    auto subscriber = it->second.subscriber.lock();
    if (!subscriber) {
      it = subscriptions_.erase(it);
      continue;
    }
    if (matches(it->second.topics, topic)) subscriber->deliver(message);
    ++it;
  }
  return seq;
}

std::map<std::string, std::int64_t> EventHub::subscribe(const std::shared_ptr<EventSubscriber>& subscriber,
                                                        const std::vector<std::string>& topics,
                                                        const std::map<std::string, std::int64_t>& since) {
  std::map<std::string, std::int64_t> current;
  std::lock_guard lock(mutex_);
  auto& subscription = subscriptions_[subscriber.get()];
  subscription.subscriber = subscriber;
  for (const auto& topic : topics) {
    subscription.topics.insert(topic);
    const auto& state = topics_[topic];
    current[topic] = state.seq;
    const auto from = since.find(topic);
    if (from == since.end() || from->second >= state.seq) continue;
    std::int64_t after = from->second;
    // Older than the ring: replay from the store first (persisted topics only).
    const std::int64_t ring_first = state.ring.empty() ? state.seq + 1 : state.ring.front().first;
    if (after + 1 < ring_first && store_ && !ephemeral(topic)) {
      for (const auto& row : store_->eventsAfter(topic, after, static_cast<int>(ring_first - after - 1))) {
        subscriber->deliver(frame(row.topic, row.seq, row.time, row.data_json));
        after = row.seq;
      }
    }
    for (const auto& [seq, message] : state.ring)
      if (seq > after) subscriber->deliver(message);
  }
  return current;
}

void EventHub::unsubscribe(const std::shared_ptr<EventSubscriber>& subscriber, const std::vector<std::string>& topics) {
  std::lock_guard lock(mutex_);
  const auto it = subscriptions_.find(subscriber.get());
  if (it == subscriptions_.end()) return;
  for (const auto& topic : topics) it->second.topics.erase(topic);
}

void EventHub::remove(const EventSubscriber* subscriber) {
  std::lock_guard lock(mutex_);
  subscriptions_.erase(subscriber);
}

std::int64_t EventHub::lastSeq(const std::string& topic) const {
  std::lock_guard lock(mutex_);
  const auto it = topics_.find(topic);
  return it == topics_.end() ? 0 : it->second.seq;
}

std::size_t EventHub::subscriberCount() const {
  std::lock_guard lock(mutex_);
  return subscriptions_.size();
}

}  // namespace okrobot::server
