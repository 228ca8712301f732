#include "server/map_library.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/mapping/map_file.h"
#include "engine/scan/scan.h"
#include "server/services.h"

namespace okrobot::server {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSceneEntry = "okrobot/scene.json";

double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

nlohmann::json backendJson(const perception::BackendInfo& info) {
  return {{"name", info.backend}, {"model_id", info.model_id}, {"embedding_dim", info.embedding_dim},
          {"semantic", info.semantic}};
}

nlohmann::json parseObject(const std::string& text) {
  nlohmann::json value = nlohmann::json::parse(text, nullptr, false);
  return value.is_object() ? value : nlohmann::json::object();
}

/// A phase as the builder reports it: a name, optionally followed by "N/M" frames
/// ("frames 120/900"); anything else after the name is ignored.
struct Phase {
  std::string name;
  int done = -1;
  int total = -1;
};

Phase parsePhase(const std::string& text) {
  Phase phase;
  const auto space = text.find(' ');
  phase.name = text.substr(0, space);
  if (space == std::string::npos) return phase;
  int done = 0, total = 0;
  if (std::sscanf(text.c_str() + space + 1, "%d/%d", &done, &total) == 2 && done >= 0 && total > 0) {
    phase.done = done;
    phase.total = total;
  }
  return phase;
}

nlohmann::json progressJson(const BuildProgress& p) {
  return {{"phase", p.phase},
          {"progress", p.fraction},
          {"frames_done", p.frames_done},
          {"frames_total", p.frames_total},
          {"elapsed_s", std::round(p.elapsed_s * 1000) / 1000},
          {"eta_s", p.eta_s < 0 ? nlohmann::json(nullptr) : nlohmann::json(std::round(p.eta_s * 10) / 10)}};
}

}  // namespace

perception::DetectorContext detectorContext(const scan::Scan& scan, const mapping::MapOptions& options) {
  perception::DetectorContext context;
  context.prompts = options.labels;
  context.seed = options.seed;
  const auto entries = scan.extraEntries();
  if (std::find(entries.begin(), entries.end(), kSceneEntry) != entries.end()) {
    const auto bytes = scan.readExtraEntry(kSceneEntry);
    context.scene_json.assign(bytes.begin(), bytes.end());
  }
  return context;
}

std::size_t mapMemoryBytes(const mapping::MapResult& map) {
  return map.voxels.memoryBytes() + map.grid.cells.size() + map.grid.inflated.size() + sizeof(mapping::MapResult);
}

nlohmann::json mapJson(const store::MapRow& row, const std::optional<BuildProgress>& progress,
                       const perception::BackendInfo& server_backend) {
  nlohmann::json result = parseObject(row.result_json);
  nlohmann::json out = {{"id", row.id},          {"scan_id", row.scan_id}, {"state", row.state},
                        {"progress", row.progress}, {"error", row.error},  {"created", row.created},
                        {"updated", row.updated}};
  out["error_code"] = result.contains("error_code") ? result["error_code"] : nlohmann::json("");
  result.erase("error_code");
  out["options"] = parseObject(row.options_json);
  out["backend"] = result.contains("backend") ? result["backend"] : backendJson(server_backend);
  if (row.state == "building") out["build"] = progressJson(progress.value_or(BuildProgress{.phase = "queued"}));
  if (row.state == "ready" || row.state == "invalid") out["result"] = result;
  const std::string self = "/api/v1/maps/" + row.id;
  out["links"] = {{"self", self},
                  {"occupancy", self + "/occupancy.png"},
                  {"grid", self + "/grid"},
                  {"points", self + "/points"},
                  {"cancel", self + "/cancel"},
                  {"scan", "/api/v1/scans/" + row.scan_id}};
  return out;
}

MapLibrary::MapLibrary(Services& services, const perception::Backend& backend, MapLibraryLimits limits)
    : services_(services), backend_(backend), limits_(limits) {}

