// Listener, HTTP session and WebSocket session. Beast/Asio stay inside this file.
#include <utility>  // before Asio headers (Boost 1.74 with g++ 12)

#include "server/http/session.h"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <list>

#include "engine/core/error.h"
#include "engine/store/store.h"
#include "server/http/problem.h"
#include "server/server.h"

namespace okrobot::server {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

namespace {

std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}

// A closable connection, so shutdown can reach every session.
class Closable {
 public:
  virtual ~Closable() = default;
  virtual void closeForShutdown() = 0;
};

std::string lower(std::string_view text) {
  std::string out(text);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool isLoopback(const tcp::endpoint& endpoint) {
  const auto address = endpoint.address();
  if (address.is_loopback()) return true;
  if (address.is_v6() && address.to_v6().is_v4_mapped())
    return net::ip::make_address_v4(net::ip::v4_mapped, address.to_v6()).is_loopback();
  return false;
}

void parseQuery(const std::string& query, std::map<std::string, std::string>& out) {
  std::size_t start = 0;
  while (start < query.size()) {
    auto amp = query.find('&', start);
    if (amp == std::string::npos) amp = query.size();
    const std::string pair = query.substr(start, amp - start);
    const auto eq = pair.find('=');
    std::string key = eq == std::string::npos ? pair : pair.substr(0, eq);
    std::string value = eq == std::string::npos ? "" : pair.substr(eq + 1);
    for (auto& c : value)
      if (c == '+') c = ' ';
    if (!key.empty()) out[urlDecode(key)] = urlDecode(value);
    start = amp + 1;
  }
}

std::string mimeType(const std::string& path) {
  const auto ext = lower(std::filesystem::path(path).extension().string());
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

}  // namespace

bool tokenAccepted(const Server& server, const std::string& authorization_header) {
  static constexpr std::string_view kPrefix = "Bearer ";
  if (authorization_header.size() <= kPrefix.size() ||
      lower(authorization_header.substr(0, kPrefix.size())) != "bearer ")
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

struct Listener::Impl : std::enable_shared_from_this<Listener::Impl> {
  Impl(Server& s, net::io_context& io) : server(s), ioc(io), acceptor(net::make_strand(io)) {}
  void accept();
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

// ---------------------------------------------------------------------------------------------
// WebSocket session: subscribe/unsubscribe by topic, bounded send queue, slow clients dropped.

class WsSession : public EventSubscriber, public Closable, public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(Server& server, tcp::socket&& socket) : server_(server), ws_(std::move(socket)) {
    ++server_.metrics().websocket_clients;
  }
  ~WsSession() override { --server_.metrics().websocket_clients; }

  void run(http::request<http::empty_body> request) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, "okrobot"); }));
    ws_.read_message_max(64 * 1024);
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
      if (ec) return self->finish();
      self->sendJson({{"op", "hello"}, {"server", "okrobot"}, {"protocol", 1}});
      self->readNext();
    });
  }

  void deliver(const Message& message) override {
    net::post(ws_.get_executor(), [self = shared_from_this(), message] { self->enqueue(message); });
  }

  void closeForShutdown() override {
    net::post(ws_.get_executor(), [self = shared_from_this()] { self->closeWith(websocket::close_code::going_away); });
  }

 private:
  void readNext() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->finish();
      const std::string text = beast::buffers_to_string(self->buffer_.data());
      self->buffer_.consume(self->buffer_.size());
      self->handle(text);
      if (!self->closing_) self->readNext();
    });
  }

  void handle(const std::string& text) {
    nlohmann::json message;
    try {
      message = nlohmann::json::parse(text);
    } catch (const nlohmann::json::parse_error&) {
      return sendJson({{"op", "error"}, {"code", "invalid_argument"}, {"detail", "message is not valid JSON"}});
    }
    const std::string op = message.is_object() ? message.value("op", "") : "";
    if (op == "ping") return sendJson({{"op", "pong"}});
    if (op != "subscribe" && op != "unsubscribe")
      return sendJson({{"op", "error"}, {"code", "invalid_argument"}, {"field", "op"},
                       {"detail", "op must be subscribe, unsubscribe or ping"}});
    std::vector<std::string> topics;
    if (!message.contains("topics") || !message["topics"].is_array() || message["topics"].empty())
      return sendJson({{"op", "error"}, {"code", "invalid_argument"}, {"field", "topics"},
                       {"detail", "topics must be a non-empty array of topic names"}});
    for (const auto& topic : message["topics"]) {
      if (!topic.is_string() || !EventHub::validTopic(topic.get<std::string>()))
        return sendJson({{"op", "error"}, {"code", "invalid_argument"}, {"field", "topics"},
                         {"detail", "invalid topic " + topic.dump()}});
      topics.push_back(topic.get<std::string>());
    }
    if (op == "unsubscribe") {
      server_.hub().unsubscribe(shared_from_this(), topics);
      return sendJson({{"op", "unsubscribed"}, {"topics", topics}});
    }
    std::map<std::string, std::int64_t> since;
    if (message.contains("since")) {
      const auto& s = message["since"];
      if (s.is_number_integer()) {
        for (const auto& topic : topics) since[topic] = s.get<std::int64_t>();
      } else if (s.is_object()) {
        for (const auto& [topic, seq] : s.items()) {
          if (!seq.is_number_integer())
            return sendJson({{"op", "error"}, {"code", "invalid_argument"}, {"field", "since"},
                             {"detail", "since." + topic + " must be an integer seq"}});
          since[topic] = seq.get<std::int64_t>();
        }
      } else {
        return sendJson({{"op", "error"}, {"code", "invalid_argument"}, {"field", "since"},
                         {"detail", "since must be a seq number or an object {topic: seq}"}});
      }
    }
    // Acknowledge before the backlog: the ack goes out first because backlog deliveries are
    // posted to this strand after this handler returns.
    auto seqs = server_.hub().subscribe(shared_from_this(), topics, since);
    enqueue(std::make_shared<const std::string>(
        nlohmann::json({{"op", "subscribed"}, {"topics", topics}, {"seq", seqs}}).dump()));
  }

  void sendJson(const nlohmann::json& value) { enqueue(std::make_shared<const std::string>(value.dump())); }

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
      self->writing_ = false;
      if (ec) return self->finish();
      if (!self->queue_.empty()) self->queue_.pop_front();
      if (self->pending_close_) return self->sendClose();
      if (!self->queue_.empty()) self->writeNext();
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

