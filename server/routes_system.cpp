// GET /healthz, /readyz, /metrics (no auth), GET /api/v1 (index), and test-only debug routes.
#include "engine/core/error.h"
#include "server/server.h"

namespace okrobot::server {

void addSystemRoutes(Services& services) {
  auto& router = services.router;
  router.add({.method = "GET", .pattern = "/healthz", .handler = [](Request&, Reply reply) {
                reply(Response::json({{"status", "ok"}}));
              }, .public_route = true});

  router.add({.method = "GET", .pattern = "/readyz", .handler = [&services](Request&, Reply reply) {
                std::vector<std::string> reasons;
                if (!services.store.healthy()) reasons.push_back("store is not answering");
                if (services.pool.threadCount() == 0) reasons.push_back("engine has no workers");
                if (services.stopping()) reasons.push_back("server is shutting down");
                nlohmann::json body = {{"status", reasons.empty() ? "ready" : "not_ready"},
                                       {"reasons", reasons},
                                       {"store_schema", services.store.schemaVersion()},
                                       {"engine_threads", services.pool.threadCount()}};
                reply(Response::json(body, reasons.empty() ? 200 : 503));
              }, .public_route = true});

  router.add({.method = "GET", .pattern = "/metrics", .handler = [&services](Request&, Reply reply) {
                Response response;
                response.content_type = "text/plain; version=0.0.4; charset=utf-8";
                response.body = services.metrics.render();
                reply(std::move(response));
              }, .public_route = true});

  router.add({.method = "GET", .pattern = "/api/v1", .handler = [&services](Request&, Reply reply) {
                nlohmann::json routes = nlohmann::json::array();
                for (const auto& route : services.router.routes())
                  routes.push_back(route.method + " " + route.pattern);
                reply(Response::json({{"name", "okrobot"}, {"version", "0.1.0"}, {"routes", routes}}));
              }});

  if (!services.config.server.debug_routes) return;
  // Test-only: publish `repeat` copies of an event (with `pad_bytes` of padding) on a topic.
  router.add({.method = "POST", .pattern = "/api/v1/debug/publish", .handler = [&services](Request& request, Reply reply) {
                const auto body = request.json();
                const std::string topic = body.value("topic", "debug");
                if (!EventHub::validTopic(topic) || topic.back() == '*')
                  throw Error(Code::invalid_argument, "invalid topic '" + topic + "'", "topic");
                const int repeat = body.value("repeat", 1);
                if (repeat < 1 || repeat > 100000) throw Error(Code::invalid_argument, "repeat must be 1..100000", "repeat");
                const std::size_t pad = body.value("pad_bytes", 0);
                if (pad > (1u << 20)) throw Error(Code::invalid_argument, "pad_bytes must be <= 1 MiB", "pad_bytes");
                nlohmann::json data = body.value("data", nlohmann::json::object());
                if (pad) data["pad"] = std::string(pad, 'x');
                std::int64_t seq = 0;
                for (int i = 0; i < repeat; ++i) {
                  data["i"] = i;
                  seq = services.hub.publish(topic, data);
                }
                reply(Response::json({{"topic", topic}, {"last_seq", seq}}));
              }});
}

}  // namespace okrobot::server
