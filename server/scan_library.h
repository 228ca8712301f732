#pragma once
/// Scans known to the server: registration of uploaded files, indexing on the engine pool with
/// crash quarantine, a byte-budgeted LRU of open readers, one-writer-at-a-time upload leases and a
/// decoded-pixel budget. Shared by the upload and scan routes. Thread-safe.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/scan/scan.h"
#include "engine/store/store.h"

namespace okrobot::server {

struct Services;

/// Limits of a ScanLibrary.
struct ScanLibraryLimits {
  /// Open readers kept for reuse, by their memoryBytes(); the least recently used are closed
  /// first (a 200k-entry scan keeps ~85 MB of index).
  std::size_t open_cache_bytes = 256u << 20;
  /// Decoded pixels in flight at once across all frame/depth requests (64 Mpx ~ 256 MB of float
  /// depth); a request that would pass it gets 503 with Retry-After.
  std::uint64_t decode_pixels_in_flight = 64ull << 20;
  /// How many times a scan is indexed before an interrupted indexing (the process died during
  /// it) marks it invalid instead of retrying at start.
  int max_index_attempts = 2;
};

/// Held while one PATCH writes an upload; `terminated` turns true when a DELETE ends it.
struct UploadLease {
  std::string upload_id;
  std::atomic<bool> terminated{false};
  /// Ends the PATCH holding the lease (set by its sink; guarded by the library's lock).
  std::function<void()> interrupt;
};

class ScanLibrary : public std::enable_shared_from_this<ScanLibrary> {
 public:
  ScanLibrary(Services& services, ScanLibraryLimits limits = {});

  std::filesystem::path scansDir() const;
  std::filesystem::path uploadsDir() const;

  /// Move a complete file into the library and index it on the engine pool. The row exists
  /// (state `indexing`) before this returns.
  store::ScanRow registerFile(const std::filesystem::path& file, const std::string& name);

  /// At start: scans left `indexing` by a process that died are indexed again, at most
  /// `max_index_attempts` times in all; after that they become `invalid` ("processing
  /// interrupted"), so a file that kills the indexer cannot put the server in a crash loop.
  void resumeInterrupted();

  /// An open reader of a ready scan (opened on first use, cached under the byte budget).
  std::shared_ptr<scan::Scan> reader(const std::string& id);
  /// The row of a ready scan; Error(not_found / conflict) otherwise.
  store::ScanRow readyRow(const std::string& id);
  /// Close the cached reader of `id` (scan deleted).
  void forget(const std::string& id);
  /// Bytes of the open readers in the cache.
  std::size_t cachedBytes() const;

  /// The one PATCH allowed on `upload_id` at a time. While another PATCH holds it, that one is
  /// ended (a client that lost its connection retries before the server noticed the old one died)
  /// and this call fails with Error(conflict): the client asks HEAD for the offset and retries, as
  /// tus clients do on 409. The lease is given back when the returned pointer is destroyed.
  std::shared_ptr<UploadLease> leaseUpload(const std::string& upload_id);
  /// Record how to interrupt the PATCH holding `lease`.
  void setInterrupt(UploadLease& lease, std::function<void()> interrupt);
  /// End the PATCH holding `upload_id` (DELETE): its next write fails and it registers nothing.
  /// Runs `remove` under the library lock so a finishing PATCH cannot register meanwhile.
  void terminateUpload(const std::string& upload_id, const std::function<void()>& remove);
  /// Run `fn` under the library lock unless `lease` was terminated; returns whether it ran.
  bool unlessTerminated(const UploadLease& lease, const std::function<void()>& fn);

  /// Reserve `pixels` of the decode budget for the returned lease's lifetime;
  /// Error(unavailable) when the budget is spent (the caller answers 503, Retry-After).
  std::shared_ptr<void> reservePixels(std::uint64_t pixels);

  Services& services() { return services_; }

 private:
  void index(const std::string& id, const std::string& path, int attempt);
  void cache(const std::string& id, std::shared_ptr<scan::Scan> reader);

  Services& services_;
  ScanLibraryLimits limits_;
  mutable std::mutex mutex_;
  // LRU of open readers: front = most recently used.
  std::list<std::pair<std::string, std::shared_ptr<scan::Scan>>> lru_;
  std::map<std::string, std::list<std::pair<std::string, std::shared_ptr<scan::Scan>>>::iterator> open_;
  std::size_t open_bytes_ = 0;
  std::map<std::string, std::weak_ptr<UploadLease>> leases_;
  std::uint64_t pixels_in_flight_ = 0;
};

/// The summary JSON stored with a ready scan (frames, fps, sizes, depth statistics, ...).
nlohmann::json scanInfoJson(const scan::Scan& scan);

/// A display name safe to show and store: the last path component, printable, <= 200 bytes,
/// cut at a character boundary. Error(invalid_argument, field) when `name` is not valid UTF-8.
std::string cleanScanName(const std::string& name, const std::string& field);

}  // namespace okrobot::server
