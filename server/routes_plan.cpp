// POST /api/v1/maps/{id}/plan: a pick-and-drop plan preview on a ready map without a robot (both
// queries, both base goals within the arm's reach, both A* paths, a reason per leg), computed on
// the engine pool and kept in memory (the last planning.previews_kept) for the occupancy overlay.
#include "server/routes_plan.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <optional>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/model/stretch_ik.h"
#include "engine/model/stretch_model.h"
#include "engine/store/store.h"
#include "server/map_library.h"
#include "server/routes_common.h"
#include "server/routes_query.h"

namespace okrobot::server {

namespace {

using nlohmann::json;

/// The Stretch model and its IK, read once; `error` says why not when the model is missing.
struct RobotModel {
  std::optional<model::StretchModel> model;
  std::unique_ptr<model::StretchIk> ik;
  std::string error;
};

std::shared_ptr<RobotModel> loadRobotModel() {
  auto out = std::make_shared<RobotModel>();
  try {
    out->model.emplace(model::StretchModel::load(model::StretchModel::defaultUrdfPath()));
    out->ik = std::make_unique<model::StretchIk>(*out->model);
  } catch (const Error& e) {
    out->error = e.what();
    spdlog::warn("plan previews unavailable: {}", out->error);
  }
  return out;
}

json poseJson(const Pose2D& p) { return {{"x", p.x}, {"y", p.y}, {"yaw", p.yaw}}; }

json ikJson(const model::IkSolution& ik, std::size_t tried) {
  json joints = json::object();
  for (const auto& [name, value] : ik.joints) joints[name] = value;
  return {{"status", model::toString(ik.status)},
          {"message", ik.message},
          {"tried", tried},
          {"base_translation_m", ik.base_translation_m},
          {"base_rotation_rad", ik.base_rotation_rad},
          {"joints", joints},
          {"position_error_m", ik.position_error_m}};
}

json queryJson(const query::QueryResult& r) {
  json cands = json::array();
  for (const auto& c : r.candidates) cands.push_back(candidateJson(c, ""));
  json out = {{"status", query::statusName(r.status)},
              {"reason", r.reason},
              {"parsed", {{"object", r.parsed.object}, {"color", r.parsed.color},
                          {"relation", query::relationName(r.parsed.relation)}, {"anchor", r.parsed.anchor},
                          {"anchor_color", r.parsed.anchor_color}}},
              {"best_similarity", r.best_similarity},
              {"threshold", r.threshold},
              {"candidates", cands}};
  if (r.anchor) out["anchor"] = candidateJson(*r.anchor, "");
  return out;
}

json legJson(const task::PlanLeg& leg) {
  json out = {{"text", leg.text}, {"ok", leg.ok()}, {"reason", leg.reason}, {"query", queryJson(leg.query)}};
  out["target"] = leg.target ? json{leg.target->x(), leg.target->y(), leg.target->z()} : json(nullptr);
  // The base goal: present once a placement candidate was scored (also when IK refused all:
  // then `ok` is false and `ik` says why the best candidate could not reach).
  const auto& pl = leg.placement;
  if (leg.target && (pl.ok() || pl.placement.reason == planning::PlanReason::target_out_of_reach)) {
    out["base_goal"] = {{"ok", pl.ok()},
                        {"reason", planning::toString(pl.placement.reason)},
                        {"pose", poseJson(pl.placement.pose)},
                        {"cell", {pl.placement.cell.i, pl.placement.cell.j}},
                        {"score", {{"distance_m", pl.placement.score.distance_m},
                                   {"standoff", pl.placement.score.standoff},
                                   {"clearance", pl.placement.score.clearance},
                                   {"total", pl.placement.score.total}}},
                        {"candidates", pl.placement.candidates},
                        {"ik", ikJson(pl.ik, pl.tried)}};
    out["base_goal"]["reach"] =
        leg.reach ? json{{"arm_blocked", leg.reach->arm_blocked},
                         {"camera_blocked", leg.reach->camera_blocked},
                         {"behind_obstacle", leg.behindObstacle()}}
                  : json(nullptr);
  } else {
    out["base_goal"] = nullptr;
  }
  if (leg.target && pl.ok()) {
    json waypoints = json::array();
    for (const auto& w : leg.path.waypoints) waypoints.push_back(poseJson(w));
    out["path"] = {{"ok", leg.path.ok()},
                   {"reason", planning::toString(leg.path.reason)},
                   {"waypoints", waypoints},
                   {"length_m", leg.path.length_m},
                   {"cost", leg.path.cost},
                   {"expanded", leg.path.expanded}};
  } else {
    out["path"] = nullptr;
  }
  return out;
}

json planJson(const StoredPlan& plan) {
  return {{"plan_id", plan.id},
          {"map_id", plan.map_id},
          {"frame", "map"},
          {"ok", plan.preview.ok()},
          {"start", poseJson(plan.start)},
          {"pick", legJson(plan.preview.pick)},
          {"place", legJson(plan.preview.place)},
          {"overlay", "/api/v1/maps/" + plan.map_id + "/occupancy.png?overlay=plan:" + plan.id}};
}

std::string requiredText(const json& body, const char* field) {
  if (!body.contains(field) || !body[field].is_string() || body[field].get<std::string>().empty() ||
      body[field].get<std::string>().size() > 500)
    throw Error(Code::invalid_argument, std::string(field) + " must be a non-empty string of at most 500 bytes", field);
  const std::string text = body[field].get<std::string>();
  if (query::parseQuery(text).object.empty())
    throw Error(Code::invalid_argument, std::string(field) + " " + quoteInput(text) + " names no object", field);
  return text;
}

double startNumber(const json& start, const char* key, bool required) {
  const std::string field = std::string("start.") + key;
  if (!start.contains(key)) {
    if (required) throw Error(Code::invalid_argument, field + " is required (metres, map frame)", field);
    return 0;
  }
  const json& v = start[key];
  if (!v.is_number() || !std::isfinite(v.get<double>()) || std::abs(v.get<double>()) > 1e4)
    throw Error(Code::invalid_argument, field + " must be a finite number within +-1e4", field);
  return v.get<double>();
}

Pose2D parseStart(const json& body) {
  if (!body.contains("start") || !body["start"].is_object())
    throw Error(Code::invalid_argument, "start must be an object {\"x\", \"y\", \"yaw\"} (map frame; yaw optional)",
                "start");
  const json& start = body["start"];
  for (const auto& [key, value] : start.items())
    if (key != "x" && key != "y" && key != "yaw")
      throw Error(Code::invalid_argument, "unknown field start." + quoteInput(key) + " (fields: x, y, yaw)",
                  "start." + key);
  return {startNumber(start, "x", true), startNumber(start, "y", true), startNumber(start, "yaw", false)};
}

}  // namespace

void PlanPreviews::put(std::shared_ptr<const StoredPlan> plan) {
  std::lock_guard lock(mutex_);
  plans_.push_front(std::move(plan));
  while (plans_.size() > capacity_) plans_.pop_back();
}

std::shared_ptr<const StoredPlan> PlanPreviews::find(const std::string& id, const std::string& map_id) const {
  std::lock_guard lock(mutex_);
  for (const auto& p : plans_)
    if (p->id == id) return p->map_id == map_id ? p : nullptr;
  return nullptr;
}

void addPlanRoutes(Services& services, const std::shared_ptr<MapLibrary>& library,
                   const std::shared_ptr<PlanPreviews>& previews) {
  const auto robot = loadRobotModel();
  services.router.add(
      {.method = "POST", .pattern = "/api/v1/maps/{id}/plan", .handler = [&services, library, previews, robot](Request& request, Reply reply) {
         const json body = request.json();
         if (!body.is_object()) throw Error(Code::invalid_argument, "the body must be a JSON object", "body");
         for (const auto& [key, value] : body.items())
           if (key != "pick" && key != "place" && key != "start")
             throw Error(Code::invalid_argument, "unknown field " + quoteInput(key) + " (fields: pick, place, start)", key);
         const std::string pick = requiredText(body, "pick");
         const std::string place = requiredText(body, "place");
         const Pose2D start = parseStart(body);
         const std::string map_id = request.params.at("id");
         if (!services.store.map(map_id)) throw Error(Code::not_found, "no map " + quoteInput(map_id), "id");
         if (!robot->ik)
           throw Error(Code::unavailable, "plan previews need the Stretch model: " + robot->error, "OKROBOT_URDF");
         offload(services.pool, request, reply, [&services, library, previews, robot, map_id, pick, place, start] {
           const auto map = library->loaded(map_id);  // 409 when not ready
           const perception::TextEncoder& encoder = mapTextEncoder(services, *map, map_id);
           auto stored = std::make_shared<StoredPlan>();
           stored->id = store::newId("plan");
           stored->map_id = map_id;
           stored->start = start;
           stored->preview = task::previewPickDrop(*map, encoder, *robot->ik, pick, place, start);
           const json out = planJson(*stored);
           previews->put(std::move(stored));
           return Response::json(out);
         });
       },
       .max_body_bytes = 16 * 1024});
}

mapping::OccupancyOverlay planOverlay(std::shared_ptr<const StoredPlan> plan) {
  return [plan](mapping::RgbImage& image, const mapping::ImageFrame& frame) {
    using Rgb = std::array<std::uint8_t, 3>;
    const Rgb start_rgb{30, 160, 60}, target_rgb{210, 30, 40}, link_rgb{120, 120, 120};
    const double ppm = frame.pixels_per_metre;
    const double width = std::max(2.0, 0.04 * ppm);
    const auto px = [&](double x, double y) { return frame.toPixel({x, y}); };
    const auto drawLeg = [&](const task::PlanLeg& leg, const Rgb& rgb) {
      const auto& w = leg.path.waypoints;
      for (std::size_t k = 1; k < w.size(); ++k) mapping::drawLine(image, px(w[k - 1].x, w[k - 1].y), px(w[k].x, w[k].y), rgb, width);
      const bool has_goal = leg.placement.ok() || leg.placement.placement.reason == planning::PlanReason::target_out_of_reach;
      if (has_goal && leg.target) {
        const Pose2D& g = leg.placement.placement.pose;
        const Eigen::Vector2d c = px(g.x, g.y);
        if (leg.target)
          mapping::drawLine(image, c, px(leg.target->x(), leg.target->y()), link_rgb, std::max(1.0, width / 2));
        // The Stretch's base is 0.34 m x 0.33 m: a 0.17 m circle; the arrow is base_link +x.
        mapping::drawRing(image, c, 0.17 * ppm, rgb, width);
        mapping::drawArrow(image, c, px(g.x + 0.35 * std::cos(g.yaw), g.y + 0.35 * std::sin(g.yaw)), rgb, width);
      }
      if (leg.target) mapping::drawCross(image, px(leg.target->x(), leg.target->y()), std::max(4.0, 0.08 * ppm), target_rgb, width);
    };
    drawLeg(plan->preview.pick, Rgb{30, 100, 230});
    drawLeg(plan->preview.place, Rgb{235, 130, 20});
    mapping::drawDisc(image, px(plan->start.x, plan->start.y), std::max(3.0, 0.08 * ppm), start_rgb);
  };
}

}  // namespace okrobot::server
