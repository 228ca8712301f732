#pragma once
/// The WebSocket client protocol without sockets (api/events.md): one client text message in,
/// replies out. WsSession calls it for every message it reads; the fuzz target calls it directly.

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

#include "server/event_hub.h"

namespace okrobot::server {

/// Limits a client's messages are held to.
struct WsProtocolLimits {
  std::size_t max_topics_per_client = 64;  ///< subscriptions one connection may hold at once
  int max_json_depth = 8;                  ///< nesting of a client message
};

/// Handle one client message: `{"op":"ping"}`, `{"op":"subscribe","topics":[...],"since":...}` or
/// `{"op":"unsubscribe","topics":[...]}`. Replies (`pong`, `subscribed`, `unsubscribed`, `error`)
/// go to `send` before this returns; subscribe/unsubscribe act on `hub` for `subscriber`. Never
/// throws for any input: malformed messages get an `error` reply naming the field.
void handleClientMessage(const std::string& text, EventHub& hub, const std::shared_ptr<EventSubscriber>& subscriber,
                         const std::function<void(Message)>& send, const WsProtocolLimits& limits = {});

}  // namespace okrobot::server
