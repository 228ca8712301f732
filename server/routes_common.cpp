#include "server/routes_common.h"

#include <charconv>
#include <filesystem>
#include <limits>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "server/http/problem.h"

#include <spdlog/spdlog.h>

namespace okrobot::server {

std::uint64_t parseUnsignedField(const std::string& text, const std::string& field) {
  return static_cast<std::uint64_t>(parseIntField(text, field, 0, std::numeric_limits<std::int64_t>::max()));
}

std::int64_t parseIntField(const std::string& text, const std::string& field, std::int64_t min_value,
                           std::int64_t max_value) {
  const auto refuse = [&] {
    return Error(Code::invalid_argument,
                 field + " must be an integer in " + std::to_string(min_value) + ".." + std::to_string(max_value) +
                     ", got " + quoteInput(text),
                 field);
  };
  const bool negative = !text.empty() && text.front() == '-';
  const std::string_view digits = std::string_view(text).substr(negative ? 1 : 0);
  if (digits.empty() || digits.size() > 19 || digits.find_first_not_of("0123456789") != std::string_view::npos)
    throw refuse();
  std::int64_t value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || value < min_value || value > max_value) throw refuse();
  return value;
}

void offload(ThreadPool& executor, const Request& request, const Reply& reply, std::function<Response()> fn) {
  auto task = [reply, fn = std::move(fn), path = request.path, id = request.request_id] {
    try {
      reply(fn());
    } catch (const Error& e) {
      reply(problemResponse(e, path, id));
    } catch (const std::exception& e) {
      spdlog::error("{}: {}", path, e.what());
      reply(problemResponse(Code::internal, "internal error", "", path, id));
    }
  };
  if (!executor.tryPost(std::move(task))) {
    Response busy = problemResponse(Code::overloaded, "the server is busy (work queue full); retry shortly",
                                    "engine.queue_limit", request.path, request.request_id);
    busy.header("Retry-After", "1");
    reply(std::move(busy));
  }
}

std::uint64_t fileSizeOrZero(const std::string& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  return ec ? 0 : size;
}

nlohmann::json scanJson(const store::ScanRow& row) {
  // A row written by an older build (or damaged) must not make the listing fail: bad info is shown empty.
  nlohmann::json info = nlohmann::json::parse(row.info_json, nullptr, false);
  if (!info.is_object()) info = nlohmann::json::object();
  info.erase("index_attempts");
  nlohmann::json out = {{"id", row.id},       {"name", row.name},         {"state", row.state},
                        {"size_bytes", row.size_bytes}, {"created", row.created}, {"updated", row.updated},
                        {"error", row.error}};
  for (const auto& [key, value] : info.items()) out[key] = value;
  out["links"] = {{"self", "/api/v1/scans/" + row.id},
                  {"thumbnail", "/api/v1/scans/" + row.id + "/thumbnail.jpg"},
                  {"frame", "/api/v1/scans/" + row.id + "/frames/{n}.jpg"},
                  {"depth", "/api/v1/scans/" + row.id + "/frames/{n}/depth.png"}};
  return out;
}

}  // namespace okrobot::server
