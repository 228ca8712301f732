#pragma once
/// RFC 9457 problem+json responses built from the engine code table (engine/core/error.h).

#include <string>

#include "engine/core/error.h"
#include "server/http/types.h"

namespace okrobot::server {

// httpStatusFor(Code) and titleFor(Code) live in engine/core/error.h (one code table).

/// A problem+json response: type "https://okrobot.dev/problems/<code>", title, status, detail,
/// instance (the request path), the offending `field` when known, and `request_id`.
Response problemResponse(Code code, const std::string& detail, const std::string& field = {},
                         const std::string& instance = {}, const std::string& request_id = {});
Response problemResponse(const Error& error, const std::string& instance = {}, const std::string& request_id = {});

}  // namespace okrobot::server
