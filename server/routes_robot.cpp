// Robot: GET /api/v1/robot (state), POST /api/v1/robot/stop, POST /api/v1/robot/alignment, and the
// `robot` event topic (state at <= 10 Hz, plus every connected/disconnected transition).
#include <spdlog/spdlog.h>

#include <chrono>

#include <cmath>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/mapping/map_builder.h"
#include "engine/robot/robot_link.h"
#include "engine/scan/image_codec.h"
#include "engine/task/pick_drop.h"
#include "server/http/problem.h"
#include "server/job_runner.h"
#include "server/map_library.h"
#include "server/routes_common.h"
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

namespace {

nlohmann::json poseJson(const Pose2D& p) { return {{"x", p.x}, {"y", p.y}, {"yaw", p.yaw}}; }

double coordinate(const nlohmann::json& object, const char* key, const std::string& field) {
  const std::string name = field + "." + key;
  if (!object.is_object() || !object.contains(key) || !object[key].is_number() ||
      !std::isfinite(object[key].get<double>()) || std::abs(object[key].get<double>()) > 1e4)
    throw Error(Code::invalid_argument, name + " must be a finite number (map frame, metres or radians)", name);
  return object[key].get<double>();
}

Eigen::Vector2d floorPoint(const nlohmann::json& value, const std::string& field) {
  if (!value.is_object()) throw Error(Code::invalid_argument, field + " must be {\"x\": .., \"y\": ..} (map frame, metres)", field);
  return {coordinate(value, "x", field), coordinate(value, "y", field)};
}

/// The robot stands on the map's grid, not inside an obstacle (Error naming `field` otherwise).
void checkStandPoint(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& xy, const std::string& field) {
  const Eigen::Vector2i cell = grid.cellOf(xy);
  if (!grid.inside(cell.x(), cell.y())) {
    const Eigen::Vector2d far = grid.origin + grid.resolution * Eigen::Vector2d(grid.width, grid.height);
    throw Error(Code::invalid_argument,
                field + " (" + std::to_string(xy.x()) + ", " + std::to_string(xy.y()) + ") is outside the map (x " +
                    std::to_string(grid.origin.x()) + ".." + std::to_string(far.x()) + ", y " +
                    std::to_string(grid.origin.y()) + ".." + std::to_string(far.y()) + ")",
                field);
  }
  if (grid.at(cell.x(), cell.y()) == mapping::CellState::obstacle)
    throw Error(Code::invalid_argument, field + " is inside an obstacle cell of the map: the robot cannot stand there",
                field);
}

}  // namespace

