#include "engine/core/error.h"

namespace okrobot {

std::string_view codeName(Code code) {
  switch (code) {
    case Code::invalid_argument: return "invalid_argument";
    case Code::invalid_config: return "invalid_config";
    case Code::not_found: return "not_found";
    case Code::conflict: return "conflict";
    case Code::payload_too_large: return "payload_too_large";
    case Code::unsupported_media: return "unsupported_media";
    case Code::unauthorized: return "unauthorized";
    case Code::method_not_allowed: return "method_not_allowed";
    case Code::corrupt_input: return "corrupt_input";
    case Code::precondition_failed: return "precondition_failed";
    case Code::unavailable: return "unavailable";
    case Code::robot_link_lost: return "robot_link_lost";
    case Code::timeout: return "timeout";
    case Code::canceled: return "canceled";
    case Code::not_implemented: return "not_implemented";
    case Code::io_error: return "io_error";
    case Code::internal: return "internal";
  }
  return "internal";
}

}  // namespace okrobot