fs::path MapLibrary::mapsDir() const { return fs::path(services_.config.data_dir) / "maps"; }
fs::path MapLibrary::mapDir(const std::string& id) const { return mapsDir() / id; }

store::MapRow MapLibrary::create(const std::string& scan_id, const mapping::MapOptions& options) {
  const auto scan = services_.store.scan(scan_id);
  if (!scan) throw Error(Code::not_found, "no scan " + quoteInput(scan_id), "scan_id");
  if (scan->state != "ready")
    throw Error(Code::conflict,
                "scan '" + scan_id + "' is " + scan->state + (scan->error.empty() ? "" : ": " + scan->error) +
                    "; only ready scans can be mapped",
                "scan_id");
  store::MapRow row;
  row.id = store::newId("map");
  row.scan_id = scan_id;
  row.state = std::string(toString(MapState::building));
  row.options_json = mapping::toJson(options);
  row.result_json = dumpJson({{"backend", backendJson(backend_.info())}});
  row.created = row.updated = store::nowSeconds();

  auto build = std::make_shared<Build>();
  build->id = row.id;
  build->progress.phase = "queued";
  build->progress.frames_total = 0;
  {
    std::lock_guard lock(mutex_);
    if (stopping_) throw Error(Code::unavailable, "the server is shutting down");
    builds_[row.id] = build;
  }
  try {
    services_.store.insertMap(row);
  } catch (...) {
    std::lock_guard lock(mutex_);
    builds_.erase(row.id);
    throw;
  }
  publish(row.id, {{"event", "building"}, {"map_id", row.id}, {"scan_id", scan_id}});
  auto self = shared_from_this();
  const bool posted = services_.pool.tryPost(
      [self, build, path = scan->path, options](const StopToken& stop) { self->run(build, path, options, stop); },
      build->stop);
  if (!posted) {
    {
      std::lock_guard lock(mutex_);
      builds_.erase(row.id);
    }
    services_.store.deleteMap(row.id);
    publish(row.id, {{"event", "deleted"}, {"map_id", row.id}, {"reason", "engine queue full"}});
    throw Error(Code::overloaded, "the engine queue is full; retry shortly", "engine.queue_limit");
  }
  return row;
}

void MapLibrary::run(const std::shared_ptr<Build>& build, const std::string& scan_path,
                     const mapping::MapOptions& options, const StopToken& stop) {
  {
    std::lock_guard lock(mutex_);
    // Canceled, deleted or shut down while queued: whoever did that already answered for the row.
    if (build->canceled || build->deleted || stopping_) return;
    build->started = true;
    build->started_at = steadySeconds();
    build->progress.phase = "opening";
  }
  const auto started = std::chrono::steady_clock::now();
  try {
    stop.throwIfStopped();
    const std::shared_ptr<scan::Scan> scan = scan::openScan(scan_path);
    {
      std::lock_guard lock(mutex_);
      build->progress.frames_total = static_cast<int>(scan->info().frame_count);
    }
    const std::unique_ptr<perception::Detector> detector = backend_.makeDetector(detectorContext(*scan, options));
    Progress progress;
    progress.report = [this, build](double fraction, const std::string& phase) { report(build, fraction, phase); };
    progress.stop = stop;
    auto map = std::make_shared<const mapping::MapResult>(
        mapping::buildMap(*scan, options, backend_.info(), detector.get(), services_.pool, progress, stop));
    report(build, 1.0, "writing");
    stop.throwIfStopped();
    mapping::writeMapFile(mapDir(build->id), *map);
    nlohmann::json summary = parseObject(mapping::mapSummaryJson(*map));
    if (!summary.contains("backend")) summary["backend"] = backendJson(map->perception);
    bool ready = false;
    {
      // The state change and the cancel/delete checks under one lock: a cancel answered before
      // this point wins (the map is canceled, its file removed), one after it finds the map ready.
      std::lock_guard lock(mutex_);
      if (!(build->canceled || build->deleted)) {
        if (auto row = services_.store.map(build->id)) {
          row->state = std::string(toString(MapState::ready));
          row->progress = 1.0;
          row->error.clear();
          row->result_json = dumpJson(summary);
          row->updated = store::nowSeconds();
          services_.store.updateMap(*row);
          ready = true;
        }
        builds_.erase(build->id);
      }
    }
    if (ready) {
      cache(build->id, map);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      spdlog::info("map {} ready in {:.2f} s ({} voxels)", build->id, seconds, map->voxels.voxels.size());
      publish(build->id, {{"event", "ready"}, {"map_id", build->id}, {"result", summary}});
      return;
    }
    finish(build, MapState::canceled, "", "");  // answered elsewhere: cleans up only
  } catch (const Error& e) {
    if (e.code() == Code::canceled) {
      finish(build, MapState::canceled, "canceled", std::string(codeName(e.code())));
    } else {
      finish(build, MapState::failed, e.what(), std::string(codeName(e.code())));
    }
  } catch (const std::exception& e) {
    finish(build, MapState::failed, e.what(), std::string(codeName(Code::internal)));
  }
}

