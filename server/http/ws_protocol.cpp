#include "server/http/ws_protocol.h"

#include <limits>

#include "engine/core/error.h"
#include "engine/core/json_io.h"

namespace okrobot::server {

namespace {

Message text(const nlohmann::json& value) { return std::make_shared<const std::string>(dumpJson(value)); }

// A refusal of one message: becomes an {"op":"error"} reply.
struct Refusal {
  std::string field;
  std::string detail;
};

std::vector<std::string> topicsOf(const nlohmann::json& message, std::size_t max_topics) {
  const auto it = message.find("topics");
  if (it == message.end() || !it->is_array() || it->empty())
    throw Refusal{"topics", "topics must be a non-empty array of topic names"};
  if (it->size() > max_topics)
    throw Refusal{"topics", "at most " + std::to_string(max_topics) + " topics per message"};
  std::vector<std::string> topics;
  for (const auto& topic : *it) {
    if (!topic.is_string() || !EventHub::validTopic(topic.get_ref<const std::string&>()))
      throw Refusal{"topics", "invalid topic " + quoteInput(topic.is_string() ? topic.get_ref<const std::string&>()
                                                                               : dumpJson(topic))};
    topics.push_back(topic.get<std::string>());
  }
  return topics;
}

std::int64_t seqOf(const nlohmann::json& value, const std::string& field) {
  // Integers only, in int64 range: 2^63 must not wrap to a negative seq.
  if (value.is_number_unsigned()) {
    if (value.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
      throw Refusal{field, field + " is out of range"};
    return static_cast<std::int64_t>(value.get<std::uint64_t>());
  }
  if (value.is_number_integer()) {
    if (value.get<std::int64_t>() < 0) throw Refusal{field, field + " must be >= 0"};
    return value.get<std::int64_t>();
  }
  throw Refusal{field, field + " must be an integer seq"};
}

}  // namespace

void handleClientMessage(const std::string& raw, EventHub& hub, const std::shared_ptr<EventSubscriber>& subscriber,
                         const std::function<void(Message)>& send, const WsProtocolLimits& limits) {
  try {
    nlohmann::json message;
    try {
      message = parseJsonBounded(raw, "message", {.max_bytes = 64 * 1024, .max_depth = limits.max_json_depth});
    } catch (const Error& e) {
      throw Refusal{"", e.what()};
    }
    if (!message.is_object()) throw Refusal{"", "a message must be a JSON object with an op"};
    const auto op_it = message.find("op");
    if (op_it == message.end() || !op_it->is_string())
      throw Refusal{"op", "op must be a string: subscribe, unsubscribe or ping"};
    const std::string& op = op_it->get_ref<const std::string&>();
    if (op == "ping") return send(text({{"op", "pong"}}));
    if (op != "subscribe" && op != "unsubscribe")
      throw Refusal{"op", "op must be subscribe, unsubscribe or ping, got " + quoteInput(op)};
    const auto topics = topicsOf(message, limits.max_topics_per_client);
    if (op == "unsubscribe") {
      hub.unsubscribe(subscriber, topics);
      return send(text({{"op", "unsubscribed"}, {"topics", topics}}));
    }
    std::map<std::string, std::int64_t> since;
    if (const auto s = message.find("since"); s != message.end()) {
      if (s->is_object()) {
        for (const auto& [topic, seq] : s->items()) since[topic] = seqOf(seq, "since." + topic);
      } else if (s->is_number()) {
        const auto seq = seqOf(*s, "since");
        for (const auto& topic : topics) since[topic] = seq;
      } else {
        throw Refusal{"since", "since must be a seq number or an object {topic: seq}"};
      }
    }
    std::size_t held = hub.subscriptionCount(subscriber.get());
    if (held + topics.size() > limits.max_topics_per_client)
      throw Refusal{"topics", "a connection may hold at most " + std::to_string(limits.max_topics_per_client) +
                                  " subscriptions (it holds " + std::to_string(held) + ")"};
    // The ack is sent before the backlog: backlog deliveries are posted to the session's strand and
    // run after this handler returns, while `send` enqueues at once.
    const auto seqs = hub.subscribe(subscriber, topics, since);
    send(text({{"op", "subscribed"}, {"topics", topics}, {"seq", seqs}}));
  } catch (const Refusal& refusal) {
    nlohmann::json reply = {{"op", "error"}, {"code", "invalid_argument"}, {"detail", refusal.detail}};
    if (!refusal.field.empty()) reply["field"] = refusal.field;
    send(text(reply));
  }
}

}  // namespace okrobot::server
