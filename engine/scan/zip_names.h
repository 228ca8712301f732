#pragma once
/// Internal helpers shared by the .r3d reader and writer: ZIP entry name rules.

#include <string>
#include <string_view>

namespace okrobot::scan {

/// Why `name` is not a safe relative ZIP entry name (absolute, drive letter, backslash, `..` or
/// `.` component, empty component, control character), or an empty string when it is safe.
std::string unsafeZipNameReason(std::string_view name);

/// True for names Record3D itself uses: `metadata`, `icon`, `sound.m4a`, anything under `rgbd/`.
bool isRecord3dEntryName(std::string_view name);

/// The folder that holds okrobot's own extra entries in a .r3d ("okrobot/").
inline constexpr std::string_view kExtraEntryPrefix = "okrobot/";

}  // namespace okrobot::scan
