#include "engine/scan/archive.h"

#include <zip.h>

#include <fstream>
#include <mutex>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/scan/zip_names.h"

namespace okrobot::scan {

namespace {

std::string zipErrorText(int code) {
  zip_error_t error;
  zip_error_init_with_code(&error, code);
  std::string text = zip_error_strerror(&error);
  zip_error_fini(&error);
  return text;
}

zip_t* openZipHandle(const std::filesystem::path& path) {
  int err = 0;
  zip_t* zip = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (!zip) {
    if (err == ZIP_ER_NOENT)
      throw Error(Code::not_found, "no such file: " + path.string());
    if (err == ZIP_ER_OPEN || err == ZIP_ER_READ)
      throw Error(Code::io_error, "cannot read " + path.string() + ": " + zipErrorText(err));
    throw Error(Code::corrupt_input,
                path.filename().string() + " is not a zip file (" + zipErrorText(err) + ")");
  }
  return zip;
}

// libzip archives are not thread-safe, so each concurrent reader borrows its own handle from a
// small pool; the pool's lock is held only to pop or push a pointer, never while reading.
class ZipArchive final : public Archive {
 public:
  ZipArchive(const std::filesystem::path& path, const ScanLimits& limits) : path_(path) {
    origin_ = path.filename().string();
    zip_t* zip = openZipHandle(path);
    try {
      const zip_int64_t count = zip_get_num_entries(zip, 0);
      if (count < 0 || static_cast<std::uint64_t>(count) > limits.max_entries)
        throw Error(Code::payload_too_large,
                    origin_ + ": " + std::to_string(count) + " zip entries, more than the limit of " +
                        std::to_string(limits.max_entries));
      std::vector<ArchiveEntry> entries;
      entries.reserve(static_cast<std::size_t>(count));
      for (zip_int64_t i = 0; i < count; ++i) {
        zip_stat_t st;
        zip_stat_init(&st);
        if (zip_stat_index(zip, static_cast<zip_uint64_t>(i), ZIP_FL_ENC_RAW, &st) != 0 ||
            !(st.valid & ZIP_STAT_NAME) || !(st.valid & ZIP_STAT_SIZE))
          throw Error(Code::corrupt_input,
                      origin_ + ": zip entry " + std::to_string(i) + " has an unreadable header");
        ArchiveEntry entry;
        entry.name = st.name;
        entry.size = st.size;
        entry.compressed_size = (st.valid & ZIP_STAT_COMP_SIZE) ? st.comp_size : st.size;
        entry.index = static_cast<std::uint64_t>(i);
        if (!entry.name.empty() && entry.name.back() == '/') {  // directory entry
          if (const std::string why = unsafeZipNameReason(entry.name); !why.empty())
            throw Error(Code::corrupt_input,
                        origin_ + ": zip entry " + quoteInput(entry.name, 80) + " " + why, entry.name);
          continue;
        }
        entries.push_back(std::move(entry));
      }
      setEntries(std::move(entries), limits);
    } catch (...) {
      zip_discard(zip);
      throw;
    }
    free_.push_back(zip);
  }

  ~ZipArchive() override {
    for (zip_t* zip : free_) zip_discard(zip);
  }

  std::vector<std::uint8_t> read(const ArchiveEntry& entry) const override {
    zip_t* zip = acquire();
    std::vector<std::uint8_t> bytes;
    try {
      bytes = readWith(zip, entry);
    } catch (...) {
      release(zip);
      throw;
    }
    release(zip);
    return bytes;
  }

 private:
  std::vector<std::uint8_t> readWith(zip_t* zip, const ArchiveEntry& entry) const {
    zip_file_t* file = zip_fopen_index(zip, entry.index, 0);
    if (!file)
      throw Error(Code::corrupt_input,
                  origin_ + ": cannot open zip entry " + quoteInput(entry.name, 80) + ": " + zip_strerror(zip),
                  entry.name);
    std::vector<std::uint8_t> bytes(entry.size);
    std::uint64_t done = 0;
    while (done < entry.size) {
      const zip_int64_t n = zip_fread(file, bytes.data() + done, entry.size - done);
      if (n < 0) {
        const std::string why = zip_error_strerror(zip_file_get_error(file));
        zip_fclose(file);
        throw Error(Code::corrupt_input,
                    origin_ + ": zip entry " + quoteInput(entry.name, 80) + " is damaged: " + why, entry.name);
      }
      if (n == 0) break;
      done += static_cast<std::uint64_t>(n);
    }
    // Reading to the end lets libzip verify the CRC.
    std::uint8_t extra;
    const zip_int64_t tail = done == entry.size ? zip_fread(file, &extra, 1) : 0;
    const std::string tail_error = tail < 0 ? zip_error_strerror(zip_file_get_error(file)) : "";
    zip_fclose(file);
    if (done != entry.size)
      throw Error(Code::corrupt_input,
                  origin_ + ": zip entry " + quoteInput(entry.name, 80) + " is truncated (" +
                      std::to_string(done) + " of " + std::to_string(entry.size) + " bytes)",
                  entry.name);
    if (tail != 0)
      throw Error(Code::corrupt_input,
                  origin_ + ": zip entry " + quoteInput(entry.name, 80) + " is damaged: " +
                      (tail < 0 ? tail_error : std::string("longer than declared")),
                  entry.name);
    return bytes;
  }

