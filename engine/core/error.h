#pragma once
/// One error type and one code list for the whole engine and server (see STYLE.md).
/// Expected outcomes ("no path", "not found") are results, not errors; an Error is a fault:
/// bad input, bad config, a broken invariant or a lost resource.

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace okrobot {

/// The code table, written once: X(name, HTTP status, problem+json title). `Code`, `codeName`,
/// `httpStatusFor` and `titleFor` are all generated from it, so a new code cannot miss one of them.
/// Titles are the HTTP reason phrase of the status (what clients have always received).
/// Append new codes at the end of a group; names are stable (they appear in problem+json `type`,
/// in job `error_code` columns and in logs).
#define OKROBOT_ERROR_CODES(X)                                                                         \
  /* a request field or CLI flag has a bad value */                                                   \
  X(invalid_argument, 400, "Bad Request")                                                             \
  /* a config key is unknown or out of range (normally a start-up error) */                            \
  X(invalid_config, 400, "Bad Request")                                                               \
  /* the named resource does not exist */                                                             \
  X(not_found, 404, "Not Found")                                                                      \
  /* the resource is in a state that forbids the call */                                              \
  X(conflict, 409, "Conflict")                                                                        \
  /* a body or upload exceeds its limit */                                                            \
  X(payload_too_large, 413, "Payload Too Large")                                                      \
  /* wrong Content-Type */                                                                            \
  X(unsupported_media, 415, "Unsupported Media Type")                                                 \
  /* missing or wrong bearer token */                                                                 \
  X(unauthorized, 401, "Unauthorized")                                                                \
  /* the path exists, the method does not */                                                          \
  X(method_not_allowed, 405, "Method Not Allowed")                                                    \
  /* a file or stream is malformed */                                                                 \
  X(corrupt_input, 422, "Unprocessable Content")                                                      \
  /* a tus / idempotency precondition does not hold */                                                \
  X(precondition_failed, 412, "Precondition Failed")                                                  \
  /* a dependency is not ready: store, robot link */                                                  \
  X(unavailable, 503, "Service Unavailable")                                                          \
  /* the robot stopped answering during a command */                                                  \
  X(robot_link_lost, 503, "Service Unavailable")                                                      \
  /* a call did not finish in time */                                                                 \
  X(timeout, 504, "Gateway Timeout")                                                                  \
  /* the work was canceled by its caller (reported as 409: the resource was canceled) */              \
  X(canceled, 409, "Conflict")                                                                        \
  /* the capability exists in the API but not yet in the engine */                                    \
  X(not_implemented, 501, "Not Implemented")                                                          \
  /* the file system failed */                                                                        \
  X(io_error, 500, "Internal Server Error")                                                           \
  /* a broken invariant: a bug */                                                                     \
  X(internal, 500, "Internal Server Error")                                                           \
  /* an executor queue is full: retry later (the server adds Retry-After) */                          \
  X(overloaded, 503, "Service Unavailable")                                                          \
  /* the perception backend cannot run on this input (e.g. labels on a scan without ground truth) */   \
  X(perception_unavailable, 422, "Unprocessable Content")                                             \
  /* a map was built with another text encoder than the one asked to query it */                      \
  X(encoder_mismatch, 409, "Conflict")

/// Every failure the engine or server reports (see OKROBOT_ERROR_CODES for status and meaning).
enum class Code {
#define OKROBOT_ERROR_ENUM(name, status, title) name,
  OKROBOT_ERROR_CODES(OKROBOT_ERROR_ENUM)
#undef OKROBOT_ERROR_ENUM
};

/// One row of the code table.
struct CodeInfo {
  Code code;
  std::string_view name;   ///< stable snake_case name
  int http_status;         ///< 4xx or 5xx
  std::string_view title;  ///< problem+json `title`
};

/// Number of codes in the table.
inline constexpr std::size_t kCodeCount = 0
#define OKROBOT_ERROR_COUNT(name, status, title) +1
    OKROBOT_ERROR_CODES(OKROBOT_ERROR_COUNT)
#undef OKROBOT_ERROR_COUNT
    ;

/// The whole table, in declaration order (for tests, docs and metrics).
const std::array<CodeInfo, kCodeCount>& codeTable();

/// Stable snake_case name of a code, as used in problem+json `type` and `error_code` fields.
std::string_view codeName(Code code);

/// The HTTP status for an engine error code (the only such mapping in the project).
int httpStatusFor(Code code);

/// The problem+json `title` for a code.
std::string_view titleFor(Code code);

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
