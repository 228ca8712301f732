#pragma once
/// Maps known to the server: builds on the engine pool (persisted row first, progress to the
/// store and the hub, cancel, shutdown), map files under <data>/maps/<id>/, lazy loading of ready
/// maps under a byte-budgeted LRU, and the quarantine of maps whose files are missing or corrupt
/// (state `invalid` with the reason; never a crash). Used by routes_maps.cpp. Thread-safe.

#include <cstdint>
#include <filesystem>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/core/stop_token.h"
#include "engine/mapping/map_builder.h"
#include "engine/perception/perception.h"
#include "engine/store/store.h"

namespace okrobot::scan {
class Scan;
}

namespace okrobot::server {

struct Services;

/// Limits of a MapLibrary.
struct MapLibraryLimits {
  /// Loaded maps kept in memory, by voxel + embedding + grid bytes; the least recently used are
  /// dropped first (and read again from their file on the next use). A map larger than the
  /// budget is still served, just never kept.
  std::size_t loaded_bytes = 1ull << 30;
  /// Hub progress events per build at most this often (the store's in-memory progress is set on
  /// every report).
  double progress_event_interval_s = 0.5;
};

/// What a running build has reported so far (GET /maps/{id} shows it while `building`).
struct BuildProgress {
  double fraction = 0;      ///< 0..1 of the whole build
  std::string phase;        ///< queued, floor, frames, grid, writing
  int frames_total = 0;     ///< frames in the scan
  int frames_done = 0;      ///< frames processed so far (estimated from the frames phase's share)
  double elapsed_s = 0;     ///< since the build started running
  double eta_s = -1;        ///< estimated seconds left; -1 = not known yet
};

/// The detector context of `scan`: the options' labels and seed, and the synthetic ground truth
/// `okrobot/scene.json` when the scan carries it (what the labels backend reads).
perception::DetectorContext detectorContext(const scan::Scan& scan, const mapping::MapOptions& options);

class MapLibrary : public std::enable_shared_from_this<MapLibrary> {
 public:
  /// `backend` is the server's perception backend (built once at start-up); it must outlive the
  /// library's builds (the Server's shutdown cancels them before it goes).
  MapLibrary(Services& services, const perception::Backend& backend, MapLibraryLimits limits = {});

  std::filesystem::path mapsDir() const;
  /// <data>/maps/<id>/
  std::filesystem::path mapDir(const std::string& id) const;

  /// Start a build of ready scan `scan_id` with `options` (already validated). The row exists in
  /// the store (state `building`) before this returns, and the build is queued on the engine
  /// pool. Error(not_found, "scan_id") / Error(conflict, "scan_id") when the scan is unknown or
  /// not ready; Error(overloaded) when the engine queue is full (no row is left behind).
  store::MapRow create(const std::string& scan_id, const mapping::MapOptions& options);

  /// At start: maps left `building` by a process that died become `failed` ("interrupted");
  /// ready maps whose file is gone become `invalid`. (Files are checked fully when first loaded.)
  void recoverAtStart();

  /// Cancel a build: the row becomes `canceled` at once and the build stops at its next check.
  /// Error(not_found) for an unknown map, Error(conflict) when it is not building.
  store::MapRow cancel(const std::string& id);

  /// Delete a map in any state: cancels its build, removes the row, the loaded copy and the
  /// folder. Returns false when there was no such map.
  bool remove(const std::string& id);

  /// The map of a ready map, read from its file on first use (blocking file I/O: call off the
  /// I/O threads) and then kept under the byte budget. Error(not_found) for an unknown map,
  /// Error(conflict) for one that is not ready; a missing or corrupt file turns the map
  /// `invalid` (with the reason) and is answered with Error(conflict) naming it.
  std::shared_ptr<const mapping::MapResult> loaded(const std::string& id);

  /// Progress of a running build; nullopt when `id` is not building here.
  std::optional<BuildProgress> progress(const std::string& id) const;

  /// Cancel every build (server shutdown, before the engine pool is shut down): running ones stop
  /// at their next check and become `failed` ("interrupted: the server shut down"), queued ones
  /// are marked so at once (the pool drops them). No new build starts afterwards.
  void shutdown();

  /// Bytes of the loaded maps kept in memory.
  std::size_t loadedBytes() const;
  /// Builds queued or running.
  std::size_t runningBuilds() const;
  const perception::Backend& backend() const { return backend_; }

 private:
  struct Build {
    std::string id;
    StopToken stop;
    bool started = false;
    bool canceled = false;  ///< cancel() answered: the row is already `canceled`
    bool deleted = false;   ///< remove() answered: the row is gone
    BuildProgress progress;
    double started_at = 0;        ///< steady seconds
    double last_event_at = -1e9;  ///< steady seconds of the last progress event
    std::string last_phase;
  };

  void run(const std::shared_ptr<Build>& build, const std::string& scan_path, const mapping::MapOptions& options,
           const StopToken& stop);
  void report(const std::shared_ptr<Build>& build, double fraction, const std::string& phase);
  /// End a build in `state` with `error` (unless cancel/delete/shutdown already answered for it).
  void finish(const std::shared_ptr<Build>& build, MapState state, const std::string& error,
              const std::string& error_code);
  void publish(const std::string& id, const nlohmann::json& data);
  void cache(const std::string& id, std::shared_ptr<const mapping::MapResult> map);
  void forget(const std::string& id);
  void markInvalid(const std::string& id, const std::string& why);

  Services& services_;
  const perception::Backend& backend_;
  MapLibraryLimits limits_;
  mutable std::mutex mutex_;
  bool stopping_ = false;
  std::map<std::string, std::shared_ptr<Build>> builds_;
  // LRU of loaded maps: front = most recently used.
  using Loaded = std::pair<std::string, std::shared_ptr<const mapping::MapResult>>;
  std::list<Loaded> lru_;
  std::map<std::string, std::list<Loaded>::iterator> loaded_;
  std::size_t loaded_bytes_ = 0;
};

/// Bytes a loaded map holds (voxels, embeddings, grid cells): what the LRU budgets.
std::size_t mapMemoryBytes(const mapping::MapResult& map);

/// A map row as the API shows it: id, scan_id, state, progress, error (+ error_code), options,
/// backend, the build's phase/frames/ETA while building, the stored summary under `result`, links.
nlohmann::json mapJson(const store::MapRow& row, const std::optional<BuildProgress>& progress,
                       const perception::BackendInfo& server_backend);

}  // namespace okrobot::server
