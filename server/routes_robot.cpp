// Robot: GET /api/v1/robot (state), POST /api/v1/robot/stop, POST /api/v1/robot/alignment, and the
// `robot` event topic (state at <= 10 Hz, plus every connected/disconnected transition).
#include <spdlog/spdlog.h>

#include <chrono>

#include "engine/core/error.h"
#include "engine/robot/robot_link.h"
#include "server/http/problem.h"
#include "server/server.h"

namespace okrobot::server {

nlohmann::json robotStateJson(const robot::RobotState& s, const std::string& link) {
  nlohmann::json joints = nlohmann::json::object();
  for (const auto& j : s.joints) joints[j.name] = {{"position", j.position}, {"velocity", j.velocity}, {"effort", j.effort}};
  return {
      {"link", link},
      {"connected", s.connected},
      {"mode", s.mode},
      {"runstopped", s.runstopped},
      {"homed", s.homed},
      {"battery", {{"voltage", s.battery_voltage},
                   {"percentage", s.battery_percentage < 0 ? nlohmann::json(nullptr) : nlohmann::json(s.battery_percentage)}}},
      {"pose", {{"frame", "odom"}, {"x", s.odom_pose.x}, {"y", s.odom_pose.y}, {"yaw", s.odom_pose.yaw}}},
      {"velocity", {{"linear", s.linear_velocity}, {"angular", s.angular_velocity}}},
      {"joints", joints},
      {"stamp_s", s.stamp_s},
      {"updates", s.updates},
  };
}

void addRobotRoutes(Services& services) {
  auto& router = services.router;
  auto* link = &services.robot;
  const std::string link_name = services.config.robot.link;

  // Telemetry onto the hub: at most 10 Hz, but every connection change at once.
  struct Throttle {
    std::mutex mutex;
    std::chrono::steady_clock::time_point last{};
    bool connected = false;
  };
  auto throttle = std::make_shared<Throttle>();
  const int subscription = link->subscribe([&services, throttle, link_name](const robot::RobotState& state) {
    const auto now = std::chrono::steady_clock::now();
    {
      std::lock_guard lock(throttle->mutex);
      const bool changed = state.connected != throttle->connected;
      if (!changed && now - throttle->last < std::chrono::milliseconds(100)) return;
      throttle->last = now;
      throttle->connected = state.connected;
    }
    services.hub.publish("robot", robotStateJson(state, link_name));
  });
  services.on_shutdown([link, subscription] { link->unsubscribe(subscription); });

  router.add({.method = "GET", .pattern = "/api/v1/robot", .handler = [link, link_name](Request&, Reply reply) {
                reply(Response::json(robotStateJson(link->state(), link_name)));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/robot/stop", .handler = [&services, link, link_name](Request& request, Reply reply) {
                // A service call with a timeout: run it off the I/O thread.
                const std::string path = request.path;
                // With no robot configured nothing can be stopped: say so (503, as openapi documents).
                if (link_name == "none")
                  throw Error(Code::unavailable, "no robot configured (robot.link: none): nothing to stop",
                              "robot.link");
                services.robot_work.post([link, reply, path, link_name] {
                  try {
                    link->stop();
                    reply(Response::json({{"stopped", true}, {"robot", robotStateJson(link->state(), link_name)}}));
                  } catch (const Error& e) {
                    reply(problemResponse(e, path));
                  }
                });
              }});

  router.add({.method = "POST", .pattern = "/api/v1/robot/alignment", .handler = [](Request& request, Reply) {
                request.json();
                throw Error(Code::not_implemented, "scan-to-robot alignment arrives with the mapping issue");
              }});
}

}  // namespace okrobot::server
