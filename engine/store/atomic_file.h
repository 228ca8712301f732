#pragma once
/// Large artefacts (map voxels, grids, point clouds) live as files under the data dir, next to
/// the SQLite rows that point at them. They are written atomically: a reader (or a restart after
/// kill -9 or power loss) sees either the old complete file or the new complete file, never a
/// torn one. Sequence: write `<path>.tmp-<random>`, fsync it, rename over `<path>`, fsync the folder.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

namespace okrobot::store {

/// Streams one file to a temporary sibling and publishes it with commit(). Destroying an
/// uncommitted writer removes the temporary file and leaves `path` untouched. Not thread-safe
/// (one writer per file); different writers are independent.
class AtomicFileWriter {
 public:
  /// Creates missing parent folders. Throws Error(Code::io_error) naming the path.
  explicit AtomicFileWriter(std::filesystem::path path);
  ~AtomicFileWriter();
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

  /// Append bytes (the whole span is written or Error(io_error) is thrown).
  void write(std::span<const std::uint8_t> bytes);
  void write(std::string_view bytes);
  /// fsync the file, rename it over the target, fsync the folder. Throws Error(io_error); after a
  /// throw the target is unchanged. Call once.
  void commit();

  const std::filesystem::path& path() const noexcept { return path_; }
  /// Bytes written so far.
  std::uint64_t size() const noexcept { return size_; }

 private:
  void discard() noexcept;

  std::filesystem::path path_;
  std::filesystem::path tmp_path_;
  int fd_ = -1;
  std::uint64_t size_ = 0;
  bool committed_ = false;
};

/// Write `bytes` to `path` atomically (see AtomicFileWriter).
void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes);

/// The folder of one entity's artefacts: `<data_dir>/<kind>/<id>` (e.g. data/maps/map_3f9a...).
/// Rows store paths relative to the data dir, so a data dir can be moved. Throws
/// Error(Code::invalid_argument) when `kind` or `id` is empty or could escape the data dir.
std::filesystem::path artefactDir(const std::filesystem::path& data_dir, std::string_view kind, std::string_view id);

/// Remove an entity's artefact folder (after its row was deleted). Missing is fine; other
/// failures are logged (the row is gone already, a leftover folder only costs disk).
void removeArtefacts(const std::filesystem::path& data_dir, std::string_view kind, std::string_view id);

}  // namespace okrobot::store
