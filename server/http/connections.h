#pragma once
/// Internal to server/http: what the listener, HTTP sessions and WebSocket sessions share.
/// Beast/Asio types stay inside server/http.

#include <utility>  // before Asio headers (Boost 1.74 with g++ 12)

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <list>
#include <memory>
#include <mutex>

#include "server/http/session.h"

namespace okrobot::server {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = net::ip::tcp;

/// A connection that shutdown can reach.
class Closable {
 public:
  virtual ~Closable() = default;
  /// Finish the current exchange and close (WebSocket: close code 1001). Thread-safe.
  virtual void closeForShutdown() = 0;
};

struct Listener::Impl : std::enable_shared_from_this<Listener::Impl> {
  Impl(Server& s, net::io_context& io) : server(s), ioc(io), acceptor(net::make_strand(io)) {}
  void accept();
  /// Answer a connection over `server.max_connections` with a canned 503 and close it, without
  /// allocating a session or its buffers.
  void refuse(tcp::socket socket);
  void track(const std::shared_ptr<Closable>& session) {
    std::lock_guard lock(mutex);
    sessions.remove_if([](const std::weak_ptr<Closable>& w) { return w.expired(); });
    sessions.push_back(session);
  }

  Server& server;
  net::io_context& ioc;
  tcp::acceptor acceptor;
  std::mutex mutex;
  std::list<std::weak_ptr<Closable>> sessions;
  std::atomic<bool> closed{false};
};

/// Start serving HTTP on an accepted socket (counted in open_connections).
void startHttpSession(const std::shared_ptr<Listener::Impl>& listener, tcp::socket socket);

/// Hand an upgraded connection to a WebSocket session (counted in open_connections).
void startWsSession(const std::shared_ptr<Listener::Impl>& listener, tcp::socket socket,
                    http::request<http::empty_body> request);

/// Run `fn`; log and swallow whatever it throws, then call `on_error` (which must not throw).
/// Wraps every completion handler so no exception can unwind into io_context::run.
template <class Fn, class OnError>
void guarded(const char* where, Fn&& fn, OnError&& on_error) noexcept {
  try {
    fn();
    return;
  } catch (const std::exception& e) {
    spdlog::error("{}: unexpected exception: {}", where, e.what());
  } catch (...) {
    spdlog::error("{}: unexpected non-standard exception", where);
  }
  try {
    on_error();
  } catch (...) {
    spdlog::error("{}: the error path failed as well", where);
  }
}

inline std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace okrobot::server
