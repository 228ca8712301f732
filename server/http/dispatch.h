#pragma once
/// The request path without sockets: build a `Request` from a parsed header (validating the
/// target, query, headers and Host), decide where it goes (a route, a static file, the WebSocket
/// endpoint, or an early problem), and run a route's handler with every exception turned into a
/// problem+json reply. HttpSession drives it over a socket; the fuzz target drives it in memory.

#include <utility>  // before Asio headers (Boost 1.74 with g++ 12)

#include <boost/beast/http/message.hpp>
#include <optional>
#include <string>

#include "server/http/router.h"
#include "server/http/types.h"

namespace okrobot::server {

class Server;

/// Fill `request` (method, target, path, query, headers, request_id) from `header`. Returns a
/// problem Response (400) when the request must be refused before routing: a target that is not
/// origin-form, a path with NUL/control characters or `.`/`..` segments, invalid UTF-8 in the
/// path, a query parameter or a header value, or a missing/duplicate Host on HTTP/1.1.
std::optional<Response> buildRequest(const boost::beast::http::request_header<>& header, Request& request);

/// Where a request goes once its header is read.
struct Dispatch {
  enum class Kind {
    respond,    ///< answer with `response` now; the body (if any) was not read
    invoke,     ///< read the body as `route` wants it, then call invokeHandler
    websocket,  ///< hand the connection to the WebSocket session (auth already checked)
  };
  Kind kind = Kind::respond;
  Response response{};
  const Route* route = nullptr;
  std::string route_name = "unmatched";  ///< for metrics: the route pattern, "static" or "unmatched"
};

/// Route `request` (its params are filled in for Kind::invoke). `upgrade` is true for a
/// WebSocket upgrade request.
Dispatch dispatchRequest(Server& server, Request& request, bool upgrade);

/// Run `route`'s handler for `request`. Whatever it throws (Error, std::exception, anything)
/// becomes a problem+json reply (500 for non-Error exceptions, logged) unless it already replied.
void invokeHandler(const Route& route, Request& request, const Reply& reply);

/// The label a request's method gets in metrics and logs: the method for the ones HTTP and
/// WebDAV define, "other" for anything else (so clients cannot grow the metric set).
const char* methodLabel(const std::string& method);

/// `text` with ASCII letters in lower case (header names, header values compared case-insensitively).
std::string asciiLower(std::string_view text);

/// True when `authorization_header` is "Bearer <t>" for a configured token (constant-time).
bool tokenAccepted(const Server& server, const std::string& authorization_header);

/// True when the request may use /api/v1 (tokens configured and presented, or auth not needed).
bool requestAuthorized(const Server& server, const Request& request);

/// True when a WebSocket upgrade may proceed: requestAuthorized, or a `bearer.<token>` subprotocol
/// naming a configured token, or a `ticket.<t>` subprotocol redeeming a ticket (it is used up).
bool upgradeAuthorized(Server& server, const Request& request);

}  // namespace okrobot::server
