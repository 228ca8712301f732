#include "engine/scan/zip_names.h"

#include <algorithm>

#include "engine/core/json_io.h"

namespace okrobot::scan {

std::string unsafeZipNameReason(std::string_view name) {
  if (name.empty()) return "is empty";
  if (!validUtf8(name)) return "is not valid UTF-8";
  if (name.front() == '/') return "is an absolute path";
  if (name.size() >= 2 && name[1] == ':') return "starts with a drive letter";
  for (const char c : name) {
    if (c == '\\') return "contains a backslash";
    if (static_cast<unsigned char>(c) < 0x20) return "contains a control character";
  }
  std::size_t start = 0;
  while (start <= name.size()) {
    const std::size_t end = std::min(name.find('/', start), name.size());
    const std::string_view part = name.substr(start, end - start);
    if (part == "..") return "contains a '..' component";
    if (part == ".") return "contains a '.' component";
    // An empty last part is a directory entry ("rgbd/"), which is harmless.
    if (part.empty() && end != name.size()) return "contains an empty component";
    start = end + 1;
  }
  return {};
}

bool isRecord3dEntryName(std::string_view name) {
  return name == "metadata" || name == "icon" || name == "sound.m4a" || name.starts_with("rgbd/");
}

}  // namespace okrobot::scan
