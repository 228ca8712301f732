// GET /api/v1/events: the WebSocket endpoint, routed like any other route (the session hands an
// Upgrade on it to a WebSocket session; see server/http/ws_protocol.h for the protocol).
#include "engine/core/error.h"
#include "server/http/problem.h"
#include "server/server.h"

namespace okrobot::server {

void addEventRoutes(Services& services) {
  services.router.add({.method = "GET", .pattern = "/api/v1/events", .handler = [](Request& request, Reply reply) {
                         Response r = problemResponse(Code::invalid_argument,
                                                      "this is the WebSocket endpoint: send an Upgrade: websocket "
                                                      "request (see api/events.md)",
                                                      "Upgrade", request.path, request.request_id);
                         r.header("Upgrade", "websocket");
                         reply(std::move(r));
                       },
                       .websocket = true});
}

}  // namespace okrobot::server
