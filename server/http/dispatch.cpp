#include "server/http/dispatch.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/store/store.h"
#include "server/http/problem.h"
#include "server/http/ws_auth.h"
#include "server/server.h"

namespace okrobot::server {

namespace http = boost::beast::http;
namespace fs = std::filesystem;

namespace {


Error badRequest(const std::string& detail, const std::string& field) {
  return Error(Code::invalid_argument, detail, field);
}

void parseQuery(const std::string& query, std::map<std::string, std::string>& out) {
  std::size_t start = 0;
  while (start < query.size()) {
    auto amp = query.find('&', start);
    if (amp == std::string::npos) amp = query.size();
    const std::string pair = query.substr(start, amp - start);
    const auto eq = pair.find('=');
    const std::string key = urlDecode(eq == std::string::npos ? pair : pair.substr(0, eq));
    std::string value = eq == std::string::npos ? "" : pair.substr(eq + 1);
    for (auto& c : value)
      if (c == '+') c = ' ';
    value = urlDecode(value);
    if (!validUtf8(key)) throw badRequest("a query parameter name is not valid UTF-8: " + quoteInput(key), "query");
    if (!validUtf8(value) || value.find('\0') != std::string::npos)
      throw badRequest("query parameter '" + key + "' is not valid UTF-8 text: " + quoteInput(value), key);
    if (!key.empty()) out[key] = std::move(value);
    start = amp + 1;
  }
}

// Request ids are echoed in a header and in JSON: keep only ids made of safe characters.
bool safeRequestId(const std::string& id) {
  if (id.empty() || id.size() > 128) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' || c == ':';
  });
}

std::string mimeType(const std::string& path) {
  const auto ext = asciiLower(fs::path(path).extension().string());
  if (ext == ".html" || ext == ".htm") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".wasm") return "application/wasm";
  if (ext == ".yaml" || ext == ".yml") return "application/yaml";
  return "application/octet-stream";
}

Response staticFile(const Server& server, const Request& request) {
  std::string relative = request.path == "/" ? "index.html" : request.path.substr(1);
  const fs::path root = server.webRoot();
  fs::path file = (root / relative).lexically_normal();
  const auto root_text = root.lexically_normal().string();
  std::error_code ec;
  if (file.string().rfind(root_text, 0) != 0)
    return problemResponse(Code::not_found, "not found", "path", request.path, request.request_id);
  if (fs::is_directory(file, ec)) file /= "index.html";
  if (!fs::is_regular_file(file, ec)) {
    // Single-page app: unknown paths without an extension get index.html.
    if (fs::path(relative).has_extension() || !fs::is_regular_file(root / "index.html", ec))
      return problemResponse(Code::not_found, "no file " + quoteInput(request.path), "path", request.path,
                             request.request_id);
    file = root / "index.html";
  }
  Response response;
  response.file_path = file.string();
  response.content_type = mimeType(file.string());
  response.header("Cache-Control", "no-cache");
  return response;
}

}  // namespace