  zip_t* acquire() const {
    {
      std::lock_guard lock(mutex_);
      if (!free_.empty()) {
        zip_t* zip = free_.back();
        free_.pop_back();
        return zip;
      }
    }
    return openZipHandle(path_);  // outside the lock: parsing the directory takes a while
  }

  void release(zip_t* zip) const {
    std::lock_guard lock(mutex_);
    if (free_.size() < kMaxPooled) {
      free_.push_back(zip);
      return;
    }
    zip_discard(zip);
  }

  static constexpr std::size_t kMaxPooled = 32;
  std::filesystem::path path_;
  mutable std::mutex mutex_;
  mutable std::vector<zip_t*> free_;
};

class FolderArchive final : public Archive {
 public:
  FolderArchive(const std::filesystem::path& root, const ScanLimits& limits) : root_(root) {
    origin_ = root.filename().string();
    std::vector<ArchiveEntry> entries;
    std::error_code ec;
    for (auto it = std::filesystem::recursive_directory_iterator(root, ec);
         !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
      if (!it->is_regular_file(ec) || it->is_symlink(ec)) continue;
      if (entries.size() >= limits.max_entries)
        throw Error(Code::payload_too_large,
                    origin_ + ": more than " + std::to_string(limits.max_entries) + " files");
      ArchiveEntry entry;
      entry.name = std::filesystem::relative(it->path(), root, ec).generic_string();
      entry.size = it->file_size(ec);
      entry.compressed_size = entry.size;
      entry.index = entries.size();
      entries.push_back(std::move(entry));
    }
    if (ec) throw Error(Code::io_error, "cannot list " + root.string() + ": " + ec.message());
    setEntries(std::move(entries), limits);
  }

  std::vector<std::uint8_t> read(const ArchiveEntry& entry) const override {
    std::ifstream in(root_ / entry.name, std::ios::binary);
    std::vector<std::uint8_t> bytes(entry.size);
    if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())))
      throw Error(Code::io_error, origin_ + ": cannot read " + entry.name, entry.name);
    return bytes;
  }

 private:
  std::filesystem::path root_;
};

}  // namespace

const ArchiveEntry* Archive::find(const std::string& name) const {
  const auto it = by_name_.find(name);
  return it == by_name_.end() ? nullptr : &entries_[it->second];
}

void Archive::setEntries(std::vector<ArchiveEntry> entries, const ScanLimits& limits) {
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const ArchiveEntry& e = entries[i];
    if (const std::string why = unsafeZipNameReason(e.name); !why.empty())
      throw Error(Code::corrupt_input, origin_ + ": entry name " + quoteInput(e.name, 80) + " " + why, e.name);
    if (e.size > limits.max_entry_bytes)
      throw Error(Code::payload_too_large,
                  origin_ + ": entry " + quoteInput(e.name, 80) + " declares " + std::to_string(e.size) +
                      " uncompressed bytes, over the limit of " +
                      std::to_string(limits.max_entry_bytes),
                  e.name);
    if (e.size >= limits.ratio_check_min_bytes &&
        static_cast<double>(e.size) >
            limits.max_compression_ratio * static_cast<double>(std::max<std::uint64_t>(e.compressed_size, 1)))
      throw Error(Code::corrupt_input,
                  origin_ + ": entry " + quoteInput(e.name, 80) + " would inflate " +
                      std::to_string(e.compressed_size) + " bytes to " + std::to_string(e.size) +
                      " (compression ratio over " +
                      std::to_string(static_cast<int>(limits.max_compression_ratio)) +
                      ": refused as a zip bomb)",
                  e.name);
    total += e.size;
    if (total > limits.max_total_bytes)
      throw Error(Code::payload_too_large,
                  origin_ + ": entries declare more than " + std::to_string(limits.max_total_bytes) +
                      " uncompressed bytes in all",
                  e.name);
    if (!by_name_.emplace(e.name, i).second)
      throw Error(Code::corrupt_input, origin_ + ": entry " + quoteInput(e.name, 80) + " appears twice", e.name);
  }
  entries_ = std::move(entries);
}

bool looksLikeZip(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[4] = {};
  if (!in.read(magic, 4)) return false;
  return magic[0] == 'P' && magic[1] == 'K' &&
         ((magic[2] == 3 && magic[3] == 4) || (magic[2] == 5 && magic[3] == 6));
}

std::unique_ptr<Archive> openZipArchive(const std::filesystem::path& path, const ScanLimits& limits) {
  return std::make_unique<ZipArchive>(path, limits);
}

std::unique_ptr<Archive> openFolderArchive(const std::filesystem::path& path,
                                           const ScanLimits& limits) {
  return std::make_unique<FolderArchive>(path, limits);
}

}  // namespace okrobot::scan
