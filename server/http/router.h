#pragma once
/// Method + path-pattern routing. Patterns are literal segments and `{name}` parameters, with an
/// optional literal suffix inside a segment (`{n}.jpg`). A path that matches some route but not
/// the method gives 405 with an Allow list; no match at all gives 404.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "server/http/types.h"

namespace okrobot::server {

struct Route {
  std::string method{};
  std::string pattern{};            ///< e.g. "/api/v1/scans/{id}/frames/{n}.jpg"
  Handler handler{};                ///< for ordinary routes
  SinkFactory sink{};               ///< for streaming-body routes (handler unused)
  std::uint64_t max_body_bytes = 0; ///< 0 = server.max_body_bytes (ignored for streaming routes)
  bool public_route = false;        ///< true: no auth (healthz, static files)
  /// true: the WebSocket endpoint; an Upgrade request to this route becomes a WebSocket session
  /// (`handler` then answers plain requests, e.g. 426 Upgrade Required).
  bool websocket = false;
  /// Headers added to every response of this route, errors included (e.g. tus's Tus-Resumable).
  std::vector<std::pair<std::string, std::string>> response_headers{};
};

struct RouteMatch {
  const Route* route = nullptr;     ///< null when nothing matched the method
  std::map<std::string, std::string> params;
  std::vector<std::string> allowed; ///< methods that match the path (for 405)
};

class Router {
 public:
  void add(Route route);
  /// Find the route for `method` and `path` (decoded, no query).
  RouteMatch match(const std::string& method, const std::string& path) const;
  const std::vector<Route>& routes() const { return routes_; }

 private:
  std::vector<Route> routes_;
};

/// Percent-decode a URL component ('+' kept as is); invalid escapes are kept literally.
std::string urlDecode(const std::string& text);

}  // namespace okrobot::server
