#pragma once
/// Connection handling (Boost.Beast): Listener accepts -> HttpSession reads requests (header
/// first, then the body as the route wants it: buffered with a limit, or streamed to a BodySink)
/// -> on an Upgrade to /api/v1/events it hands the socket to a WsSession. One strand per
/// connection; every read has a timeout; the number of open connections (WebSockets included)
/// is capped. Files: listener.cpp, http_session.cpp, ws_session.cpp; the transport-free request
/// path is dispatch.h, the WebSocket protocol ws_protocol.h.

#include <memory>
#include <string>

namespace boost::asio {
class io_context;
}

namespace okrobot::server {

class Server;

class Listener {
 public:
  /// Bind `host:port` (port 0 = any free port). Throws Error(Code::unavailable) if it cannot.
  Listener(Server& server, boost::asio::io_context& ioc, const std::string& host, unsigned short port);
  ~Listener();
  unsigned short port() const;
  /// Begin accepting.
  void start();
  /// Stop accepting and ask every open session to finish (idle ones close at once, WebSocket
  /// clients get close code 1001 "going away").
  void shutdown();

  struct Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace okrobot::server
