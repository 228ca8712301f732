#include "server/scan_library.h"

#include "server/routes_common.h"

#include <spdlog/spdlog.h>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/scan/scan_summary.h"
#include "server/server.h"

namespace okrobot::server {

namespace fs = std::filesystem;

namespace {

int attemptsOf(const store::ScanRow& row) {
  const auto info = nlohmann::json::parse(row.info_json, nullptr, false);
  if (info.is_object() && info.contains("index_attempts") && info["index_attempts"].is_number_integer())
    return info["index_attempts"].get<int>();
  return 1;  // rows written before attempts were counted
}

}  // namespace

nlohmann::json scanInfoJson(const scan::Scan& scan) {
  const auto summary = scan::summarizeScan(scan);
  return {
      {"frames", summary.frames},
      {"fps", summary.fps},
      {"duration_s", summary.duration_s},
      {"rgb_size", {summary.rgb_width, summary.rgb_height}},
      {"depth_size", {summary.depth_width, summary.depth_height}},
      {"camera_type", summary.camera_type == scan::CameraType::lidar ? "lidar" : "faceid"},
      {"has_confidence", summary.has_confidence},
      {"depth_m", {{"min", summary.depth_min_m}, {"median", summary.depth_median_m}, {"max", summary.depth_max_m}}},
      {"confidence_histogram", summary.confidence_histogram},
      {"trajectory_m", summary.trajectory_m},
      {"format", scan.info().format == scan::ScanFormat::r3d ? "r3d" : "exr_jpg"},
      {"ground_truth", !scan.extraEntries().empty()},
  };
}

std::string cleanScanName(const std::string& name, const std::string& field) {
  if (!validUtf8(name)) throw Error(Code::invalid_argument, field + " is not valid UTF-8: " + quoteInput(name), field);
  const std::string base = fs::path(name).filename().string();
  std::string out;
  for (unsigned char c : base)
    if (c >= 0x20 && c != 0x7f && c != '/' && c != '\\') out.push_back(static_cast<char>(c));
  if (out.size() > 200) {
    std::size_t cut = 200;
    while (cut > 0 && (static_cast<unsigned char>(out[cut]) & 0xC0) == 0x80) --cut;  // not inside a character
    out.resize(cut);
  }
  return out.empty() ? "scan.r3d" : out;
}

ScanLibrary::ScanLibrary(Services& services, ScanLibraryLimits limits) : services_(services), limits_(limits) {}

fs::path ScanLibrary::scansDir() const { return fs::path(services_.config.data_dir) / "scans"; }
fs::path ScanLibrary::uploadsDir() const { return fs::path(services_.config.data_dir) / "uploads"; }

store::ScanRow ScanLibrary::registerFile(const fs::path& file, const std::string& name) {
  store::ScanRow row;
  row.id = store::newId("scan");
  row.name = cleanScanName(name, "name");
  row.path = (scansDir() / (row.id + ".r3d")).string();
  std::error_code ec;
  fs::rename(file, row.path, ec);
  if (ec) throw Error(Code::io_error, "cannot move the upload into the library: " + ec.message());
  row.size_bytes = fileSizeOrZero(row.path);
  row.state = "indexing";
  row.info_json = dumpJson({{"index_attempts", 1}});
  row.created = row.updated = store::nowSeconds();
  services_.store.insertScan(row);
  services_.hub.publish("scans", {{"event", "indexing"}, {"scan_id", row.id}, {"name", row.name}});
  index(row.id, row.path, 1);
  return row;
}

void ScanLibrary::resumeInterrupted() {
  for (const auto& row : services_.store.scans()) {
    if (row.state != "indexing") continue;
    const int attempts = attemptsOf(row);
    if (attempts >= limits_.max_index_attempts) {
      const std::string why = "processing interrupted: the server stopped while indexing this scan " +
                              std::to_string(attempts) + " time(s); it is not retried again";
      services_.store.updateScanState(row.id, "invalid", why, "{}");
      services_.hub.publish("scans", {{"event", "invalid"}, {"scan_id", row.id}, {"error", why}});
      spdlog::warn("scan {} quarantined: {}", row.id, why);
      continue;
    }
    // Record the attempt before starting it: if this one kills the process too, the next start
    // sees the count.
    services_.store.updateScanState(row.id, "indexing", "", dumpJson({{"index_attempts", attempts + 1}}));
    spdlog::info("scan {}: indexing again (attempt {})", row.id, attempts + 1);
    index(row.id, row.path, attempts + 1);
  }
}

void ScanLibrary::index(const std::string& id, const std::string& path, int attempt) {
  auto self = shared_from_this();
  services_.pool.post([self, id, path, attempt] {
    try {
      std::shared_ptr<scan::Scan> opened = scan::openScan(path);
      const auto info = scanInfoJson(*opened);
      // Deleted while indexing: drop the reader so the file's space is freed.
      if (!self->services_.store.scan(id)) return;
      self->services_.store.updateScanState(id, "ready", "", dumpJson(info));
      self->cache(id, std::move(opened));
      self->services_.hub.publish("scans", {{"event", "ready"}, {"scan_id", id}, {"info", info}});
    } catch (const std::exception& e) {
      if (!self->services_.store.scan(id)) return;
      self->services_.store.updateScanState(id, "invalid", e.what(), "{}");
      self->services_.hub.publish("scans", {{"event", "invalid"}, {"scan_id", id}, {"error", e.what()}});
      spdlog::info("scan {} is invalid (attempt {}): {}", id, attempt, quoteInput(e.what(), 300));
    }
  });
}

void ScanLibrary::cache(const std::string& id, std::shared_ptr<scan::Scan> reader) {
  const std::size_t bytes = reader->memoryBytes();
  std::lock_guard lock(mutex_);
  if (open_.count(id)) return;
  if (bytes > limits_.open_cache_bytes) return;  // too big to keep: opened per request
  lru_.emplace_front(id, std::move(reader));
  open_[id] = lru_.begin();
  open_bytes_ += bytes;
  while (open_bytes_ > limits_.open_cache_bytes && lru_.size() > 1) {
    auto& [old_id, old_reader] = lru_.back();
    open_bytes_ -= old_reader->memoryBytes();
    open_.erase(old_id);
    lru_.pop_back();
  }
}

std::shared_ptr<scan::Scan> ScanLibrary::reader(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    if (auto it = open_.find(id); it != open_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      return it->second->second;
    }
  }
  const auto row = readyRow(id);
  std::shared_ptr<scan::Scan> opened = scan::openScan(row.path);
  cache(id, opened);
  return opened;
}

