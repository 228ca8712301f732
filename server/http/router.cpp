#include "server/http/router.h"

#include <algorithm>

#include "engine/core/error.h"
#include "engine/core/json_io.h"

namespace okrobot::server {

namespace {

std::vector<std::string> split(const std::string& path) {
  std::vector<std::string> parts;
  std::size_t start = 1;
  while (start <= path.size()) {
    const auto slash = path.find('/', start);
    const auto end = slash == std::string::npos ? path.size() : slash;
    parts.push_back(path.substr(start, end - start));
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return parts;
}

// Match one pattern segment ("{id}", "{n}.jpg", "literal") against one path segment.
bool matchSegment(const std::string& pattern, const std::string& segment, std::map<std::string, std::string>& params) {
  if (pattern.empty() || pattern.front() != '{') return pattern == segment;
  const auto close = pattern.find('}');
  const std::string name = pattern.substr(1, close - 1);
  const std::string suffix = pattern.substr(close + 1);
  if (segment.size() <= suffix.size()) return false;
  if (segment.compare(segment.size() - suffix.size(), suffix.size(), suffix) != 0) return false;
  params[name] = segment.substr(0, segment.size() - suffix.size());
  return true;
}

}  // namespace

void Router::add(Route route) { routes_.push_back(std::move(route)); }

RouteMatch Router::match(const std::string& method, const std::string& path) const {
  RouteMatch result;
  const auto parts = split(path);
  for (const auto& route : routes_) {
    const auto pattern_parts = split(route.pattern);
    if (pattern_parts.size() != parts.size()) continue;
    std::map<std::string, std::string> params;
    bool ok = true;
    for (std::size_t i = 0; i < parts.size() && ok; ++i) ok = matchSegment(pattern_parts[i], parts[i], params);
    if (!ok) continue;
    const bool method_ok = route.method == method || (method == "HEAD" && route.method == "GET");
    if (method_ok && !result.route) {
      result.route = &route;
      result.params = std::move(params);
    }
    if (std::find(result.allowed.begin(), result.allowed.end(), route.method) == result.allowed.end())
      result.allowed.push_back(route.method);
  }
  return result;
}

std::string urlDecode(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '%') {
      const int hi = i + 1 < text.size() ? hex(text[i + 1]) : -1;
      const int lo = i + 2 < text.size() ? hex(text[i + 2]) : -1;
      if (hi >= 0 && lo >= 0) {
        out.push_back(static_cast<char>(hi * 16 + lo));
        i += 2;
        continue;
      }
    }
    out.push_back(text[i]);
  }
  return out;
}

std::string Request::header(const std::string& name) const {
  const auto it = headers.find(name);
  return it == headers.end() ? std::string() : it->second;
}

std::string Request::queryOr(const std::string& name, const std::string& fallback) const {
  const auto it = query.find(name);
  return it == query.end() ? fallback : it->second;
}

nlohmann::json Request::json() const {
  const std::string type = header("content-type");
  if (!type.empty() && type.find("json") == std::string::npos)
    throw Error(Code::unsupported_media, "expected Content-Type application/json, got " + quoteInput(type),
                "Content-Type");
  if (body.empty()) throw Error(Code::invalid_argument, "request body must be a JSON object", "body");
  nlohmann::json value = parseJsonBounded(body, "body");
  if (!value.is_object()) throw Error(Code::invalid_argument, "request body must be a JSON object", "body");
  return value;
}

Response Response::json(const nlohmann::json& value, int status) {
  Response r;
  r.status = status;
  r.body = dumpJson(value);
  return r;
}

Response Response::empty(int status) {
  Response r;
  r.status = status;
  r.content_type.clear();
  return r;
}

}  // namespace okrobot::server