nlohmann::json alignmentJson(const store::AlignmentRow& a) {
  const task::Alignment alignment{a.robot_in_map, a.robot_in_odom};
  const task::Transform2D t = alignment.mapFromOdom();
  nlohmann::json input = nlohmann::json::parse(a.input_json, nullptr, false);
  return {{"map_id", a.map_id},
          {"pose", poseJson(a.robot_in_map)},
          {"odom_pose", poseJson(a.robot_in_odom)},
          {"map_from_odom", {{"x", t.x}, {"y", t.y}, {"yaw", t.yaw}}},
          {"method", a.method},
          {"input", input.is_discarded() ? nlohmann::json(nullptr) : input},
          {"created", a.created}};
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

  router.add({.method = "GET", .pattern = "/api/v1/robot", .handler = [&services, link, link_name](Request&, Reply reply) {
                nlohmann::json out = robotStateJson(link->state(), link_name);
                const auto alignment = services.store.latestAlignment();
                out["alignment"] = alignment ? alignmentJson(*alignment) : nlohmann::json(nullptr);
                reply(Response::json(out));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/robot/stop", .handler = [&services, link, link_name](Request& request, Reply reply) {
                // A service call with a timeout: run it off the I/O thread.
                const std::string path = request.path;
                // With no robot configured nothing can be stopped: say so (503, as openapi documents).
                if (link_name == "none")
                  throw Error(Code::unavailable, "no robot configured (robot.link: none): nothing to stop",
                              "robot.link");
                // Stop means stop: a running job is canceled too (it ends `canceled`).
                nlohmann::json canceled = nullptr;
                if (services.jobs) {
                  if (const auto running = services.jobs->running()) {
                    try {
                      canceled = services.jobs->cancel(*running).id;
                    } catch (const Error& e) {
                      spdlog::info("robot stop: job {} not canceled: {}", *running, e.what());
                    }
                  }
                }
                services.robot_work.post([link, reply, path, link_name, canceled] {
                  try {
                    link->stop();
                    reply(Response::json({{"stopped", true},
                                          {"canceled_job", canceled},
                                          {"robot", robotStateJson(link->state(), link_name)}}));
                  } catch (const Error& e) {
                    reply(problemResponse(e, path));
                  }
                });
              }});

  // The head camera's next colour frame as a PNG (the web app's Robot page polls it). Waiting for
  // a frame is robot I/O: off the I/O thread.
  router.add({.method = "GET", .pattern = "/api/v1/robot/camera.png", .handler = [&services, link, link_name](Request& request, Reply reply) {
                if (link_name == "none")
                  throw Error(Code::unavailable, "no robot configured (robot.link: none): no camera", "robot.link");
                if (!link->state().connected)
                  throw Error(Code::unavailable, "the robot is not connected: no camera frame", "robot");
                const std::string path = request.path;
                services.robot_work.post([link, reply, path] {
                  try {
                    const robot::CameraFrame frame = link->cameraFrame(2.0);
                    if (frame.width <= 0 || frame.rgb.size() != static_cast<std::size_t>(frame.width) * frame.height * 3)
                      throw Error(Code::unavailable, "no head-camera frame within 2 s", "robot");
                    Response response;
                    response.content_type = "image/png";
                    const auto png = scan::encodePng(frame.rgb, frame.width, frame.height, scan::PngPixels::rgb);
                    response.body.assign(png.begin(), png.end());
                    response.header("Cache-Control", "no-store");
                    reply(std::move(response));
                  } catch (const Error& e) {
                    reply(problemResponse(e, path));
                  }
                });
              }});

  router.add({.method = "POST", .pattern = "/api/v1/robot/alignment", .handler = [&services, link](Request& request, Reply reply) {
                const nlohmann::json body = request.json();
                for (const auto& [key, value] : body.items())
                  if (key != "map_id" && key != "stand" && key != "face" && key != "points" && key != "pose")
                    throw Error(Code::invalid_argument,
                                "unknown field " + quoteInput(key) + " (fields: map_id, and stand + face, or points, or pose)",
                                key);
                if (!body.contains("map_id") || !body["map_id"].is_string() || body["map_id"].get<std::string>().empty())
                  throw Error(Code::invalid_argument, "map_id must be a string naming a ready map", "map_id");
                const std::string map_id = body["map_id"].get<std::string>();
                const int forms = int(body.contains("stand") || body.contains("face")) + int(body.contains("points")) +
                                  int(body.contains("pose"));
                if (forms != 1)
                  throw Error(Code::invalid_argument,
                              "give exactly one of: stand + face (two floor points), points [stand, face], or pose {x, y, yaw}",
                              "pose");
                // Two floor points (where the robot stands, a point it faces) or a full pose, map frame.
                Pose2D robot_in_map;
                std::string method = "two_points";
                std::string stand_field = "stand";
                nlohmann::json input;
                if (body.contains("pose")) {
                  const auto& p = body["pose"];
                  if (!p.is_object()) throw Error(Code::invalid_argument, "pose must be {x, y, yaw} (map frame)", "pose");
                  robot_in_map = {coordinate(p, "x", "pose"), coordinate(p, "y", "pose"), coordinate(p, "yaw", "pose")};
                  robot_in_map.yaw = wrapAngle(robot_in_map.yaw);
                  method = "pose";
                  stand_field = "pose";
                  input = {{"pose", poseJson(robot_in_map)}};
                } else {
                  std::string face_field = "face";
                  Eigen::Vector2d stand, face;
                  if (body.contains("points")) {
                    const auto& pts = body["points"];
                    if (!pts.is_array() || pts.size() != 2)
                      throw Error(Code::invalid_argument, "points must be [stand, face]: two {x, y} floor points", "points");
                    stand_field = "points[0]";
                    face_field = "points[1]";
                    stand = floorPoint(pts[0], stand_field);
                    face = floorPoint(pts[1], face_field);
                  } else {
                    if (!body.contains("stand")) throw Error(Code::invalid_argument, "stand {x, y} is required with face", "stand");
                    if (!body.contains("face")) throw Error(Code::invalid_argument, "face {x, y} is required with stand", "face");
                    stand = floorPoint(body["stand"], "stand");
                    face = floorPoint(body["face"], "face");
                  }
                  try {
                    robot_in_map = task::poseFromTwoPoints(stand, face);
                  } catch (const Error& e) {
                    throw Error(e.code(), e.what(), e.field() == "face" ? face_field : e.field());
                  }
                  input = {{"stand", {{"x", stand.x()}, {"y", stand.y()}}}, {"face", {{"x", face.x()}, {"y", face.y()}}}};
                }
                const auto map = services.store.map(map_id);
                if (!map) throw Error(Code::not_found, "no map " + quoteInput(map_id), "map_id");
                if (map->state != toString(MapState::ready))
                  throw Error(Code::conflict, "map " + map_id + " is " + map->state + "; alignment needs a ready map", "map_id");
                if (!link->state().connected)
                  throw Error(Code::conflict,
                              "the robot is not connected (robot.link " + services.config.robot.link +
                                  "): the alignment ties the map to the robot's odometry, which needs the robot",
                              "robot");
                // The map's grid is read from its file: off the I/O thread.
                offload(services.files, request, reply,
                        [&services, link, map_id, robot_in_map, method, input, stand_field] {
                          const auto loaded = services.maps->loaded(map_id);
                          checkStandPoint(loaded->grid, {robot_in_map.x, robot_in_map.y}, stand_field);
                          const robot::RobotState state = link->state();
                          if (!state.connected)
                            throw Error(Code::conflict, "the robot disconnected before its pose was read", "robot");
                          store::AlignmentRow row;
                          row.map_id = map_id;
                          row.robot_in_map = robot_in_map;
                          row.robot_in_odom = state.odom_pose;
                          row.method = method;
                          row.input_json = dumpJson(input);
                          row.created = store::nowSeconds();
                          const bool replaced = services.store.alignment(map_id).has_value();
                          services.store.putAlignment(row);
                          services.hub.publish("maps/" + map_id, {{"event", "aligned"}, {"map_id", map_id},
                                                                  {"alignment", alignmentJson(row)}});
                          return Response::json(alignmentJson(row), replaced ? 200 : 201);
                        });
              }});
}

}  // namespace okrobot::server
