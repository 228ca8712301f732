// libFuzzer target for the HTTP request path in process, without sockets: Beast's parser, then
// buildRequest -> dispatchRequest -> the route's handler or body sink -> problem+json bodies,
// exactly as HttpSession drives them. Whatever the bytes, nothing may crash, leak or throw out,
// and every JSON answer must be valid JSON (built with ASan + UBSan).
#include <utility>  // before Asio headers (Boost 1.74 with g++ 12)

#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <future>
#include <memory>

#include "engine/core/config.h"
#include "engine/core/error.h"
#include "server/http/dispatch.h"
#include "server/server.h"

namespace {

namespace http = boost::beast::http;
using namespace okrobot;
using namespace okrobot::server;

Server& theServer() {
  static Server* server = [] {
    spdlog::set_level(spdlog::level::off);
    const auto dir = std::filesystem::temp_directory_path() / ("okrobot-fuzz-http-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    Config config = parseConfig("", {"auth.tokens=[t0k]", "engine.threads=1", "uploads.max_bytes=1048576"});
    config.data_dir = dir.string();
    // Lives for the whole fuzzing run, and is shut down in order at exit, before the statics its
    // threads use are destroyed (left running, a worker once read a freed atomic as libFuzzer
    // exited; the leak check runs after this).
    static Server* const made = new Server(config);
    std::atexit([] { delete made; });
    return made;
  }();
  return *server;
}

void checkAnswer(const Response& response) {
  if (response.content_type.find("json") == std::string::npos) return;
  if (!nlohmann::json::accept(response.body)) std::abort();  // an answer that is not JSON is a bug
  if (response.status < 100 || response.status > 599) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Server& server = theServer();
  http::request_parser<http::string_body> parser;
  parser.header_limit(16 * 1024);
  parser.body_limit(1 << 20);
  parser.eager(true);
  boost::beast::error_code ec;
  parser.put(boost::asio::buffer(data, size), ec);
  if (ec || !parser.is_header_done()) return 0;  // HttpSession answers these 400 without routing
  const auto& message = parser.get();
  Request request;
  request.remote_address = "127.0.0.1";
  request.remote_loopback = true;
  if (auto refusal = buildRequest(message.base(), request)) {
    checkAnswer(*refusal);
    return 0;
  }
  Dispatch dispatch = dispatchRequest(server, request, false);
  if (dispatch.kind == Dispatch::Kind::respond) {
    if (dispatch.response.file_path.empty()) checkAnswer(dispatch.response);
    return 0;
  }
  if (dispatch.kind != Dispatch::Kind::invoke) return 0;
  request.body = message.body();
  if (dispatch.route->sink) {
    try {
      auto sink = dispatch.route->sink(request);
      sink->write(request.body.data(), request.body.size());
      checkAnswer(sink->finish());
    } catch (const Error&) {
    }
    return 0;
  }
  auto answer = std::make_shared<std::promise<Response>>();
  auto replied = std::make_shared<std::atomic<bool>>(false);
  invokeHandler(*dispatch.route, request, [answer, replied](Response response) {
    if (!replied->exchange(true)) answer->set_value(std::move(response));
  });
  auto future = answer->get_future();
  if (future.wait_for(std::chrono::seconds(10)) != std::future_status::ready) std::abort();  // a lost reply
  checkAnswer(future.get());
  return 0;
}
