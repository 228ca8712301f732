// `okrobot scan inspect FILE [--json] [--sample N]`: what a Record3D scan holds.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/core/error.h"
#include "engine/scan/scan.h"
#include "engine/scan/scan_summary.h"
#include "server/cli/commands.h"

namespace okrobot::cli {

namespace {

constexpr const char* kUsage =
    "usage: okrobot scan inspect FILE [--json] [--sample N]\n"
    "\n"
    "Open a Record3D scan (.r3d, or an EXR + JPG export folder or zip), validate it and print\n"
    "frames, fps, duration, RGB and depth resolution, camera type, depth range (min/median/max\n"
    "over sampled frames), confidence histogram and trajectory length.\n"
    "\n"
    "  --json      print one JSON object instead of text\n"
    "  --sample N  frames decoded for the depth statistics (default 32)\n"
    "  --help      this text\n"
    "\n"
    "Exit status: 0 ok, 1 the scan is unreadable or invalid, 2 bad usage.\n";

int usageError(const std::string& why) {
  std::fprintf(stderr, "okrobot scan: %s\n%s", why.c_str(), kUsage);
  return 2;
}

const char* cameraName(scan::CameraType type) {
  return type == scan::CameraType::faceid ? "faceid" : "lidar";
}

nlohmann::json toJson(const scan::ScanSummary& s) {
  return {
      {"frames", s.frames},
      {"fps", s.fps},
      {"duration_s", s.duration_s},
      {"rgb_size", {s.rgb_width, s.rgb_height}},
      {"depth_size", {s.depth_width, s.depth_height}},
      {"camera_type", cameraName(s.camera_type)},
      {"has_confidence", s.has_confidence},
      {"sampled_frames", s.sampled_frames},
      {"depth_m", {{"min", s.depth_min_m}, {"median", s.depth_median_m}, {"max", s.depth_max_m}}},
      {"confidence_histogram",
       {{"low", s.confidence_histogram[0]},
        {"medium", s.confidence_histogram[1]},
        {"high", s.confidence_histogram[2]}}},
      {"trajectory_m", s.trajectory_m},
  };
}

void printText(const std::string& file, const char* format, const scan::ScanSummary& s) {
  std::printf("%s (%s)\n", file.c_str(), format);
  std::printf("  frames          %zu\n", s.frames);
  std::printf("  fps             %g\n", s.fps);
  std::printf("  duration        %.3f s\n", s.duration_s);
  std::printf("  rgb             %d x %d\n", s.rgb_width, s.rgb_height);
  std::printf("  depth           %d x %d\n", s.depth_width, s.depth_height);
  std::printf("  camera          %s\n", cameraName(s.camera_type));
  std::printf("  depth range     min %.3f  median %.3f  max %.3f m (%zu sampled frames)\n",
              s.depth_min_m, s.depth_median_m, s.depth_max_m, s.sampled_frames);
  if (s.has_confidence) {
    const double total = static_cast<double>(s.confidence_histogram[0] + s.confidence_histogram[1] +
                                             s.confidence_histogram[2]);
    const auto pct = [&](int i) { return total > 0 ? 100.0 * s.confidence_histogram[i] / total : 0.0; };
    std::printf("  confidence      low %.1f%%  medium %.1f%%  high %.1f%%\n", pct(0), pct(1), pct(2));
  } else {
    std::printf("  confidence      none\n");
  }
  std::printf("  trajectory      %.3f m\n", s.trajectory_m);
}

}  // namespace

int runScan(const std::vector<std::string>& args) {
  if (args.empty()) return usageError("missing action (inspect)");
  if (args[0] == "--help" || args[0] == "-h") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (args[0] != "inspect") return usageError("unknown action '" + args[0] + "'");
  std::string file;
  bool json = false;
  scan::ScanSummaryOptions options;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--json") {
      json = true;
    } else if (a == "--sample") {
      if (i + 1 >= args.size()) return usageError("--sample needs a number");
      try {
        const long long v = std::stoll(args[++i]);
        if (v < 1) return usageError("--sample must be at least 1");
        options.max_sampled_frames = static_cast<std::size_t>(v);
      } catch (const std::exception&) {
        return usageError("--sample must be a number, got '" + args[i] + "'");
      }
    } else if (!a.empty() && a[0] == '-') {
      return usageError("unknown option '" + a + "'");
    } else if (file.empty()) {
      file = a;
    } else {
      return usageError("more than one FILE given");
    }
  }
  if (file.empty()) return usageError("missing FILE");
  try {
    const auto s = scan::openScan(file);
    const scan::ScanSummary summary = scan::summarizeScan(*s, options);
    const char* format = s->info().format == scan::ScanFormat::r3d ? "r3d" : "exr_jpg";
    if (json) {
      nlohmann::json out = toJson(summary);
      out["format"] = format;
      std::cout << out.dump() << "\n";
    } else {
      printText(file, format, summary);
    }
    return 0;
  } catch (const Error& e) {
    if (json) {
      nlohmann::json err = {{"error", std::string(codeName(e.code()))}, {"message", e.what()}};
      if (!e.field().empty()) err["field"] = e.field();
      std::cout << err.dump() << "\n";
    }
    std::fprintf(stderr, "okrobot scan: %s: %s\n", std::string(codeName(e.code())).c_str(), e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
