// GET /healthz, /readyz, /metrics (no auth), GET /api/v1 (index), and test-only debug routes.
#include "engine/core/error.h"
#include "engine/robot/robot_link.h"
#include "server/job_runner.h"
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

  // Home automation (Home Assistant's RESTful sensor wants a flat object with a `state` string):
  // offline (no robot link), error (run-stopped, or the last job failed within
  // jobs.status_error_minutes), busy (a job runs), idle.
  router.add({.method = "GET", .pattern = "/api/v1/status", .handler = [&services](Request&, Reply reply) {
                const robot::RobotState robot = services.robot.state();
                nlohmann::json job = nullptr;
                if (services.jobs)
                  if (const auto id = services.jobs->running())
                    if (const auto row = services.store.job(*id))
                      job = {{"id", row->id}, {"state", row->state}, {"phase", row->phase}, {"progress", row->progress},
                             {"pick", row->pick}, {"place", row->place}};
                const auto last = services.store.lastFinishedJob();
                const bool recent_failure = last && last->state == "failed" &&
                                            store::nowSeconds() - last->finished <
                                                services.config.jobs.status_error_minutes * 60;
                std::string state = "idle";
                std::string reason;
                if (!robot.connected) {
                  state = "offline";
                  reason = services.config.robot.link == "none" ? "no robot configured (robot.link: none)"
                                                                : "no joint_states from the robot";
                } else if (robot.runstopped) {
                  state = "error";
                  reason = "the robot is run-stopped";
                } else if (!job.is_null()) {
                  state = "busy";
                } else if (recent_failure) {
                  state = "error";
                  reason = "job " + last->id + " failed: " + last->error_code;
                }
                nlohmann::json last_json = nullptr;
                if (last)
                  last_json = {{"id", last->id}, {"state", last->state}, {"error_code", last->error_code},
                               {"finished", last->finished}};
                reply(Response::json(
                    {{"state", state},
                     {"reason", reason},
                     {"job", job},
                     {"queued", services.jobs ? services.jobs->queued() : 0},
                     {"last_job", last_json},
                     {"robot", {{"connected", robot.connected},
                                {"battery", robot.battery_percentage < 0 ? nlohmann::json(nullptr)
                                                                         : nlohmann::json(robot.battery_percentage)},
                                {"runstopped", robot.runstopped},
                                {"homed", robot.homed}}}}));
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

  // Test-only: hold the job queue (queued jobs wait, none starts) or release it.
  router.add({.method = "POST", .pattern = "/api/v1/debug/jobs/hold", .handler = [&services](Request& request, Reply reply) {
                const auto body = request.json();
                if (!body.contains("hold") || !body["hold"].is_boolean())
                  throw Error(Code::invalid_argument, "hold must be true or false", "hold");
                services.jobs->hold(body["hold"].get<bool>());
                reply(Response::json({{"hold", body["hold"]}, {"queued", services.jobs->queued()}}));
              }});
}

}  // namespace okrobot::server
