#include "server/http/router.h"

#include <algorithm>

#include "engine/core/error.h"
#include "engine/core/json_io.h"

namespace okrobot::server {

namespace {

// The segments of a request path as views into it (no allocation per segment).
std::vector<std::string_view> splitViews(std::string_view path) {
  std::vector<std::string_view> parts;
  std::size_t start = 1;
  while (start <= path.size()) {
    const auto slash = path.find('/', start);
    const auto end = slash == std::string_view::npos ? path.size() : slash;
    parts.push_back(path.substr(start, end - start));
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
  return parts;
}

// Match one pattern segment ("{id}", "{n}.jpg", "literal") against one path segment.
bool matchSegment(const std::string& pattern, std::string_view segment, std::map<std::string, std::string>* params) {
  if (pattern.empty() || pattern.front() != '{') return pattern == segment;
  const auto close = pattern.find('}');
  const std::string_view suffix = std::string_view(pattern).substr(close + 1);
  if (segment.size() <= suffix.size()) return false;
  if (segment.substr(segment.size() - suffix.size()) != suffix) return false;
  if (params) (*params)[pattern.substr(1, close - 1)] = std::string(segment.substr(0, segment.size() - suffix.size()));
  return true;
}

}  // namespace

void Router::add(Route route) {
  std::vector<std::string> segments;
  for (const auto view : splitViews(route.pattern)) segments.emplace_back(view);
  segments_.push_back(std::move(segments));
  routes_.push_back(std::move(route));
}

RouteMatch Router::match(const std::string& method, const std::string& path) const {
  RouteMatch result;
  const auto parts = splitViews(path);
  for (std::size_t r = 0; r < routes_.size(); ++r) {
    const auto& route = routes_[r];
    const auto& pattern_parts = segments_[r];
    if (pattern_parts.size() != parts.size()) continue;
    bool ok = true;
    for (std::size_t i = 0; i < parts.size() && ok; ++i) ok = matchSegment(pattern_parts[i], parts[i], nullptr);
    if (!ok) continue;
    const bool method_ok = route.method == method || (method == "HEAD" && route.method == "GET");
    if (method_ok && !result.route) {
      result.route = &route;
      for (std::size_t i = 0; i < parts.size(); ++i) matchSegment(pattern_parts[i], parts[i], &result.params);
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
