// HTTP session: one strand per connection; header first, then the body as the route wants it
// (buffered under a limit, or streamed to a BodySink), then the answer. Requests on a connection
// are served strictly one at a time.
#include "server/http/connections.h"

#include <boost/beast/websocket.hpp>

#include <limits>
#include <optional>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/store/store.h"
#include "server/http/dispatch.h"
#include "server/http/problem.h"
#include "server/server.h"

namespace okrobot::server {

namespace {

using Clock = std::chrono::steady_clock;

constexpr std::size_t kHeaderLimit = 16 * 1024;
constexpr std::size_t kChunkBytes = 256 * 1024;  // streaming-body buffer, allocated only while streaming


bool isLoopback(const tcp::endpoint& endpoint) {
  const auto address = endpoint.address();
  if (address.is_loopback()) return true;
  if (address.is_v6() && address.to_v6().is_v4_mapped())
    return net::ip::make_address_v4(net::ip::v4_mapped, address.to_v6()).is_loopback();
  return false;
}

// A header that could not be parsed (bad request line, field, Content-Length, ...), as opposed to
// a connection that ended or timed out.
bool malformedRequest(const beast::error_code& ec) {
  if (ec.category() != http::make_error_code(http::error::bad_target).category()) return false;
  return ec != http::error::end_of_stream && ec != http::error::partial_message && ec != http::error::need_more &&
         ec != http::error::header_limit;
}

class HttpSession : public Closable, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(std::shared_ptr<Listener::Impl> listener, tcp::socket&& socket)
      : listener_(std::move(listener)), server_(listener_->server), stream_(std::move(socket)) {
    ++server_.metrics().open_connections;
    beast::error_code ec;
    const auto remote = stream_.socket().remote_endpoint(ec);
    if (!ec) {
      remote_address_ = remote.address().to_string();
      remote_loopback_ = isLoopback(remote);
    }
  }
  ~HttpSession() override { --server_.metrics().open_connections; }