store::ScanRow ScanLibrary::readyRow(const std::string& id) {
  auto row = services_.store.scan(id);
  if (!row) throw Error(Code::not_found, "no scan " + quoteInput(id), "id");
  if (row->state != "ready")
    throw Error(Code::conflict, "scan '" + id + "' is " + row->state + (row->error.empty() ? "" : ": " + row->error), "id");
  return *row;
}

void ScanLibrary::forget(const std::string& id) {
  std::shared_ptr<scan::Scan> closing;  // closed outside the lock
  std::lock_guard lock(mutex_);
  const auto it = open_.find(id);
  if (it == open_.end()) return;
  closing = it->second->second;
  open_bytes_ -= closing->memoryBytes();
  lru_.erase(it->second);
  open_.erase(it);
}

std::size_t ScanLibrary::cachedBytes() const {
  std::lock_guard lock(mutex_);
  return open_bytes_;
}

std::shared_ptr<UploadLease> ScanLibrary::leaseUpload(const std::string& upload_id) {
  std::function<void()> interrupt;
  {
    std::lock_guard lock(mutex_);
    for (auto it = leases_.begin(); it != leases_.end();)
      it = it->second.expired() ? leases_.erase(it) : std::next(it);
    const auto held = leases_.find(upload_id);
    if (held == leases_.end()) {
      auto lease = std::make_shared<UploadLease>();
      lease->upload_id = upload_id;
      leases_[upload_id] = lease;
      return lease;
    }
    if (auto other = held->second.lock()) {
      other->terminated = true;  // its next write fails; it registers nothing
      interrupt = other->interrupt;
    }
  }
  if (interrupt) interrupt();  // outside the lock: it only posts to the other connection's strand
  throw Error(Code::conflict,
              "another PATCH was writing this upload; it has been stopped: HEAD for the offset and retry", "id");
}

void ScanLibrary::setInterrupt(UploadLease& lease, std::function<void()> interrupt) {
  std::lock_guard lock(mutex_);
  lease.interrupt = std::move(interrupt);
}

void ScanLibrary::terminateUpload(const std::string& upload_id, const std::function<void()>& remove) {
  std::function<void()> interrupt;
  {
    std::lock_guard lock(mutex_);
    if (auto it = leases_.find(upload_id); it != leases_.end())
      if (auto lease = it->second.lock()) {
        lease->terminated = true;
        interrupt = lease->interrupt;
      }
    remove();
  }
  if (interrupt) interrupt();
}

bool ScanLibrary::unlessTerminated(const UploadLease& lease, const std::function<void()>& fn) {
  std::lock_guard lock(mutex_);
  if (lease.terminated) return false;
  fn();
  return true;
}

std::shared_ptr<void> ScanLibrary::reservePixels(std::uint64_t pixels) {
  {
    std::lock_guard lock(mutex_);
    if (pixels_in_flight_ + pixels > limits_.decode_pixels_in_flight)
      throw Error(Code::unavailable,
                  "the server is decoding " + std::to_string(pixels_in_flight_) + " pixels already (budget " +
                      std::to_string(limits_.decode_pixels_in_flight) + "); retry shortly",
                  "decode_budget");
    pixels_in_flight_ += pixels;
  }
  auto self = shared_from_this();
  return std::shared_ptr<void>(nullptr, [self, pixels](void*) {
    std::lock_guard lock(self->mutex_);
    self->pixels_in_flight_ -= pixels;
  });
}

}  // namespace okrobot::server