void MapLibrary::finish(const std::shared_ptr<Build>& build, MapState state, const std::string& error,
                        const std::string& error_code) {
  nlohmann::json event;
  {
    std::lock_guard lock(mutex_);
    const bool answered = build->canceled || build->deleted;
    if (const auto it = builds_.find(build->id); it != builds_.end() && it->second == build) builds_.erase(it);
    if (!answered) {
      MapState final_state = state;
      std::string why = error;
      std::string code = error_code;
      if (stopping_ && state == MapState::canceled) {  // the pool's stop, not a user's cancel
        final_state = MapState::failed;
        why = "interrupted: the server shut down during the build";
        code = std::string(codeName(Code::unavailable));
      }
      if (auto row = services_.store.map(build->id)) {
        nlohmann::json result = parseObject(row->result_json);
        result["error_code"] = code;
        row->state = std::string(toString(final_state));
        row->error = why;
        row->result_json = dumpJson(result);
        row->updated = store::nowSeconds();
        services_.store.updateMap(*row);
        event = {{"event", std::string(toString(final_state))}, {"map_id", build->id}, {"error", why},
                 {"error_code", code}};
        spdlog::info("map {} {}: {}", build->id, toString(final_state), quoteInput(why, 300));
      }
    }
  }
  std::error_code ec;
  fs::remove_all(mapDir(build->id), ec);  // partial or unwanted files
  if (!event.is_null()) publish(build->id, event);
}

void MapLibrary::report(const std::shared_ptr<Build>& build, double fraction, const std::string& phase_text) {
  const Phase phase = parsePhase(phase_text);
  const double now = steadySeconds();
  nlohmann::json event;
  {
    std::lock_guard lock(mutex_);
    if (build->canceled || build->deleted) return;
    BuildProgress& p = build->progress;
    p.fraction = std::clamp(std::isfinite(fraction) ? fraction : 0.0, 0.0, 1.0);
    p.phase = phase.name;
    if (phase.total > 0) {  // "frames N/M": M are the frames the build uses
      p.frames_done = phase.done;
      p.frames_total = phase.total;
    }
    p.elapsed_s = now - build->started_at;
    p.eta_s = p.fraction >= 0.02 && p.fraction < 1 ? p.elapsed_s * (1 - p.fraction) / p.fraction : (p.fraction >= 1 ? 0 : -1);
    const bool phase_end = phase.total > 0 && phase.done == phase.total;
    if (phase.name != build->last_phase || phase_end ||
        now - build->last_event_at >= limits_.progress_event_interval_s) {
      build->last_phase = phase.name;
      build->last_event_at = now;
      event = progressJson(p);
      event["event"] = "progress";
      event["map_id"] = build->id;
    }
  }
  services_.store.setMapProgress(build->id, std::clamp(std::isfinite(fraction) ? fraction : 0.0, 0.0, 1.0));
  if (!event.is_null()) publish(build->id, event);
}