// ---------------------------------------------------------------------------------------------
// HTTP session.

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

  void start(bool over_capacity) {
    over_capacity_ = over_capacity;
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
  void readHeader() {
    idle_ = true;
    header_parser_.emplace();
    header_parser_->header_limit(16 * 1024);
    header_parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
    // The first request gets the header timeout; later ones on a kept-alive connection the idle timeout.
    stream_.expires_after(seconds(requests_ == 0 ? server_.config().server.header_timeout_s
                                                 : server_.config().server.idle_timeout_s));
    http::async_read_header(stream_, buffer_, *header_parser_,
                            [self = shared_from_this()](beast::error_code ec, std::size_t) { self->onHeader(ec); });
  }

  void onHeader(beast::error_code ec) {
    idle_ = false;
    if (ec) {
      if (ec == http::error::header_limit) {
        request_ = {};
        keep_alive_ = false;
        return send(problemResponse(Code::payload_too_large, "request header larger than 16 KiB", "header"));
      }
      if (ec != http::error::end_of_stream && ec != net::error::operation_aborted)
        spdlog::debug("reading a request header from {} failed: {}", remote_address_, ec.message());
      return close();
    }
    ++requests_;
    started_ = Clock::now();
    stream_.expires_after(seconds(server_.config().server.header_timeout_s));
    const auto& header = header_parser_->get();
    request_ = {};
    request_.method = std::string(header.method_string());
    request_.target = std::string(header.target());
    const auto question = request_.target.find('?');
    request_.path = urlDecode(request_.target.substr(0, question));
    if (question != std::string::npos) parseQuery(request_.target.substr(question + 1), request_.query);
    for (const auto& field : header) request_.headers[lower(field.name_string())] = std::string(field.value());
    request_.request_id = request_.header("x-request-id");
    if (request_.request_id.empty() || request_.request_id.size() > 128) request_.request_id = store::newId("req");
    request_.remote_address = remote_address_;
    request_.remote_loopback = remote_loopback_;
    keep_alive_ = header.keep_alive() && !shutting_down_;
    route_name_ = "unmatched";

    if (over_capacity_) {
      keep_alive_ = false;
      return send(problemResponse(Code::unavailable, "too many open connections (server.max_connections)"));
    }
    if (request_.path.empty() || request_.path.front() != '/' || request_.path.find("/../") != std::string::npos)
      return fail(Error(Code::invalid_argument, "bad request target '" + request_.target + "'", "target"));

    const bool api = request_.path.rfind("/api/", 0) == 0;
    if (websocket::is_upgrade(header)) {
      route_name_ = "/api/v1/events";
      if (request_.path != "/api/v1/events")
        return fail(Error(Code::not_found, "no WebSocket endpoint at '" + request_.path + "'", "path"));
      if (!authorized()) return fail(Error(Code::unauthorized, "missing or invalid bearer token", "Authorization"));
      observe(101);
      auto ws = std::make_shared<WsSession>(server_, stream_.release_socket());
      listener_->track(ws);
      ws->run(header_parser_->release());
      return;
    }

    auto match = server_.router().match(request_.method, request_.path);
    if (!match.route) {
      if (!api && (request_.method == "GET" || request_.method == "HEAD")) return serveStatic();
      if (!match.allowed.empty()) {
        std::string allow;
        for (const auto& m : match.allowed) allow += (allow.empty() ? "" : ", ") + m;
        auto response = problemResponse(Code::method_not_allowed,
                                        "method " + request_.method + " is not allowed on " + request_.path +
                                            " (allowed: " + allow + ")",
                                        "method", request_.path, request_.request_id);
        response.header("Allow", allow);
        return discardThen(std::move(response));
      }
      return discardThen(problemResponse(Code::not_found, "no route for " + request_.method + " " + request_.path,
                                         "path", request_.path, request_.request_id));
    }
    route_ = match.route;
    route_name_ = route_->pattern;
    request_.route = route_->pattern;
    request_.params = std::move(match.params);
    if (!route_->public_route && !authorized())
      return discardThen(problemResponse(Code::unauthorized, "missing or invalid bearer token", "Authorization",
                                         request_.path, request_.request_id));
    if (lower(request_.header("expect")) == "100-continue") return sendContinue();
    readBody();
  }

  bool authorized() const {
    const auto& auth = server_.config().auth;
    if (auth.tokens.empty()) return true;
    if (remote_loopback_ && !auth.required_for_loopback) return true;
    if (tokenAccepted(server_, request_.header("authorization"))) return true;
    // Browsers cannot set headers on WebSocket upgrades: accept ?access_token= there only.
    return request_.path == "/api/v1/events" && request_.query.count("access_token") &&
           tokenAccepted(server_, "Bearer " + request_.query.at("access_token"));
  }

  void sendContinue() {
    auto res = std::make_shared<http::response<http::empty_body>>(http::status::continue_, 11);
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      self->readBody();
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
    body_parser_.emplace(std::move(*header_parser_));
    body_parser_->body_limit(limit);
    stream_.expires_after(seconds(server_.config().server.body_timeout_s));
    http::async_read(stream_, buffer_, *body_parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec == http::error::body_limit) {
        self->keep_alive_ = false;
        return self->send(problemResponse(Code::payload_too_large, "body exceeds the limit", "body",
                                          self->request_.path, self->request_.request_id));
      }
      if (ec) {
        spdlog::debug("reading body of {} failed: {}", self->request_.target, ec.message());
        return self->close();
      }
      self->request_.body = std::move(self->body_parser_->get().body());
      self->invoke();
    });
  }

  void invoke() {
    // The reply holds the session alive until the (possibly asynchronous) handler answers.
    auto self = shared_from_this();
    auto replied = std::make_shared<std::atomic<bool>>(false);
    Reply reply = [self, replied](Response response) {
      if (replied->exchange(true)) return;
      net::post(self->stream_.get_executor(), [self, response = std::move(response)]() mutable {
        self->send(std::move(response));
      });
    };
    try {
      route_->handler(request_, reply);
    } catch (const Error& e) {
      if (!replied->load()) reply(problemResponse(e, request_.path, request_.request_id));
    } catch (const std::exception& e) {
      spdlog::error("handler {} {} failed: {}", request_.method, request_.path, e.what());
      if (!replied->load())
        reply(problemResponse(Code::internal, "internal error", "", request_.path, request_.request_id));
    }
  }

  // ---- streaming bodies (uploads): chunks go straight to the route's sink.
  void startSink() {
    try {
      sink_ = route_->sink(request_);
    } catch (const Error& e) {
      return discardThen(problemResponse(e, request_.path, request_.request_id));
    }
    stream_parser_.emplace(std::move(*header_parser_));
    stream_parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
    if (stream_parser_->is_done()) return finishSink();
    readChunk();
  }

  void readChunk() {
    auto& body = stream_parser_->get().body();
    body.data = chunk_.data();
    body.size = chunk_.size();
    stream_.expires_after(seconds(server_.config().server.body_timeout_s));
    http::async_read_some(stream_, buffer_, *stream_parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec == http::error::need_buffer) ec = {};
      if (ec) {
        self->sink_->abort();
        self->sink_.reset();
        return self->close();
      }
      const std::size_t got = self->chunk_.size() - self->stream_parser_->get().body().size;
      try {
        if (got) self->sink_->write(self->chunk_.data(), got);
      } catch (const Error& e) {
        self->sink_->abort();
        self->sink_.reset();
        self->keep_alive_ = false;
        return self->send(problemResponse(e, self->request_.path, self->request_.request_id));
      }
      if (self->stream_parser_->is_done()) return self->finishSink();
      self->readChunk();
    });
  }

  void finishSink() {
    Response response;
    try {
      response = sink_->finish();
    } catch (const Error& e) {
      response = problemResponse(e, request_.path, request_.request_id);
    }
    sink_.reset();
    send(std::move(response));
  }

  // An early answer (error before the body was read): the body is not consumed, so the
  // connection cannot be reused.
  void discardThen(Response response) {
    const bool has_body = header_parser_->content_length().value_or(0) > 0 || header_parser_->chunked();
    if (has_body) keep_alive_ = false;
    send(std::move(response));
  }

  void fail(const Error& error) {
    keep_alive_ = false;
    send(problemResponse(error, request_.path, request_.request_id));
  }

  void serveStatic() {
    route_name_ = "static";
    namespace fs = std::filesystem;
    std::string relative = request_.path == "/" ? "index.html" : request_.path.substr(1);
    const fs::path root = server_.webRoot();
    fs::path file = (root / relative).lexically_normal();
    const auto root_text = root.lexically_normal().string();
    std::error_code ec;
    if (file.string().rfind(root_text, 0) != 0)
      return discardThen(problemResponse(Code::not_found, "not found", "path", request_.path, request_.request_id));
    if (fs::is_directory(file, ec)) file /= "index.html";
    if (!fs::is_regular_file(file, ec)) {
      // Single-page app: unknown paths without an extension get index.html.
      if (fs::path(relative).has_extension() || !fs::is_regular_file(root / "index.html", ec))
        return discardThen(
            problemResponse(Code::not_found, "no file " + request_.path, "path", request_.path, request_.request_id));
      file = root / "index.html";
    }
    Response response;
    response.file_path = file.string();
    response.content_type = mimeType(file.string());
    response.header("Cache-Control", "no-cache");
    send(std::move(response));
  }

  void observe(int status) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - started_).count();
    server_.metrics().observeRequest(route_name_, request_.method, status, elapsed);
    spdlog::debug("{} {} {} {} {:.1f}ms {}", request_.remote_address, request_.method, request_.target, status,
                  elapsed * 1e3, request_.request_id);
  }

  void send(Response response) {
    if (response.status >= 500) spdlog::warn("{} {} -> {} {}", request_.method, request_.target, response.status, response.body);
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
  std::array<char, 256 * 1024> chunk_{};
  std::unique_ptr<BodySink> sink_;
  Request request_;
  const Route* route_ = nullptr;
  std::string route_name_ = "unmatched";
  std::string remote_address_;
  bool remote_loopback_ = false;
  bool keep_alive_ = true;
  bool idle_ = true;
  bool shutting_down_ = false;
  bool over_capacity_ = false;
  long requests_ = 0;
  Clock::time_point started_ = Clock::now();
};

void Listener::Impl::accept() {
  acceptor.async_accept(net::make_strand(ioc), [self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
    if (self->closed) return;
    if (!ec) {
      beast::error_code ignored;
      socket.set_option(tcp::no_delay(true), ignored);
      const bool over = self->server.metrics().open_connections.load() >= self->server.config().server.max_connections;
      auto session = std::make_shared<HttpSession>(self, std::move(socket));
      self->track(session);
      session->start(over);
    } else if (ec != net::error::operation_aborted) {
      spdlog::warn("accept failed: {}", ec.message());
    }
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
