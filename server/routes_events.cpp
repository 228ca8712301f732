// GET /api/v1/events: the WebSocket endpoint, routed like any other route (the session hands an
// Upgrade on it to a WebSocket session; see server/http/ws_protocol.h for the protocol), and
// POST /api/v1/events/ticket, the single-use ticket browsers open it with (server/http/ws_auth.h).
#include "engine/core/error.h"
#include "server/http/problem.h"
#include "server/http/ws_auth.h"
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

  // A single-use ticket for browsers, which cannot set Authorization on the upgrade (ws_auth.h).
  services.router.add({.method = "POST", .pattern = "/api/v1/events/ticket", .handler = [&services](Request&, Reply reply) {
                         const std::string ticket = services.tickets.issue();
                         Response r = Response::json({{"ticket", ticket},
                                                      {"expires_in_s", services.tickets.ttlSeconds()},
                                                      {"subprotocols", {std::string(kEventsSubprotocol), std::string(kTicketSubprotocolPrefix) + ticket}}},
                                                     201);
                         r.header("Cache-Control", "no-store");
                         reply(std::move(r));
                       }});
}

}  // namespace okrobot::server
