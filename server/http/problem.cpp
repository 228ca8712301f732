#include "server/http/problem.h"

namespace okrobot::server {

int httpStatusFor(Code code) {
  switch (code) {
    case Code::invalid_argument: return 400;
    case Code::invalid_config: return 400;
    case Code::unauthorized: return 401;
    case Code::not_found: return 404;
    case Code::method_not_allowed: return 405;
    case Code::conflict: return 409;
    case Code::canceled: return 409;
    case Code::precondition_failed: return 412;
    case Code::payload_too_large: return 413;
    case Code::unsupported_media: return 415;
    case Code::corrupt_input: return 422;
    case Code::not_implemented: return 501;
    case Code::unavailable: return 503;
    case Code::robot_link_lost: return 503;
    case Code::timeout: return 504;
    case Code::io_error: return 500;
    case Code::internal: return 500;
  }
  return 500;
}

namespace {
std::string titleFor(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 409: return "Conflict";
    case 412: return "Precondition Failed";
    case 413: return "Payload Too Large";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Content";
    case 501: return "Not Implemented";
    case 503: return "Service Unavailable";
    case 504: return "Gateway Timeout";
    default: return "Internal Server Error";
  }
}
}  // namespace

Response problemResponse(Code code, const std::string& detail, const std::string& field, const std::string& instance,
                         const std::string& request_id) {
  const int status = httpStatusFor(code);
  nlohmann::json body = {
      {"type", "https://okrobot.dev/problems/" + std::string(codeName(code))},
      {"title", titleFor(status)},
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
