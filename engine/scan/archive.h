#pragma once
/// Internal: a read-only bag of named files, either a ZIP (libzip) or a folder, with the size and
/// name checks of ScanLimits applied at open. Thread-safe reads.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/scan/scan.h"

namespace okrobot::scan {

/// One file of an archive.
struct ArchiveEntry {
  std::string name;                  ///< relative, '/'-separated
  std::uint64_t size = 0;            ///< declared uncompressed bytes
  std::uint64_t compressed_size = 0; ///< bytes stored
  std::uint64_t index = 0;           ///< libzip index (zip) or position (folder)
};

/// Read-only archive. read() is thread-safe and never holds a lock while inflating.
class Archive {
 public:
  virtual ~Archive() = default;
  const std::vector<ArchiveEntry>& entries() const { return entries_; }
  /// The entry called `name`, or nullptr.
  const ArchiveEntry* find(const std::string& name) const;
  /// All bytes of `entry` (at most entry.size; a short or failing read throws corrupt_input).
  virtual std::vector<std::uint8_t> read(const ArchiveEntry& entry) const = 0;
  /// Human-readable origin, for messages.
  const std::string& origin() const { return origin_; }

 protected:
  /// Index entries, checking names and sizes against `limits`.
  void setEntries(std::vector<ArchiveEntry> entries, const ScanLimits& limits);
  std::string origin_;

 private:
  std::vector<ArchiveEntry> entries_;
  std::unordered_map<std::string, std::size_t> by_name_;
};

/// True when the file starts like a ZIP (local header or empty-archive end record).
bool looksLikeZip(const std::filesystem::path& path);

/// Open a ZIP. Throws corrupt_input "not a zip file" for anything libzip refuses.
std::unique_ptr<Archive> openZipArchive(const std::filesystem::path& path, const ScanLimits& limits);

/// Index a folder (regular files only, recursively; symlinks are not followed).
std::unique_ptr<Archive> openFolderArchive(const std::filesystem::path& path,
                                           const ScanLimits& limits);

}  // namespace okrobot::scan
