// Jobs API: POST /api/v1/jobs (202 at once, persisted first, Idempotency-Key, gates), list, read
// (with history and webhook deliveries), cancel. The jobs themselves run in server/job_runner.cpp.
#include <cmath>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/robot/robot_link.h"
#include "engine/task/pick_drop.h"
#include "server/http/problem.h"
#include "server/job_runner.h"
#include "server/routes_common.h"
#include "server/server.h"
#include "server/webhooks.h"

namespace okrobot::server {

namespace {

constexpr const char* kScope = "POST /api/v1/jobs";

/// A 409 problem+json that names the gate that refused the job (`gate`: runstopped, not_homed,
/// low_battery, robot_link_lost, not_aligned).
Response gateProblem(const std::string& gate, const std::string& detail, const std::string& field,
                     const Request& request) {
  Response response = problemResponse(Code::conflict, detail, field, request.path, request.request_id);
  nlohmann::json body = nlohmann::json::parse(response.body, nullptr, false);
  if (body.is_object()) {
    body["gate"] = gate;
    response.body = dumpJson(body);
  }
  return response;
}

double finiteNumber(const nlohmann::json& value, const std::string& field, double limit) {
  if (!value.is_number() || !std::isfinite(value.get<double>()) || std::abs(value.get<double>()) > limit)
    throw Error(Code::invalid_argument, field + " must be a finite number within +-" + std::to_string(int(limit)), field);
  return value.get<double>();
}

/// [x, y, z] from an array of 3 numbers or an {x, y, z} object.
std::array<double, 3> point3(const nlohmann::json& value, const std::string& field) {
  std::array<double, 3> out{};
  if (value.is_array() && value.size() == 3) {
    for (int k = 0; k < 3; ++k) out[k] = finiteNumber(value[k], field + "[" + std::to_string(k) + "]", 1e4);
    return out;
  }
  if (value.is_object() && value.contains("x") && value.contains("y") && value.contains("z")) {
    out[0] = finiteNumber(value["x"], field + ".x", 1e4);
    out[1] = finiteNumber(value["y"], field + ".y", 1e4);
    out[2] = finiteNumber(value["z"], field + ".z", 1e4);
    return out;
  }
  throw Error(Code::invalid_argument, field + " must be [x, y, z] (map frame, metres)", field);
}

/// A confirmed target: a candidate of a /query answer (its `center`, and `extent` or its `min`
/// and `max`; other candidate fields are accepted and ignored). Normalised to {center, extent}.
nlohmann::json confirmedTarget(const nlohmann::json& value, const std::string& field) {
  if (!value.is_object())
    throw Error(Code::invalid_argument, field + " must be a candidate object with a center [x, y, z]", field);
  if (!value.contains("center"))
    throw Error(Code::invalid_argument, field + ".center is required (map frame, metres)", field + ".center");
  const auto center = point3(value["center"], field + ".center");
  std::array<double, 3> extent{0, 0, 0};
  if (value.contains("extent")) {
    extent = point3(value["extent"], field + ".extent");
  } else if (value.contains("min") && value.contains("max")) {
    const auto lo = point3(value["min"], field + ".min");
    const auto hi = point3(value["max"], field + ".max");
    for (int k = 0; k < 3; ++k) extent[k] = hi[k] - lo[k];
  }
  for (int k = 0; k < 3; ++k)
    if (extent[k] < 0)
      throw Error(Code::invalid_argument, field + ".extent must not be negative", field + ".extent");
  return {{"center", center}, {"extent", extent}};
}

std::string textField(const nlohmann::json& body, const char* field, const char* example) {
  if (!body.contains(field) || !body[field].is_string() || body[field].get<std::string>().empty() ||
      body[field].get<std::string>().size() > 500)
    throw Error(Code::invalid_argument,
                std::string(field) + " must be a non-empty string of at most 500 bytes, e.g. \"" + example + "\"", field);
  return body[field].get<std::string>();
}

/// The Idempotency-Key header: 1..255 visible ASCII characters; "" when absent.
std::string idempotencyKey(const Request& request) {
  const std::string key = request.header("idempotency-key");
  if (key.empty()) return key;
  bool ok = key.size() <= 255;
  for (const char c : key) ok = ok && c > 0x20 && c < 0x7f;
  if (!ok)
    throw Error(Code::invalid_argument, "Idempotency-Key must be 1..255 visible ASCII characters", "Idempotency-Key");
  return key;
}

Response replay(const store::IdempotencyRow& row, const std::string& hash, const Request& request) {
  if (row.request_hash != hash)
    return problemResponse(Code::corrupt_input,
                           "Idempotency-Key " + quoteInput(row.key) +
                               " was first used with a different request body; use a new key for a new job",
                           "Idempotency-Key", request.path, request.request_id);
  Response response;
  response.status = row.status;
  response.body = row.body;
  response.header("Idempotent-Replayed", "true");
  const nlohmann::json job = nlohmann::json::parse(row.body, nullptr, false);
  if (job.is_object() && job.contains("id") && job["id"].is_string())
    response.header("Location", "/api/v1/jobs/" + job["id"].get<std::string>());
  return response;
}

nlohmann::json jobDetailJson(Services& services, const store::JobRow& job) {
  nlohmann::json out = jobJson(job);
  nlohmann::json events = nlohmann::json::array();
  for (const auto& e : services.store.jobEvents(job.id)) {
    nlohmann::json data = nlohmann::json::parse(e.data_json, nullptr, false);
    events.push_back({{"seq", e.seq}, {"time", e.time}, {"data", data.is_discarded() ? nlohmann::json(nullptr) : data}});
  }
  out["events"] = events;
  nlohmann::json hooks = nlohmann::json::array();
  for (const auto& d : services.store.deliveries(job.id)) hooks.push_back(deliveryJson(d));
  out["webhooks"] = hooks;
  return out;
}

}  // namespace

void addJobRoutes(Services& services) {
  auto& router = services.router;
  router.add({.method = "GET", .pattern = "/api/v1/jobs", .handler = [&services](Request& request, Reply reply) {
                const std::string state = request.queryOr("state", "");
                if (!state.empty() && !parseJobState(state))
                  throw Error(Code::invalid_argument,
                              quoteInput(state) + " is not one of queued|executing|canceling|succeeded|failed|canceled",
                              "state");
                const int page_size =
                    static_cast<int>(parseIntField(request.queryOr("page_size", "50"), "page_size", 1, 500));
                auto [rows, next] = services.store.jobs(state, request.queryOr("page_token", ""), page_size,
                                                        request.queryOr("map_id", ""));
                nlohmann::json jobs = nlohmann::json::array();
                for (const auto& row : rows) jobs.push_back(jobJson(row));
                reply(Response::json({{"jobs", jobs}, {"next_page_token", next}}));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/jobs/{id}", .handler = [&services](Request& request, Reply reply) {
                const auto job = services.store.job(request.params.at("id"));
                if (!job) throw Error(Code::not_found, "no job " + quoteInput(request.params.at("id")), "id");
                reply(Response::json(jobDetailJson(services, *job)));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/jobs", .handler = [&services](Request& request, Reply reply) {
                const nlohmann::json body = request.json();
                for (const auto& [key, value] : body.items())
                  if (key != "map_id" && key != "pick" && key != "place" && key != "confirm" && key != "confirm_place")
                    throw Error(Code::invalid_argument,
                                "unknown field " + quoteInput(key) + " (fields: map_id, pick, place, confirm, confirm_place)",
                                key);
                if (!body.contains("map_id") || !body["map_id"].is_string() || body["map_id"].get<std::string>().empty())
                  throw Error(Code::invalid_argument, "map_id must be a string naming a ready map", "map_id");
                const std::string map_id = body["map_id"].get<std::string>();
                const std::string pick = textField(body, "pick", "blue mug");
                const std::string place = textField(body, "place", "kitchen sink");
                nlohmann::json stored_request = {{"pick", pick}, {"place", place}};
                if (body.contains("confirm") && !body["confirm"].is_null())
                  stored_request["confirm"] = confirmedTarget(body["confirm"], "confirm");
                if (body.contains("confirm_place") && !body["confirm_place"].is_null())
                  stored_request["confirm_place"] = confirmedTarget(body["confirm_place"], "confirm_place");

                // A retry replays the first answer, whatever changed since (robot, map).
                const std::string key = idempotencyKey(request);
                const auto digest = sha256(dumpJson(body));
                const std::string hash = toHex(digest.data(), digest.size());
                const double ttl_s = services.config.jobs.idempotency_ttl_h * 3600;
                const double now = store::nowSeconds();
                if (!key.empty()) {
                  if (const auto row = services.store.idempotent(kScope, key); row && row->created >= now - ttl_s) {
                    reply(replay(*row, hash, request));
                    return;
                  }
                }

                const auto map = services.store.map(map_id);
                if (!map) throw Error(Code::not_found, "no map " + quoteInput(map_id), "map_id");
                if (map->state != toString(MapState::ready))
                  throw Error(Code::conflict, "map " + map_id + " is " + map->state + "; jobs need a ready map", "map_id");
                const nlohmann::json result = nlohmann::json::parse(map->result_json, nullptr, false);
                const nlohmann::json backend =
                    result.is_object() && result.contains("backend") ? result["backend"] : nlohmann::json::object();
                if (!backend.value("semantic", false) || backend.value("embedding_dim", 0) <= 0)
                  throw Error(Code::conflict,
                              "map " + map_id + " is geometry-only (built with perception.backend " +
                                  backend.value("name", std::string("none")) +
                                  "): it has no embeddings to find " + quoteInput(pick) + "; rebuild it with a semantic backend",
                              "map_id");
                const auto server_backend = services.perception.info();
                if (backend.value("name", std::string()) != server_backend.backend ||
                    backend.value("model_id", std::string()) != server_backend.model_id)
                  throw Error(Code::encoder_mismatch,
                              "map " + map_id + " was built with " + backend.value("name", std::string()) + " (" +
                                  backend.value("model_id", std::string()) + "); this server encodes text with " +
                                  server_backend.backend + " (" + server_backend.model_id + ")",
                              "map_id");

                // Gates: refuse now rather than queue a job that cannot move the robot.
                const robot::RobotState robot_state = services.robot.state();
                if (const auto gate = task::checkGates(robot_state, taskOptionsFrom(services.config.jobs))) {
                  reply(gateProblem(task::failCodeName(gate->code), gate->message, "robot", request));
                  return;
                }
                if (!services.store.alignment(map_id)) {
                  reply(gateProblem("not_aligned",
                                    "map " + map_id + " has no alignment: tell the server where the robot stands "
                                                      "(POST /api/v1/robot/alignment) first",
                                    "map_id", request));
                  return;
                }

                store::JobRow job;
                job.id = store::newId("job");
                job.map_id = map_id;
                job.pick = pick;
                job.place = place;
                job.state = std::string(toString(JobState::queued));
                job.request_json = dumpJson(stored_request);
                job.plan_json = "{}";
                job.created = job.updated = now;
                const std::string answer = dumpJson(jobJson(job));
                store::IdempotentInsert idempotent{
                    .scope = kScope, .row = {key, hash, 202, answer, now}, .replace_before = now - ttl_s};
                bool inserted = false;
                try {
                  inserted = services.jobs->submit(job, key.empty() ? nullptr : &idempotent);
                } catch (const Error& e) {
                  if (e.code() != Code::overloaded) throw;
                  Response busy = problemResponse(e, request.path, request.request_id);
                  busy.header("Retry-After", "5");
                  reply(std::move(busy));
                  return;
                }
                if (!inserted) {
                  // A concurrent request with the same key won the insert: answer as its replay.
                  const auto row = services.store.idempotent(kScope, key);
                  if (!row) throw Error(Code::internal, "Idempotency-Key row vanished", "Idempotency-Key");
                  reply(replay(*row, hash, request));
                  return;
                }
                Response response;
                response.status = 202;
                response.body = answer;
                response.header("Location", "/api/v1/jobs/" + job.id);
                reply(std::move(response));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/jobs/{id}/cancel", .handler = [&services](Request& request, Reply reply) {
                const auto row = services.jobs->cancel(request.params.at("id"));
                reply(Response::json(jobJson(row)));
              }});
}

}  // namespace okrobot::server
