#include "server/http/problem.h"

namespace okrobot::server {

Response problemResponse(Code code, const std::string& detail, const std::string& field, const std::string& instance,
                         const std::string& request_id) {
  const int status = httpStatusFor(code);
  nlohmann::json body = {
      {"type", "https://okrobot.dev/problems/" + std::string(codeName(code))},
      {"title", std::string(titleFor(code))},
      {"status", status},
      {"detail", detail},
      {"code", std::string(codeName(code))},
  };
  if (!field.empty()) body["field"] = field;
  if (!instance.empty()) body["instance"] = instance;
  if (!request_id.empty()) body["request_id"] = request_id;
  Response r = Response::json(body, status);
  r.content_type = "application/problem+json";
  if (status == 401) r.header("WWW-Authenticate", "Bearer realm=\"okrobot\"");
  return r;
}

Response problemResponse(const Error& error, const std::string& instance, const std::string& request_id) {
  return problemResponse(error.code(), error.what(), error.field(), instance, request_id);
}

}  // namespace okrobot::server
