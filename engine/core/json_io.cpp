#include "engine/core/json_io.h"

#include <cstdio>

#include "engine/core/error.h"

namespace okrobot {

std::string dumpJson(const nlohmann::json& value, int indent) {
  return value.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace {

// Length of the UTF-8 sequence starting at text[i], or 0 when it is not a valid one.
std::size_t utf8SequenceLength(std::string_view text, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char c = byte(i);
  if (c < 0x80) return 1;
  std::size_t n = 0;
  unsigned min = 0;
  unsigned cp = 0;
  if ((c & 0xE0) == 0xC0) n = 2, min = 0x80, cp = c & 0x1F;
  else if ((c & 0xF0) == 0xE0) n = 3, min = 0x800, cp = c & 0x0F;
  else if ((c & 0xF8) == 0xF0) n = 4, min = 0x10000, cp = c & 0x07;
  else return 0;
  if (i + n > text.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (byte(i + k) & 0x3F);
  }
  if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

}  // namespace

bool validUtf8(std::string_view text) {
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t n = utf8SequenceLength(text, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

std::string quoteInput(std::string_view text, std::size_t max_chars) {
  std::string out = "'";
  std::size_t i = 0;
  while (i < text.size() && i < max_chars) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    const std::size_t n = utf8SequenceLength(text, i);
    if (n == 0 || c < 0x20 || c == 0x7F) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02X", c);
      out += hex;
      ++i;
      continue;
    }
    if (i + n > max_chars) break;  // never cut a character in half
    out.append(text.substr(i, n));
    i += n;
  }
  out += "'";
  if (i < text.size()) out += "... (" + std::to_string(text.size()) + " bytes)";
  return out;
}

nlohmann::json parseJsonBounded(std::string_view text, const std::string& field, const JsonLimits& limits,
                                int code) {
  const Code failure = code < 0 ? Code::invalid_argument : static_cast<Code>(code);
  if (text.size() > limits.max_bytes)
    throw Error(failure,
                field + " is " + std::to_string(text.size()) + " bytes of JSON, over the limit of " +
                    std::to_string(limits.max_bytes),
                field);
  bool too_deep = false;
  bool bad_utf8 = false;
  // The callback sees every token with its depth; returning false at an opening bracket would
  // only skip the value, so refuse by throwing once the limit is passed.
  const nlohmann::json::parser_callback_t guard = [&](int depth, nlohmann::json::parse_event_t event,
                                                      nlohmann::json& parsed) {
    if (depth > limits.max_depth) {
      too_deep = true;
      throw std::length_error("too deep");
    }
    if ((event == nlohmann::json::parse_event_t::key || event == nlohmann::json::parse_event_t::value) &&
        parsed.is_string() && !validUtf8(parsed.get_ref<const std::string&>())) {
      bad_utf8 = true;
      throw std::length_error("bad utf-8");
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text.begin(), text.end(), guard);
  } catch (const std::length_error&) {
    if (too_deep)
      throw Error(failure, field + " nests arrays/objects deeper than " + std::to_string(limits.max_depth) + " levels",
                  field);
    if (bad_utf8) throw Error(failure, field + " contains a string that is not valid UTF-8", field);
    throw;
  } catch (const nlohmann::json::exception& e) {  // syntax errors, numbers that overflow
    throw Error(failure, field + " is not valid JSON: " + std::string(e.what()), field);
  }
}

}  // namespace okrobot
