#pragma once
/// One error type and one code list for the whole engine and server (see STYLE.md).
/// Expected outcomes ("no path", "not found") are results, not errors; an Error is a fault:
/// bad input, bad config, a broken invariant or a lost resource.

#include <stdexcept>
#include <string>
#include <string_view>

namespace okrobot {

/// Every failure the engine or server reports. The server maps each to one HTTP status in
/// `httpStatusFor` (server/http/problem.cpp); keep the two lists in step.
enum class Code {
  invalid_argument,   ///< a request field or CLI flag has a bad value (400)
  invalid_config,     ///< a config key is unknown or out of range (start-up error)
  not_found,          ///< the named resource does not exist (404)
  conflict,           ///< the resource is in a state that forbids the call (409)
  payload_too_large,  ///< a body or upload exceeds its limit (413)
  unsupported_media,  ///< wrong Content-Type (415)
  unauthorized,       ///< missing or wrong bearer token (401)
  method_not_allowed, ///< the path exists, the method does not (405)
  corrupt_input,      ///< a file or stream is malformed (422)
  precondition_failed,///< a tus / idempotency precondition does not hold (412)
  unavailable,        ///< a dependency is not ready: store, robot link (503)
  robot_link_lost,    ///< the robot stopped answering during a command (503)
  timeout,            ///< a call did not finish in time (504)
  canceled,           ///< the work was canceled by its caller (499-style, reported as 409)
  not_implemented,    ///< the capability exists in the API but not yet in the engine (501)
  io_error,           ///< the file system failed (500)
  internal,           ///< a broken invariant: a bug (500)
};

/// Stable snake_case name of a code, as used in problem+json `type` and `error_code` fields.
std::string_view codeName(Code code);

/// The engine's exception. `field` names the offending request field, config key or file entry
/// when there is one (it is echoed in problem+json so a user knows what to fix).
class Error : public std::runtime_error {
 public:
  Error(Code code, std::string message, std::string field = {})
      : std::runtime_error(std::move(message)), code_(code), field_(std::move(field)) {}

  Code code() const noexcept { return code_; }
  const std::string& field() const noexcept { return field_; }

 private:
  Code code_;
  std::string field_;
};

}  // namespace okrobot
