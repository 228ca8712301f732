#pragma once
/// Topic-based event fan-out for WebSocket clients. Each topic has its own `seq` (1, 2, ...,
/// continuing across restarts for persisted topics), a bounded in-memory ring for resume, and the
/// store's events table behind the ring. Thread-safe.
///
/// Locking: the hub mutex guards only memory (seqs, rings, subscriptions) and is never held
/// across a store read or write. Publishing assigns the seq under the lock, then one publisher at
/// a time (the flush lock) writes every pending event in one transaction and only then delivers
/// them, in seq order, so a client never sees an event that a crash could take back and a burst
/// costs one commit. Subscribers that resume from far back read the store outside the lock.

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace okrobot::store {
class Store;
}

namespace okrobot::server {

/// A message ready to send: the serialized `{"op":"event",...}` frame.
using Message = std::shared_ptr<const std::string>;

class EventSubscriber {
 public:
  virtual ~EventSubscriber() = default;
  /// Enqueue `message` and return at once; never call back into the hub. May be called from any
  /// thread, with or without the hub's lock held.
  virtual void deliver(const Message& message) = 0;
};

class EventHub {
 public:
  /// `store` may be null (no persistence). `ring_size` events are kept in memory per topic.
  EventHub(store::Store* store, int ring_size);

  /// Publish `data` on `topic`; returns its seq. Topics starting with "robot" are ephemeral
  /// (not persisted: telemetry), all others are written to the store before delivery.
  std::int64_t publish(const std::string& topic, const nlohmann::json& data);

  /// Subscribe `subscriber` to `topics` (exact names, or "prefix/*" for every topic under prefix).
  /// For each exact topic with an entry in `since`, the events with seq > since are delivered
  /// first (from the ring, or from the store if the ring no longer has them), then live events,
  /// with no gap and no duplicate. Returns the topics' current seqs. Subscribing to a topic that
  /// has no events allocates nothing in the hub beyond the subscriber's own topic set.
  std::map<std::string, std::int64_t> subscribe(const std::shared_ptr<EventSubscriber>& subscriber,
                                                const std::vector<std::string>& topics,
                                                const std::map<std::string, std::int64_t>& since);
  void unsubscribe(const std::shared_ptr<EventSubscriber>& subscriber, const std::vector<std::string>& topics);
  /// Forget `subscriber` entirely (connection closed).
  void remove(const EventSubscriber* subscriber);

  std::int64_t lastSeq(const std::string& topic) const;
  std::size_t subscriberCount() const;
  /// Topics the hub holds state for (those that have had events).
  std::size_t topicCount() const;
  /// Topics `subscriber` is subscribed to.
  std::size_t subscriptionCount(const EventSubscriber* subscriber) const;

  /// A topic name must be 1..128 chars of [a-z0-9_/-], optionally ending in "/*".
  static bool validTopic(const std::string& topic);

 private:
  struct Topic {
    std::int64_t seq = 0;        ///< last seq handed out
    std::int64_t delivered = 0;  ///< last seq persisted and delivered (ring holds up to here)
    std::deque<std::pair<std::int64_t, Message>> ring;
  };
  struct Subscription {
    std::weak_ptr<EventSubscriber> subscriber;
    std::set<std::string> topics;
  };
  struct Pending {
    std::string topic;
    std::int64_t seq;
    double time;
    std::string data_json;
  };
  void flush();
  static bool matches(const std::set<std::string>& patterns, const std::string& topic);
  static Message frame(const std::string& topic, std::int64_t seq, double time, const std::string& data_json);

  store::Store* store_;
  std::size_t ring_size_;
  mutable std::mutex mutex_;  // memory only, never held across I/O
  std::mutex flush_mutex_;    // one flush (persist + deliver) at a time, so delivery keeps seq order
  std::map<std::string, Topic> topics_;
  std::map<const EventSubscriber*, Subscription> subscriptions_;
  std::vector<Pending> pending_;
  std::int64_t published_since_trim_ = 0;
};

}  // namespace okrobot::server