  void start() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->readHeader(); });
  }

  void closeForShutdown() override {
    net::post(stream_.get_executor(), [self = shared_from_this()] {
      self->shutting_down_ = true;
      if (self->idle_) {
        beast::error_code ec;
        self->stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
        self->stream_.close();
      }
    });
  }

 private:
  // Every completion handler runs through here: an exception answers 500 (or closes) and never
  // reaches io_context::run.
  template <class Fn>
  void step(const char* where, Fn&& fn) {
    guarded(where, std::forward<Fn>(fn), [this] {
      if (!responding_) {
        keep_alive_ = false;
        send(problemResponse(Code::internal, "internal error", "", request_.path, request_.request_id));
      } else {
        close();
      }
    });
  }

  void readHeader() {
    idle_ = true;
    responding_ = false;
    header_parser_.emplace();
    header_parser_->header_limit(kHeaderLimit);
    header_parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
    // The first request gets the header timeout; later ones on a kept-alive connection the idle timeout.
    stream_.expires_after(seconds(requests_ == 0 ? server_.config().server.header_timeout_s
                                                 : server_.config().server.idle_timeout_s));
    http::async_read_header(stream_, buffer_, *header_parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->step("http header", [&] { self->onHeader(ec); });
    });
  }

  void onHeader(beast::error_code ec) {
    idle_ = false;
    started_ = Clock::now();
    if (ec) {
      request_ = {};
      request_.request_id = store::newId("req");
      keep_alive_ = false;
      if (ec == http::error::header_limit)
        return send(problemResponse(Code::payload_too_large, "request header larger than 16 KiB", "header", "",
                                    request_.request_id));
      if (malformedRequest(ec))
        return send(problemResponse(Code::invalid_argument, "malformed request: " + ec.message(), "request", "",
                                    request_.request_id));
      if (ec != http::error::end_of_stream && ec != net::error::operation_aborted)
        spdlog::debug("reading a request header from {} failed: {}", remote_address_, ec.message());
      return close();
    }
    ++requests_;
    stream_.expires_after(seconds(server_.config().server.header_timeout_s));
    const auto& header = header_parser_->get();
    request_ = {};
    request_.remote_address = remote_address_;
    request_.remote_loopback = remote_loopback_;
    keep_alive_ = header.keep_alive() && !shutting_down_;
    route_name_ = "unmatched";
    if (auto refusal = buildRequest(header, request_)) {
      keep_alive_ = false;
      return send(std::move(*refusal));
    }
    const bool upgrade = beast::websocket::is_upgrade(header);
    Dispatch dispatch = dispatchRequest(server_, request_, upgrade);
    route_name_ = dispatch.route_name;
    switch (dispatch.kind) {
      case Dispatch::Kind::respond:
        if (upgrade) keep_alive_ = false;
        return discardThen(std::move(dispatch.response));
      case Dispatch::Kind::websocket: {
        observe(101);
        responding_ = true;
        return startWsSession(listener_, stream_.release_socket(), header_parser_->release());
      }
      case Dispatch::Kind::invoke:
        route_ = dispatch.route;
        return readBody();
    }
  }

  bool expectsContinue() const { return asciiLower(request_.header("expect")) == "100-continue"; }

  // Answer "100 Continue" (when asked) only once the request is known to be acceptable, then go on.
  template <class Next>
  void continueThen(Next next) {
    if (!expectsContinue()) return next();
    auto res = std::make_shared<http::response<http::empty_body>>(http::status::continue_, 11);
    http::async_write(stream_, *res, [self = shared_from_this(), res, next](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      self->step("100-continue", next);
    });
  }

  void readBody() {
    if (route_->sink) return startSink();
    const std::uint64_t limit = route_->max_body_bytes ? route_->max_body_bytes : server_.config().server.max_body_bytes;
    const auto length = header_parser_->content_length();
    if (length && *length > limit)
      return discardThen(problemResponse(Code::payload_too_large,
                                         "body of " + std::to_string(*length) + " bytes exceeds the limit of " +
                                             std::to_string(limit) + " bytes",
                                         "Content-Length", request_.path, request_.request_id));
    continueThen([this] { readBufferedBody(); });
  }

  void readBufferedBody() {
    const std::uint64_t limit = route_->max_body_bytes ? route_->max_body_bytes : server_.config().server.max_body_bytes;
    body_parser_.emplace(std::move(*header_parser_));
    body_parser_->body_limit(limit);
    stream_.expires_after(seconds(server_.config().server.body_timeout_s));
    http::async_read(stream_, buffer_, *body_parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->step("http body", [&] {
        if (ec == http::error::body_limit) {
          self->keep_alive_ = false;
          return self->send(problemResponse(Code::payload_too_large, "body exceeds the limit", "body",
                                            self->request_.path, self->request_.request_id));
        }
        if (malformedRequest(ec)) {
          self->keep_alive_ = false;
          return self->send(problemResponse(Code::invalid_argument, "malformed request body: " + ec.message(), "body",
                                            self->request_.path, self->request_.request_id));
        }
        if (ec) {
          spdlog::debug("reading a body failed: {}", ec.message());
          return self->close();
        }
        self->request_.body = std::move(self->body_parser_->get().body());
        self->invoke();
      });
    });
  }

  void invoke() {
    responding_ = true;
    // The reply holds the session alive until the (possibly asynchronous) handler answers.
    auto self = shared_from_this();
    auto replied = std::make_shared<std::atomic<bool>>(false);
    Reply reply = [self, replied](Response response) {
      if (replied->exchange(true)) return;
      net::post(self->stream_.get_executor(), [self, response = std::move(response)]() mutable {
        self->step("http reply", [&] { self->send(std::move(response)); });
      });
    };
    invokeHandler(*route_, request_, reply);
  }

  // ---- streaming bodies (uploads): chunks go straight to the route's sink.
  void startSink() {
    try {
      sink_ = route_->sink(request_);
    } catch (const Error& e) {
      return discardThen(problemResponse(e, request_.path, request_.request_id));
    }
    sink_->onInterrupt([weak = weak_from_this()] {
      if (auto self = weak.lock())
        net::post(self->stream_.get_executor(), [self] {
          beast::error_code ignored;
          self->stream_.socket().cancel(ignored);  // the pending read ends; the session aborts the sink
        });
    });
    continueThen([this] {
      stream_parser_.emplace(std::move(*header_parser_));
      stream_parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
      if (stream_parser_->is_done()) return finishSink();
      chunk_.resize(kChunkBytes);
      // Beast reads at most the read buffer's free capacity per call: without this a body would
      // arrive 512 bytes per recvmsg (measured: 12 MB/s for a 100 MB upload, 200k syscalls).
      buffer_.reserve(kChunkBytes);
      readChunk();
    });
  }

  void readChunk() {
    auto& body = stream_parser_->get().body();
    body.data = chunk_.data();
    body.size = chunk_.size();
    stream_.expires_after(seconds(server_.config().server.body_timeout_s));
    http::async_read_some(stream_, buffer_, *stream_parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->step("http body chunk", [&] { self->onChunk(ec); });
    });
  }

  void onChunk(beast::error_code ec) {
    if (ec == http::error::need_buffer) ec = {};
    if (ec) {
      abortSink();
      if (ec == net::error::operation_aborted) {  // interrupted (onInterrupt): say why, then close
        keep_alive_ = false;
        return send(problemResponse(Code::conflict,
                                    "this request was ended while its body was streaming: the upload was "
                                    "deleted, or a newer PATCH took it over",
                                    "id", request_.path, request_.request_id));
      }
      if (malformedRequest(ec)) {
        keep_alive_ = false;
        return send(problemResponse(Code::invalid_argument, "malformed request body: " + ec.message(), "body",
                                    request_.path, request_.request_id));
      }
      return close();
    }
    const std::size_t got = chunk_.size() - stream_parser_->get().body().size;
    const bool done = stream_parser_->is_done();
    if (got == 0) return done ? finishSink() : readChunk();
    // The sink writes (and fsyncs at checkpoints) on the file-I/O pool, not on this I/O thread;
    // the next read starts when the write is done, so memory stays at one chunk.
    offloadSinkCall([self = shared_from_this(), got] { self->sink_->write(self->chunk_.data(), got); },
                    [self = shared_from_this(), done] { done ? self->finishSink() : self->readChunk(); });
  }

  // Run `call` (touching sink_/chunk_) on the file-I/O pool while this session waits, then `next`
  // back on the strand; an Error from `call` answers the request with it.
  template <class Call, class Next>
  void offloadSinkCall(Call call, Next next) {
    auto self = shared_from_this();
    const bool posted = server_.services().files.tryPost([self, call = std::move(call), next = std::move(next)] {
      std::optional<Error> failure;
      try {
        call();
      } catch (const Error& e) {
        failure = e;
      } catch (const std::exception& e) {
        spdlog::error("upload write failed: {}", e.what());
        failure = Error(Code::internal, "internal error");
      }
      net::post(self->stream_.get_executor(), [self, failure, next] {
        self->step("upload write done", [&] {
          if (!failure) return next();
          self->abortSink();
          self->keep_alive_ = false;
          self->send(problemResponse(*failure, self->request_.path, self->request_.request_id));
        });
      });
    });
    if (!posted) {
      abortSink();
      keep_alive_ = false;
      Response busy = problemResponse(Code::overloaded, "the server is busy (file queue full); retry shortly", "",
                                      request_.path, request_.request_id);
      busy.header("Retry-After", "1");
      send(std::move(busy));
    }
  }

  void abortSink() {
    if (sink_) sink_->abort();
    sink_.reset();
    releaseChunk();
  }

  void releaseChunk() {
    chunk_.clear();
    chunk_.shrink_to_fit();
    if (buffer_.size() == 0) buffer_.shrink_to_fit();
  }

  void finishSink() {
    responding_ = true;
    releaseChunk();
    // finish() fsyncs and may register the scan: file work, off the I/O thread.
    auto response = std::make_shared<Response>();
    offloadSinkCall([self = shared_from_this(), response] { *response = self->sink_->finish(); },
                    [self = shared_from_this(), response] {
                      self->sink_.reset();
                      self->send(std::move(*response));
                    });
  }

  // An early answer (before the body was read): the body is not consumed, so the connection
  // cannot be reused.
  void discardThen(Response response) {
    if (header_parser_) {
      const bool has_body = header_parser_->content_length().value_or(0) > 0 || header_parser_->chunked();
      if (has_body) keep_alive_ = false;
    }
    send(std::move(response));
  }

  void observe(int status) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - started_).count();
    server_.metrics().observeRequest(route_name_, methodLabel(request_.method), status, elapsed);
    if (spdlog::should_log(spdlog::level::debug))  // the arguments cost more than the check
      spdlog::debug("{} {} {} {} {:.1f}ms {}", request_.remote_address, methodLabel(request_.method),
                    quoteInput(request_.target, 200), status, elapsed * 1e3, request_.request_id);
  }

  void send(Response response) {
    responding_ = true;
    if (response.status >= 500)
      spdlog::warn("{} {} -> {} {}", methodLabel(request_.method), quoteInput(request_.target, 200), response.status,
                   response.body);
    observe(response.status);
    const bool head = request_.method == "HEAD";
    auto apply = [&](auto& res) {
      res.version(11);
      res.result(static_cast<http::status>(response.status));
      res.set(http::field::server, "okrobot");
      res.set("X-Request-Id", request_.request_id.empty() ? store::newId("req") : request_.request_id);
      if (!response.content_type.empty()) res.set(http::field::content_type, response.content_type);
      if (route_)
        for (const auto& [name, value] : route_->response_headers) res.set(name, value);
      for (const auto& [name, value] : response.headers) res.set(name, value);
      res.keep_alive(keep_alive_ && !shutting_down_);
    };
    if (!response.file_path.empty()) {
      auto res = std::make_shared<http::response<http::file_body>>();
      beast::error_code ec;
      res->body().open(response.file_path.c_str(), beast::file_mode::scan, ec);
      if (ec) return send(problemResponse(Code::not_found, "file vanished", "path", request_.path));
      apply(*res);
      res->prepare_payload();
      if (head) {
        auto size = res->body().size();
        auto head_res = std::make_shared<http::response<http::empty_body>>();
        apply(*head_res);
        head_res->content_length(size);
        return write(head_res);
      }
      return write(res);
    }
    auto res = std::make_shared<http::response<http::string_body>>();
    apply(*res);
    const std::size_t size = response.body.size();
    if (!head) res->body() = std::move(response.body);
    res->prepare_payload();
    if (head && response.status != 204) res->content_length(size);
    write(res);
  }

  template <class Res>
  void write(const std::shared_ptr<Res>& res) {
    stream_.expires_after(std::chrono::seconds(60));
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec || !res->keep_alive()) return self->close();
      self->route_ = nullptr;
      self->body_parser_.reset();
      self->stream_parser_.reset();
      self->request_ = {};
      // Give back what a large header or body left in the read buffer.
      if (self->buffer_.capacity() > 8192 && self->buffer_.size() == 0) self->buffer_.shrink_to_fit();
      self->readHeader();
    });
  }

  void close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.close();
  }

  std::shared_ptr<Listener::Impl> listener_;
  Server& server_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::empty_body>> header_parser_;
  std::optional<http::request_parser<http::string_body>> body_parser_;
  std::optional<http::request_parser<http::buffer_body>> stream_parser_;
  std::vector<char> chunk_;
  std::unique_ptr<BodySink> sink_;
  Request request_;
  const Route* route_ = nullptr;
  std::string route_name_ = "unmatched";
  std::string remote_address_;
  bool remote_loopback_ = false;
  bool keep_alive_ = true;
  bool idle_ = true;
  bool responding_ = false;  // a response is on its way (or the connection was handed off)
  bool shutting_down_ = false;
  long requests_ = 0;
  Clock::time_point started_ = Clock::now();
};

}  // namespace

void startHttpSession(const std::shared_ptr<Listener::Impl>& listener, tcp::socket socket) {
  auto session = std::make_shared<HttpSession>(listener, std::move(socket));
  listener->track(session);
  session->start();
}

}  // namespace okrobot::server
