#pragma once
/// Plain request/response values that handlers see. Beast types stay inside the session code;
/// handlers work with these, so routes are testable without sockets.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace okrobot::server {

/// One HTTP request as the router hands it to a handler.
struct Request {
  std::string method;                              ///< "GET", "POST", ...
  std::string target;                              ///< raw target incl. query
  std::string path;                                ///< decoded path without query
  std::map<std::string, std::string> query;        ///< decoded query parameters
  std::map<std::string, std::string> params;       ///< path parameters, e.g. {id}
  std::map<std::string, std::string> headers;      ///< lower-case names
  std::string body;                                ///< empty for streaming routes
  std::string request_id;                          ///< echoed as X-Request-Id
  std::string remote_address;
  bool remote_loopback = false;
  std::string route;                               ///< the matched route pattern, for metrics

  /// Header value or "" (name in lower case).
  std::string header(const std::string& name) const;
  /// Body parsed as a JSON object; throws Error(invalid_argument / unsupported_media).
  nlohmann::json json() const;
  /// Query parameter or `fallback`.
  std::string queryOr(const std::string& name, const std::string& fallback) const;
};

/// One response. `body` is sent as is with `content_type`; `file_path`, when set, streams a file.
struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  std::string file_path;

  static Response json(const nlohmann::json& value, int status = 200);
  static Response empty(int status = 204);
  Response& header(std::string name, std::string value) {
    headers.emplace_back(std::move(name), std::move(value));
    return *this;
  }
};

/// Completion callback of an async handler; may be called from any thread, exactly once.
using Reply = std::function<void(Response)>;

/// A route handler. Synchronous handlers call `reply` before returning; handlers with heavy
/// work post it to the engine pool and call `reply` later. Throwing Error is allowed until
/// `reply` is called (the session turns it into problem+json).
using Handler = std::function<void(Request&, Reply)>;

/// Receives a streaming request body in chunks (uploads). Created after the headers are read,
/// so it can refuse early (throw Error). Called on the connection's I/O thread, one call at a time.
class BodySink {
 public:
  virtual ~BodySink() = default;
  /// Append bytes; throw Error to abort the request with that error.
  virtual void write(const char* data, std::size_t size) = 0;
  /// The body is complete: answer the request.
  virtual Response finish() = 0;
  /// The connection dropped or the body was refused midway: keep what was durably written.
  virtual void abort() noexcept {}
  /// Called once after creation with a function that interrupts this request's body (closes its
  /// connection's pending read), callable from any thread; a sink may keep it for others to end
  /// it (a newer PATCH of the same upload takes over a stalled one).
  virtual void onInterrupt(std::function<void()> interrupt) { (void)interrupt; }
};

/// Makes a sink for a streaming route from the request's headers (body empty).
using SinkFactory = std::function<std::unique_ptr<BodySink>(Request&)>;

}  // namespace okrobot::server
