// Jobs API. Listing and reading work on the store now; creating jobs arrives with the
// pick-and-drop issue and answers not_implemented until then.
#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "server/routes_common.h"
#include "server/server.h"

namespace okrobot::server {

nlohmann::json jobJson(const store::JobRow& job) {
  nlohmann::json plan = nlohmann::json::parse(job.plan_json, nullptr, false);
  if (plan.is_discarded()) plan = nlohmann::json::object();
  return {{"id", job.id},          {"map_id", job.map_id},
          {"pick", job.pick},      {"place", job.place},
          {"state", job.state},    {"phase", job.phase},
          {"progress", job.progress}, {"attempts", job.attempts},
          {"error_code", job.error_code}, {"error_msg", job.error_msg},
          {"created", job.created}, {"updated", job.updated},
          {"plan", plan}};
}

void addJobRoutes(Services& services) {
  auto& router = services.router;
  router.add({.method = "GET", .pattern = "/api/v1/jobs", .handler = [&services](Request& request, Reply reply) {
                static const std::vector<std::string> kStates = {"",          "queued",   "executing", "canceling",
                                                                 "succeeded", "failed",   "canceled"};
                const std::string state = request.queryOr("state", "");
                if (std::find(kStates.begin(), kStates.end(), state) == kStates.end())
                  throw Error(Code::invalid_argument,
                              quoteInput(state) + " is not one of queued|executing|canceling|succeeded|failed|canceled",
                              "state");
                const int page_size =
                    static_cast<int>(parseIntField(request.queryOr("page_size", "50"), "page_size", 1, 500));
                auto [rows, next] = services.store.jobs(state, request.queryOr("page_token", ""), page_size);
                nlohmann::json jobs = nlohmann::json::array();
                for (const auto& row : rows) jobs.push_back(jobJson(row));
                reply(Response::json({{"jobs", jobs}, {"next_page_token", next}}));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/jobs/{id}", .handler = [&services](Request& request, Reply reply) {
                const auto job = services.store.job(request.params.at("id"));
                if (!job) throw Error(Code::not_found, "no job " + quoteInput(request.params.at("id")), "id");
                reply(Response::json(jobJson(*job)));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/jobs", .handler = [](Request& request, Reply) {
                request.json();  // bad bodies still get a 400 naming the problem
                throw Error(Code::not_implemented,
                            "pick-and-drop jobs arrive with the jobs issue; this server cannot run them yet");
              }});

  router.add({.method = "POST", .pattern = "/api/v1/jobs/{id}/cancel", .handler = [&services](Request& request, Reply) {
                if (!services.store.job(request.params.at("id")))
                  throw Error(Code::not_found, "no job " + quoteInput(request.params.at("id")), "id");
                throw Error(Code::not_implemented, "job cancellation arrives with the jobs issue");
              }});
}

}  // namespace okrobot::server