std::string asciiLower(std::string_view text) {
  std::string out(text);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

const char* methodLabel(const std::string& method) {
  static constexpr const char* kKnown[] = {"GET",  "HEAD",  "POST",   "PUT",     "DELETE",  "PATCH", "OPTIONS",
                                           "TRACE", "CONNECT", "PROPFIND", "MKCOL", "COPY", "MOVE"};
  for (const char* known : kKnown)
    if (method == known) return known;
  return "other";
}

std::optional<Response> buildRequest(const http::request_header<>& header, Request& request) {
  request.method = std::string(header.method_string());
  request.target = std::string(header.target());
  for (const auto& field : header) request.headers[asciiLower(field.name_string())] = std::string(field.value());
  const std::string id = request.header("x-request-id");
  request.request_id = safeRequestId(id) ? id : store::newId("req");
  try {
    if (request.target.empty() || request.target.front() != '/')
      throw badRequest("request target must be an absolute path, got " + quoteInput(request.target), "target");
    const auto question = request.target.find('?');
    request.path = urlDecode(request.target.substr(0, question));
    if (!validUtf8(request.path)) throw badRequest("path is not valid UTF-8: " + quoteInput(request.path), "path");
    for (const unsigned char c : request.path)
      if (c < 0x20 || c == 0x7f) throw badRequest("path contains a control character: " + quoteInput(request.path), "path");
    // No "." or ".." segments at all, wherever they are.
    const std::string& p = request.path;
    for (std::size_t start = 1; start <= p.size();) {
      const std::size_t end = std::min(p.find('/', start), p.size());
      const std::string_view segment(p.data() + start, end - start);
      if (segment == "." || segment == "..") throw badRequest("path has a '.' or '..' segment: " + quoteInput(p), "path");
      start = end + 1;
    }
    if (question != std::string::npos) parseQuery(request.target.substr(question + 1), request.query);
    // The target is logged: never keep a credential someone put in the URL.
    if (request.query.count("access_token")) request.target = request.target.substr(0, question) + "?access_token=REDACTED";
    for (const auto& field : header) {
      if (!validUtf8(field.value()))
        throw badRequest("header " + std::string(field.name_string()) + " is not valid UTF-8: " +
                             quoteInput(field.value()),
                         std::string(field.name_string()));
    }
    if (header.version() >= 11) {
      const auto hosts = header.count(http::field::host);
      if (hosts == 0) throw badRequest("HTTP/1.1 requests need a Host header", "Host");
      if (hosts > 1) throw badRequest("the request has " + std::to_string(hosts) + " Host headers", "Host");
    }
  } catch (const Error& e) {
    return problemResponse(e, quoteInput(request.target, 200), request.request_id);
  }
  return std::nullopt;
}

bool tokenAccepted(const Server& server, const std::string& authorization_header) {
  static constexpr std::string_view kPrefix = "Bearer ";
  if (authorization_header.size() <= kPrefix.size() ||
      asciiLower(authorization_header.substr(0, kPrefix.size())) != "bearer ")
    return false;
  const std::string_view presented = std::string_view(authorization_header).substr(kPrefix.size());
  bool accepted = false;
  for (const auto& token : server.config().auth.tokens) {
    // Constant time in the token contents: always walk the longer of the two lengths.
    const std::size_t n = std::max(token.size(), presented.size());
    unsigned char diff = token.size() == presented.size() ? 0 : 1;
    for (std::size_t i = 0; i < n; ++i) {
      const unsigned char a = i < token.size() ? static_cast<unsigned char>(token[i]) : 0;
      const unsigned char b = i < presented.size() ? static_cast<unsigned char>(presented[i]) : 0;
      diff |= static_cast<unsigned char>(a ^ b);
    }
    accepted |= diff == 0;
  }
  return accepted;
}

bool requestAuthorized(const Server& server, const Request& request) {
  const auto& auth = server.config().auth;
  if (auth.tokens.empty()) return true;
  if (request.remote_loopback && !auth.required_for_loopback) return true;
  return tokenAccepted(server, request.header("authorization"));
}

bool upgradeAuthorized(Server& server, const Request& request) {
  if (requestAuthorized(server, request)) return true;
  // Browsers cannot set headers on WebSocket upgrades: they offer credentials as subprotocols
  // (server/http/ws_auth.h). `?access_token=` is no longer accepted (it ended up in logs).
  const auto offered = splitSubprotocols(request.header("sec-websocket-protocol"));
  if (const auto token = subprotocolValue(offered, kBearerSubprotocolPrefix))
    if (tokenAccepted(server, "Bearer " + *token)) return true;
  if (const auto ticket = subprotocolValue(offered, kTicketSubprotocolPrefix))
    if (server.tickets().redeem(*ticket)) return true;
  return false;
}

Dispatch dispatchRequest(Server& server, Request& request, bool upgrade) {
  Dispatch out;
  const auto problem = [&](Code code, const std::string& detail, const std::string& field) {
    out.kind = Dispatch::Kind::respond;
    out.response = problemResponse(code, detail, field, request.path, request.request_id);
    return out;
  };
  auto match = server.router().match(request.method, request.path);
  if (upgrade) {
    if (!match.route || !match.route->websocket)
      return problem(Code::not_found, "no WebSocket endpoint at " + quoteInput(request.path), "path");
    out.route_name = match.route->pattern;
    request.route = match.route->pattern;
    if (!upgradeAuthorized(server, request))
      return problem(Code::unauthorized,
                     request.query.count("access_token")
                         ? "?access_token= is no longer accepted (tokens in URLs end up in logs): offer the "
                           "subprotocols okrobot.v1 and bearer.<token>, or ticket.<t> from POST "
                           "/api/v1/events/ticket (api/events.md)"
                         : "missing or invalid bearer token, bearer.<token> subprotocol or ticket",
                     "Authorization");
    out.kind = Dispatch::Kind::websocket;
    return out;
  }
  const bool api = request.path.rfind("/api/", 0) == 0;
  if (!match.route) {
    if (!api && (request.method == "GET" || request.method == "HEAD")) {
      out.route_name = "static";
      out.response = staticFile(server, request);
      return out;
    }
    if (!match.allowed.empty()) {
      std::string allow;
      for (const auto& m : match.allowed) allow += (allow.empty() ? "" : ", ") + m;
      problem(Code::method_not_allowed,
              "method " + quoteInput(request.method) + " is not allowed on " + quoteInput(request.path) +
                  " (allowed: " + allow + ")",
              "method");
      out.response.header("Allow", allow);
      return out;
    }
    return problem(Code::not_found,
                   "no route for " + quoteInput(request.method) + " " + quoteInput(request.path, 200), "path");
  }
  out.route = match.route;
  out.route_name = match.route->pattern;
  request.route = match.route->pattern;
  request.params = std::move(match.params);
  if (!match.route->public_route && !requestAuthorized(server, request))
    return problem(Code::unauthorized, "missing or invalid bearer token", "Authorization");
  out.kind = Dispatch::Kind::invoke;
  return out;
}

void invokeHandler(const Route& route, Request& request, const Reply& reply) {
  // `reply` may already have been called when the handler throws afterwards; the session's reply
  // ignores a second call, so answering again here is harmless.
  try {
    if (!route.handler) throw Error(Code::internal, "route " + route.pattern + " has no handler");
    route.handler(request, reply);
  } catch (const Error& e) {
    reply(problemResponse(e, request.path, request.request_id));
  } catch (const std::exception& e) {
    spdlog::error("handler {} {} failed: {}", methodLabel(request.method), route.pattern, e.what());
    reply(problemResponse(Code::internal, "internal error", "", request.path, request.request_id));
  } catch (...) {
    spdlog::error("handler {} {} failed with a non-standard exception", methodLabel(request.method), route.pattern);
    reply(problemResponse(Code::internal, "internal error", "", request.path, request.request_id));
  }
}

}  // namespace okrobot::server
