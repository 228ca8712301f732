// libFuzzer target for the WebSocket client protocol: any text message must get JSON replies
// (pong, subscribed, unsubscribed or error), never a crash or an exception (ASan + UBSan).
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <memory>
#include <string>

#include "server/event_hub.h"
#include "server/http/ws_protocol.h"

namespace {

using namespace okrobot::server;

class CountingSubscriber : public EventSubscriber {
 public:
  void deliver(const Message& message) override {
    if (!nlohmann::json::accept(*message)) std::abort();
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static EventHub hub(nullptr, 16);
  static int published = [] {
    hub.publish("jobs", {{"event", "seed"}});
    hub.publish("scans", {{"event", "seed"}});
    return 2;
  }();
  (void)published;
  auto subscriber = std::make_shared<CountingSubscriber>();
  const std::string text(reinterpret_cast<const char*>(data), size);
  int replies = 0;
  handleClientMessage(text, hub, subscriber, [&](Message reply) {
    ++replies;
    if (!nlohmann::json::accept(*reply)) std::abort();
  });
  if (replies != 1) std::abort();  // every message gets exactly one answer
  hub.remove(subscriber.get());
  return 0;
}
