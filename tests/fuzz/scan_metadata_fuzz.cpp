// libFuzzer target for scan validation: the input is "entry names (one per line) \0 metadata".
// The metadata goes through parseRecord3dMetadata; the names through unsafeZipNameReason; then a
// real ZIP holding those entries (built in memory with libzip, written to a temp file) is opened
// with openScan. Anything may be refused with okrobot::Error; nothing may crash (ASan + UBSan).
#include <zip.h>

#include <cstdlib>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/metadata.h"
#include "engine/scan/scan.h"
#include "engine/scan/zip_names.h"

namespace {

std::string zipPath() {
  static const std::string path =
      (std::filesystem::temp_directory_path() / ("okrobot-fuzz-scan-" + std::to_string(::getpid()) + ".r3d"))
          .string();
  return path;
}

// Writes a zip with `entries` (name -> bytes). Returns false when libzip refuses a name.
bool writeZip(const std::vector<std::pair<std::string, std::string>>& entries) {
  int error = 0;
  zip_t* zip = zip_open(zipPath().c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  if (!zip) return false;
  for (const auto& [name, bytes] : entries) {
    zip_source_t* source = zip_source_buffer(zip, bytes.data(), bytes.size(), 0);
    if (!source || zip_file_add(zip, name.c_str(), source, ZIP_FL_ENC_RAW | ZIP_FL_OVERWRITE) < 0) {
      if (source) zip_source_free(source);
    }
  }
  return zip_close(zip) == 0 || (zip_discard(zip), false);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const auto split = input.find('\0');
  const std::string names = split == std::string::npos ? std::string() : input.substr(0, split);
  const std::string metadata = split == std::string::npos ? input : input.substr(split + 1);

  try {
    const auto bytes = std::span(reinterpret_cast<const std::uint8_t*>(metadata.data()), metadata.size());
    (void)okrobot::scan::parseRecord3dMetadata(bytes, "metadata", 16384);
  } catch (const okrobot::Error&) {
  }

  std::vector<std::pair<std::string, std::string>> entries = {{"metadata", metadata}};
  std::size_t start = 0;
  while (start < names.size() && entries.size() < 16) {
    const auto end = std::min(names.find('\n', start), names.size());
    const std::string name = names.substr(start, end - start);
    (void)okrobot::scan::unsafeZipNameReason(name);
    if (!name.empty()) entries.emplace_back(name, std::string("\xff\xd8\xff", 3));
    start = end + 1;
  }
  if (!writeZip(entries)) return 0;
  try {
    auto scan = okrobot::scan::openScan(zipPath());
    (void)scan->memoryBytes();
  } catch (const okrobot::Error&) {
  }
  return 0;
}
