#pragma once
/// JSON and text at the trust boundary: output that cannot throw, input parsed with bounds.
/// Everything that serializes a value someone else supplied (request fields, file names, scan
/// metadata) goes through `dumpJson`; everything that parses untrusted JSON goes through
/// `parseJsonBounded`. Free functions, thread-safe.

#include <cstddef>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace okrobot {

/// Serialize `value` compactly (or with `indent` >= 0). Never throws: invalid UTF-8 in strings
/// is replaced with U+FFFD rather than raising nlohmann's type_error 316.
std::string dumpJson(const nlohmann::json& value, int indent = -1);

/// Limits for `parseJsonBounded`.
struct JsonLimits {
  std::size_t max_bytes = 16u << 20;  ///< text longer than this is refused before parsing
  int max_depth = 64;                 ///< nesting of arrays/objects; deeper is refused
};

/// Parse untrusted JSON text. Throws Error(`code`, field = `field`) naming what is wrong when the
/// text is too long, nested deeper than `limits.max_depth`, not valid JSON, or contains strings
/// that are not valid UTF-8. Depth is checked while parsing (a SAX callback), so a 200k-deep
/// array costs no stack and no memory before it is refused.
nlohmann::json parseJsonBounded(std::string_view text, const std::string& field, const JsonLimits& limits = {},
                                int code = -1);

/// True when `text` is well-formed UTF-8 (no overlongs, no surrogates, <= U+10FFFF).
bool validUtf8(std::string_view text);

/// `text` as it may appear inside an error message: at most `max_chars` bytes (then "..."),
/// control characters and invalid UTF-8 bytes written as \xNN, in single quotes.
std::string quoteInput(std::string_view text, std::size_t max_chars = 40);

}  // namespace okrobot
