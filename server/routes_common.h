#pragma once
/// Helpers the route files share: strict number parsing of request fields and the JSON shape of
/// rows that several areas return.

#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/core/thread_pool.h"
#include "engine/store/store.h"
#include "server/http/types.h"

namespace okrobot::server {

/// `text` as a non-negative decimal integer (digits only, no sign, no exponent, no spaces, at most
/// 2^63 - 1). Error(invalid_argument, field) naming the value otherwise.
std::uint64_t parseUnsignedField(const std::string& text, const std::string& field);

/// `text` as an integer in [min_value, max_value]; Error(invalid_argument, field) otherwise
/// ("1e9", "5abc", "1.9" and out-of-range values are refused, not truncated).
std::int64_t parseIntField(const std::string& text, const std::string& field, std::int64_t min_value,
                           std::int64_t max_value);

/// Run `fn` (blocking work: file reads, decoding, fsync) on `executor`, never on the I/O thread,
/// and answer with its Response. An Error it throws becomes problem+json, anything else a logged
/// 500. When the executor's queue is full the request is answered 503 with Retry-After at once.
/// The one helper every route uses for this (no copied post/try/catch blocks).
void offload(ThreadPool& executor, const Request& request, const Reply& reply, std::function<Response()> fn);

/// Size of the file at `path` in bytes, 0 when it does not exist or cannot be read.
std::uint64_t fileSizeOrZero(const std::string& path);

/// A scan row as the API shows it (stored info merged in, links).
nlohmann::json scanJson(const store::ScanRow& row);

}  // namespace okrobot::server
