// Listener: accept, the connection cap (refused before any session is allocated), shutdown.
#include "server/http/connections.h"
#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "server/http/problem.h"
#include "server/server.h"

namespace okrobot::server {

namespace {

// The whole 503 answer for a connection over the cap, built once.
const std::string& overCapacityResponse() {
  static const std::string text = [] {
    const Response problem =
        problemResponse(Code::unavailable, "too many open connections (server.max_connections); retry shortly");
    return "HTTP/1.1 503 Service Unavailable\r\nServer: okrobot\r\nContent-Type: application/problem+json\r\n"
           "Retry-After: 1\r\nConnection: close\r\nContent-Length: " +
           std::to_string(problem.body.size()) + "\r\n\r\n" + problem.body;
  }();
  return text;
}

}  // namespace

void Listener::Impl::refuse(tcp::socket socket) {
  // A few hundred bytes per refused socket, for at most a second: send the 503, stop sending, read
  // and drop what the client sent (closing with unread bytes would reset the connection and lose
  // the answer), then close.
  struct Refused {
    explicit Refused(tcp::socket s) : socket(std::move(s)), timer(socket.get_executor()) {}
    tcp::socket socket;
    net::steady_timer timer;
    std::array<char, 512> sink{};
  };
  auto refused = std::make_shared<Refused>(std::move(socket));
  refused->timer.expires_after(std::chrono::seconds(1));
  refused->timer.async_wait([refused](beast::error_code) {
    beast::error_code ignored;
    refused->socket.close(ignored);
  });
  net::async_write(refused->socket, net::buffer(overCapacityResponse()),
                   [refused](beast::error_code ec, std::size_t) {
                     beast::error_code ignored;
                     if (ec) return (void)refused->timer.cancel();
                     refused->socket.shutdown(tcp::socket::shutdown_send, ignored);
                     auto drain = std::make_shared<std::function<void()>>();
                     *drain = [refused, drain] {
                       refused->socket.async_read_some(net::buffer(refused->sink),
                                                       [refused, drain](beast::error_code read_ec, std::size_t) {
                                                         if (read_ec) {
                                                           refused->timer.cancel();
                                                           *drain = nullptr;
                                                           return;
                                                         }
                                                         (*drain)();
                                                       });
                     };
                     (*drain)();
                   });
}

void Listener::Impl::accept() {
  acceptor.async_accept(net::make_strand(ioc), [self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
    if (self->closed) return;
    guarded(
        "accept",
        [&] {
          if (!ec) {
            beast::error_code ignored;
            socket.set_option(tcp::no_delay(true), ignored);
            if (self->server.metrics().open_connections.load() >= self->server.config().server.max_connections)
              self->refuse(std::move(socket));
            else
              startHttpSession(self, std::move(socket));
          } else if (ec != net::error::operation_aborted) {
            spdlog::warn("accept failed: {}", ec.message());
          }
        },
        [] {});
    self->accept();
  });
}

Listener::Listener(Server& server, net::io_context& ioc, const std::string& host, unsigned short port)
    : impl_(std::make_shared<Impl>(server, ioc)) {
  beast::error_code ec;
  auto address = net::ip::make_address(host == "localhost" ? "127.0.0.1" : host, ec);
  if (ec) throw Error(Code::invalid_config, "server.listen: '" + host + "' is not an IP address", "server.listen");
  tcp::endpoint endpoint(address, port);
  auto& acceptor = impl_->acceptor;
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (!ec) acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec)
    throw Error(Code::unavailable, "cannot listen on " + host + ":" + std::to_string(port) + ": " + ec.message(),
                "server.listen");
}

Listener::~Listener() = default;

unsigned short Listener::port() const { return impl_->acceptor.local_endpoint().port(); }

void Listener::start() { impl_->accept(); }

void Listener::shutdown() {
  auto impl = impl_;
  net::post(impl->acceptor.get_executor(), [impl] {
    impl->closed = true;
    beast::error_code ec;
    impl->acceptor.close(ec);
  });
  std::lock_guard lock(impl->mutex);
  for (auto& weak : impl->sessions)
    if (auto session = weak.lock()) session->closeForShutdown();
}

}  // namespace okrobot::server