void MapLibrary::publish(const std::string& id, const nlohmann::json& data) {
  // Every event says the map's state after it, so a client need not know which events end a build.
  nlohmann::json event = data;
  if (!event.contains("state")) {
    const std::string kind = event.value("event", "");
    event["state"] = kind == "progress" ? std::string(toString(MapState::building)) : kind;
  }
  services_.hub.publish("maps", event);
  services_.hub.publish("maps/" + id, event);
}

void MapLibrary::recoverAtStart() {
  for (const auto& stored : services_.store.maps()) {
    if (stored.state == toString(MapState::building)) {
      store::MapRow row = stored;
      nlohmann::json result = parseObject(row.result_json);
      result["error_code"] = std::string(codeName(Code::unavailable));
      row.state = std::string(toString(MapState::failed));
      row.error = "interrupted: the server stopped while building this map";
      row.result_json = dumpJson(result);
      row.updated = store::nowSeconds();
      services_.store.updateMap(row);
      std::error_code ec;
      fs::remove_all(mapDir(row.id), ec);
      publish(row.id, {{"event", "failed"}, {"map_id", row.id}, {"error", row.error},
                       {"error_code", result["error_code"]}});
      spdlog::warn("map {}: {}", row.id, row.error);
    } else if (stored.state == toString(MapState::ready)) {
      const fs::path file = mapDir(stored.id) / mapping::kMapFileName;
      std::error_code ec;
      if (!fs::is_regular_file(file, ec)) markInvalid(stored.id, "the map file " + file.string() + " is missing");
    }
  }
}

store::MapRow MapLibrary::cancel(const std::string& id) {
  std::shared_ptr<Build> build;
  std::optional<store::MapRow> row;
  {
    std::lock_guard lock(mutex_);
    row = services_.store.map(id);
    if (!row) throw Error(Code::not_found, "no map " + quoteInput(id), "id");
    const auto it = builds_.find(id);
    if (row->state != toString(MapState::building) || it == builds_.end())
      throw Error(Code::conflict, "map '" + id + "' is " + row->state + ", not building: nothing to cancel", "id");
    build = it->second;
    build->canceled = true;
    builds_.erase(it);
    nlohmann::json result = parseObject(row->result_json);
    result["error_code"] = std::string(codeName(Code::canceled));
    row->state = std::string(toString(MapState::canceled));
    row->error = "canceled by request";
    row->result_json = dumpJson(result);
    row->updated = store::nowSeconds();
    services_.store.updateMap(*row);
  }
  build->stop.requestStop();
  publish(id, {{"event", "canceled"}, {"map_id", id}, {"error", row->error}, {"error_code", "canceled"}});
  return *row;
}

bool MapLibrary::remove(const std::string& id) {
  std::shared_ptr<Build> build;
  {
    std::lock_guard lock(mutex_);
    if (const auto it = builds_.find(id); it != builds_.end()) {
      build = it->second;
      build->deleted = true;
      builds_.erase(it);
    }
  }
  if (build) build->stop.requestStop();
  forget(id);
  const bool existed = services_.store.deleteMap(id);
  std::error_code ec;
  fs::remove_all(mapDir(id), ec);
  if (ec) spdlog::warn("map {}: cannot remove {}: {}", id, mapDir(id).string(), ec.message());
  if (existed) publish(id, {{"event", "deleted"}, {"map_id", id}});
  return existed;
}

