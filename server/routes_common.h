#pragma once
/// Helpers the route files share: strict number parsing of request fields and the JSON shape of
/// rows that several areas return.

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/store/store.h"

namespace okrobot::server {

/// `text` as a non-negative decimal integer (digits only, no sign, no exponent, no spaces, at most
/// 2^63 - 1). Error(invalid_argument, field) naming the value otherwise.
std::uint64_t parseUnsignedField(const std::string& text, const std::string& field);

/// `text` as an integer in [min_value, max_value]; Error(invalid_argument, field) otherwise
/// ("1e9", "5abc", "1.9" and out-of-range values are refused, not truncated).
std::int64_t parseIntField(const std::string& text, const std::string& field, std::int64_t min_value,
                           std::int64_t max_value);

/// A scan row as the API shows it (stored info merged in, links).
nlohmann::json scanJson(const store::ScanRow& row);

}  // namespace okrobot::server
