#include "server/event_hub.h"

#include <spdlog/spdlog.h>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/store/store.h"

namespace okrobot::server {

namespace {
bool ephemeral(const std::string& topic) { return topic == "robot" || topic.rfind("robot/", 0) == 0; }
}  // namespace

EventHub::EventHub(store::Store* store, int ring_size) : store_(store), ring_size_(static_cast<std::size_t>(ring_size)) {
  if (store_)
    for (const auto& [topic, seq] : store_->lastSeqs()) topics_[topic].seq = topics_[topic].delivered = seq;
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
  std::string text = R"({"op":"event","topic":)" + dumpJson(topic) + ",\"seq\":" + std::to_string(seq) +
                     ",\"time\":" + dumpJson(time) + ",\"data\":" + data_json + "}";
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
  std::string data_json = dumpJson(data);
  std::int64_t seq = 0;
  {
    std::lock_guard lock(mutex_);
    seq = ++topics_[topic].seq;
    pending_.push_back({topic, seq, time, std::move(data_json)});
  }
  flush();
  return seq;
}

void EventHub::flush() {
  std::lock_guard flushing(flush_mutex_);
  std::vector<Pending> batch;
  {
    std::lock_guard lock(mutex_);
    batch.swap(pending_);
  }
  if (batch.empty()) return;  // another publisher's flush took ours
  if (store_) {
    std::vector<store::EventRow> rows;
    for (const auto& p : batch)
      if (!ephemeral(p.topic)) rows.push_back({p.topic, p.seq, p.time, p.data_json});
    try {
      store_->appendEvents(rows);
      published_since_trim_ += static_cast<std::int64_t>(rows.size());
      if (published_since_trim_ >= 1000) {
        store_->trimEvents(static_cast<int>(ring_size_) * 10);
        published_since_trim_ = 0;
      }
    } catch (const Error& e) {
      spdlog::warn("{} events not persisted: {}", rows.size(), e.what());
    }
  }
  std::vector<std::pair<std::shared_ptr<EventSubscriber>, Message>> deliveries;
  {
    std::lock_guard lock(mutex_);
    for (const auto& p : batch) {
      auto message = frame(p.topic, p.seq, p.time, p.data_json);
      auto& state = topics_[p.topic];
      state.delivered = p.seq;
      state.ring.emplace_back(p.seq, message);
      while (state.ring.size() > ring_size_) state.ring.pop_front();
      for (auto it = subscriptions_.begin(); it != subscriptions_.end();) {
        auto subscriber = it->second.subscriber.lock();
        if (!subscriber) {
          it = subscriptions_.erase(it);
          continue;
        }
        if (matches(it->second.topics, p.topic)) deliveries.emplace_back(std::move(subscriber), message);
        ++it;
      }
    }
  }
  // Outside the hub lock; still under the flush lock, so batches arrive in seq order.
  for (const auto& [subscriber, message] : deliveries) subscriber->deliver(message);
}

std::map<std::string, std::int64_t> EventHub::subscribe(const std::shared_ptr<EventSubscriber>& subscriber,
                                                        const std::vector<std::string>& topics,
                                                        const std::map<std::string, std::int64_t>& since) {
  std::map<std::string, std::int64_t> current;
  // Old events the ring no longer has are read from the store without the lock, then the ring is
  // consulted again under it; repeat while the ring moved past what was read (rare: a burst of
  // more than ring_size events during the read).
  std::map<std::string, std::vector<store::EventRow>> from_store;
  for (int attempt = 0;; ++attempt) {
    std::map<std::string, std::pair<std::int64_t, std::int64_t>> to_read;  // topic -> (after, before)
    {
      std::lock_guard lock(mutex_);
      for (const auto& topic : topics) {
        const auto from = since.find(topic);
        const auto it = topics_.find(topic);
        if (from == since.end() || it == topics_.end() || ephemeral(topic) || !store_) continue;
        const Topic& state = it->second;
        std::int64_t after = from->second;
        const auto& read = from_store[topic];
        if (!read.empty()) after = std::max(after, read.back().seq);
        const std::int64_t ring_first = state.ring.empty() ? state.delivered + 1 : state.ring.front().first;
        if (after + 1 < ring_first) to_read[topic] = {after, ring_first};
      }
      if (to_read.empty() || attempt >= 8) {
        auto& subscription = subscriptions_[subscriber.get()];
        subscription.subscriber = subscriber;
        for (const auto& topic : topics) {
          subscription.topics.insert(topic);
          const auto it = topics_.find(topic);
          const std::int64_t delivered = it == topics_.end() ? 0 : it->second.delivered;
          current[topic] = delivered;
          const auto from = since.find(topic);
          if (from == since.end() || from->second >= delivered) continue;
          std::int64_t after = from->second;
          for (const auto& row : from_store[topic]) {
            if (row.seq <= after) continue;
            subscriber->deliver(frame(row.topic, row.seq, row.time, row.data_json));
            after = row.seq;
          }
          for (const auto& [seq, message] : it->second.ring)
            if (seq > after) subscriber->deliver(message);
        }
        return current;
      }
    }
    for (const auto& [topic, range] : to_read) {
      auto rows = store_->eventsAfter(topic, range.first, static_cast<int>(range.second - range.first - 1));
      auto& read = from_store[topic];
      read.insert(read.end(), rows.begin(), rows.end());
    }
  }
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

std::size_t EventHub::topicCount() const {
  std::lock_guard lock(mutex_);
  return topics_.size();
}

std::size_t EventHub::subscriptionCount(const EventSubscriber* subscriber) const {
  std::lock_guard lock(mutex_);
  const auto it = subscriptions_.find(subscriber);
  return it == subscriptions_.end() ? 0 : it->second.topics.size();
}

}  // namespace okrobot::server