std::shared_ptr<const mapping::MapResult> MapLibrary::loaded(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    if (const auto it = loaded_.find(id); it != loaded_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      return it->second->second;
    }
  }
  const auto row = services_.store.map(id);
  if (!row) throw Error(Code::not_found, "no map " + quoteInput(id), "id");
  if (row->state != toString(MapState::ready))
    throw Error(Code::conflict,
                "map '" + id + "' is " + row->state + (row->error.empty() ? "" : ": " + row->error), "id");
  try {
    auto map = std::make_shared<const mapping::MapResult>(mapping::readMapFile(mapDir(id)));
    cache(id, map);
    return map;
  } catch (const Error& e) {
    if (e.code() != Code::corrupt_input && e.code() != Code::not_found) throw;
    const std::string why = std::string(e.what()) + (e.field().empty() ? "" : " (" + e.field() + ")");
    markInvalid(id, why);
    throw Error(Code::conflict, "map '" + id + "' is invalid: " + why, "id");
  }
}

void MapLibrary::markInvalid(const std::string& id, const std::string& why) {
  auto row = services_.store.map(id);
  if (!row || row->state != toString(MapState::ready)) return;
  nlohmann::json result = parseObject(row->result_json);
  result["error_code"] = std::string(codeName(Code::corrupt_input));
  row->state = std::string(toString(MapState::invalid));
  row->error = why;
  row->result_json = dumpJson(result);
  row->updated = store::nowSeconds();
  services_.store.updateMap(*row);
  forget(id);
  publish(id, {{"event", "invalid"}, {"map_id", id}, {"error", why}});
  spdlog::warn("map {} is invalid: {}", id, quoteInput(why, 300));
}

std::optional<BuildProgress> MapLibrary::progress(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = builds_.find(id);
  if (it == builds_.end()) return std::nullopt;
  BuildProgress p = it->second->progress;
  if (it->second->started) p.elapsed_s = steadySeconds() - it->second->started_at;
  return p;
}

void MapLibrary::shutdown() {
  std::vector<std::shared_ptr<Build>> running;
  std::vector<std::string> queued;
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    for (const auto& [id, build] : builds_) {
      if (build->started)
        running.push_back(build);
      else
        queued.push_back(id);
    }
  }
  for (const auto& build : running) build->stop.requestStop();
  // Queued builds never run (the pool drops them): mark them now, as a running one marks itself.
  for (const auto& id : queued) {
    auto row = services_.store.map(id);
    if (!row || row->state != toString(MapState::building)) continue;
    nlohmann::json result = parseObject(row->result_json);
    result["error_code"] = std::string(codeName(Code::unavailable));
    row->state = std::string(toString(MapState::failed));
    row->error = "interrupted: the server shut down before the build started";
    row->result_json = dumpJson(result);
    row->updated = store::nowSeconds();
    services_.store.updateMap(*row);
  }
}

void MapLibrary::cache(const std::string& id, std::shared_ptr<const mapping::MapResult> map) {
  const std::size_t bytes = mapMemoryBytes(*map);
  std::lock_guard lock(mutex_);
  if (loaded_.count(id) || bytes > limits_.loaded_bytes) return;  // too big to keep: read per request
  lru_.emplace_front(id, std::move(map));
  loaded_[id] = lru_.begin();
  loaded_bytes_ += bytes;
  while (loaded_bytes_ > limits_.loaded_bytes && lru_.size() > 1) {
    loaded_bytes_ -= mapMemoryBytes(*lru_.back().second);
    loaded_.erase(lru_.back().first);
    lru_.pop_back();
  }
}

void MapLibrary::forget(const std::string& id) {
  std::shared_ptr<const mapping::MapResult> dropping;  // freed outside the lock
  std::lock_guard lock(mutex_);
  const auto it = loaded_.find(id);
  if (it == loaded_.end()) return;
  dropping = it->second->second;
  loaded_bytes_ -= mapMemoryBytes(*dropping);
  lru_.erase(it->second);
  loaded_.erase(it);
}

std::size_t MapLibrary::loadedBytes() const {
  std::lock_guard lock(mutex_);
  return loaded_bytes_;
}

std::size_t MapLibrary::runningBuilds() const {
  std::lock_guard lock(mutex_);
  return builds_.size();
}

}  // namespace okrobot::server
