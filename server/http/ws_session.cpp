// WebSocket session: the client protocol (ws_protocol.h) over one connection, a bounded send
// queue, slow clients dropped with 1008, stuck ones cut after 3 s.
#include "server/http/connections.h"

#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <deque>

#include "engine/core/json_io.h"
#include "server/http/ws_auth.h"
#include "server/http/ws_protocol.h"
#include "server/server.h"

namespace okrobot::server {

namespace websocket = beast::websocket;

namespace {

class WsSession : public EventSubscriber, public Closable, public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(Server& server, tcp::socket&& socket) : server_(server), ws_(std::move(socket)) {
    ++server_.metrics().websocket_clients;
    ++server_.metrics().open_connections;
  }
  ~WsSession() override {
    --server_.metrics().websocket_clients;
    --server_.metrics().open_connections;
  }

  void run(http::request<http::empty_body> request) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    // Browsers fail the connection unless the server picks one of the subprotocols they offered:
    // pick okrobot.v1 when offered, never a credential entry (server/http/ws_auth.h).
    const auto offered = splitSubprotocols(request[http::field::sec_websocket_protocol]);
    const bool speaks_v1 = std::find(offered.begin(), offered.end(), kEventsSubprotocol) != offered.end();
    ws_.set_option(websocket::stream_base::decorator([speaks_v1](websocket::response_type& res) {
      res.set(http::field::server, "okrobot");
      if (speaks_v1) res.set(http::field::sec_websocket_protocol, kEventsSubprotocol);
    }));
    ws_.read_message_max(64 * 1024);
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
      self->step("websocket accept", [&] {
        if (ec) return self->finish();
        self->sendJson({{"op", "hello"}, {"server", "okrobot"}, {"protocol", 1}});
        self->readNext();
      });
    });
  }

  void deliver(const Message& message) override {
    net::post(ws_.get_executor(), [self = shared_from_this(), message] {
      self->step("websocket deliver", [&] { self->enqueue(message); });
    });
  }

  void closeForShutdown() override {
    net::post(ws_.get_executor(), [self = shared_from_this()] {
      self->step("websocket shutdown", [&] { self->closeWith(websocket::close_code::going_away); });
    });
  }

 private:
  // Every completion handler runs through here: an exception closes with 1011 and never reaches
  // io_context::run.
  template <class Fn>
  void step(const char* where, Fn&& fn) {
    guarded(where, std::forward<Fn>(fn), [this] {
      closing_ = false;  // let the internal-error close go out even if a close had begun
      pending_close_ = false;
      closeWith(websocket::close_code::internal_error);
    });
  }

  void readNext() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->step("websocket read", [&] {
        if (ec) return self->finish();
        const std::string text = beast::buffers_to_string(self->buffer_.data());
        self->buffer_.consume(self->buffer_.size());
        handleClientMessage(text, self->server_.hub(), self->shared_from_this(),
                            [&](Message reply) { self->enqueue(reply); });
        if (!self->closing_) self->readNext();
      });
    });
  }

  void sendJson(const nlohmann::json& value) { enqueue(std::make_shared<const std::string>(dumpJson(value))); }

  void enqueue(const Message& message) {
    if (closing_) return;
    if (queue_.size() >= static_cast<std::size_t>(server_.config().events.client_queue)) {
      // Too slow: drop the client rather than buffer without bound or slow the publisher.
      spdlog::warn("websocket client too slow ({} queued): closing with 1008", queue_.size());
      queue_.clear();
      return closeWith(websocket::close_code::policy_error);
    }
    queue_.push_back(message);
    if (!writing_) writeNext();
  }

  void writeNext() {
    writing_ = true;
    ws_.text(true);
    ws_.async_write(net::buffer(*queue_.front()), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->step("websocket write", [&] {
        self->writing_ = false;
        if (ec) return self->finish();
        if (!self->queue_.empty()) self->queue_.pop_front();
        if (self->pending_close_) return self->sendClose();
        if (!self->queue_.empty()) self->writeNext();
      });
    });
  }

  void closeWith(websocket::close_code code) {
    if (closing_) return;
    closing_ = true;
    close_code_ = code;
    server_.hub().remove(this);
    if (writing_) {
      // A write is in flight; close after it, and give a stuck client a few seconds at most.
      pending_close_ = true;
      queue_.erase(queue_.size() > 1 ? queue_.begin() + 1 : queue_.end(), queue_.end());
      auto timer = std::make_shared<net::steady_timer>(ws_.get_executor(), std::chrono::seconds(3));
      timer->async_wait([self = shared_from_this(), timer](beast::error_code) {
        beast::error_code ignored;
        beast::get_lowest_layer(self->ws_).socket().close(ignored);
      });
      return;
    }
    sendClose();
  }

  void sendClose() {
    pending_close_ = false;
    ws_.async_close(websocket::close_reason(close_code_), [self = shared_from_this()](beast::error_code) {
      self->finish();
    });
  }

  void finish() {
    closing_ = true;
    queue_.clear();
    server_.hub().remove(this);
  }

  Server& server_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  std::deque<Message> queue_;
  bool writing_ = false;
  bool closing_ = false;
  bool pending_close_ = false;
  websocket::close_code close_code_ = websocket::close_code::normal;
};

}  // namespace

void startWsSession(const std::shared_ptr<Listener::Impl>& listener, tcp::socket socket,
                    http::request<http::empty_body> request) {
  auto ws = std::make_shared<WsSession>(listener->server, std::move(socket));
  listener->track(ws);
  ws->run(std::move(request));
}

}  // namespace okrobot::server
