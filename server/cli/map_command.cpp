// `okrobot map build SCAN --out DIR`: build a map offline, as the server would, without a server.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/core/config.h"
#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/core/thread_pool.h"
#include "engine/mapping/map_builder.h"
#include "engine/mapping/map_file.h"
#include "engine/mapping/occupancy_image.h"
#include "engine/perception/perception.h"
#include "engine/robot/robot_link.h"
#include "engine/scan/scan.h"
#include "engine/store/atomic_file.h"
#include "server/cli/commands.h"
#include "server/cli/logging.h"
#include "server/map_library.h"

namespace okrobot::cli {

namespace fs = std::filesystem;

namespace {

constexpr const char* kUsage =
    "usage: okrobot map build SCAN --out DIR [options]\n"
    "\n"
    "Build the semantic map of a scan (.r3d or an EXR + JPG export) offline, exactly as the server\n"
    "builds it for POST /api/v1/maps: writes DIR/map.okm (the map file the server reads) and\n"
    "DIR/occupancy.png, and prints the map's summary as JSON on stdout.\n"
    "\n"
    "  --out DIR             output folder (created)\n"
    "  --backend B           perception backend (perception.backend): labels, torch, none\n"
    "  --set KEY=VALUE       override a config key, e.g. --set perception.miss_rate=0 (repeatable)\n"
    "  --option KEY=VALUE    a map option as POST /api/v1/maps takes it under \"options\", e.g.\n"
    "                        --option stride=2 --option labels='[\"mug\",\"sink\"]' (VALUE is read as\n"
    "                        JSON when it parses, else as a string; repeatable)\n"
    "  --config FILE         YAML config (default config/okrobot.yaml when present)\n"
    "  --threads N           engine threads (default engine.threads; 0 = one per core)\n"
    "  --scale S             occupancy.png pixels per cell, 1..32 (default 4)\n"
    "  --quiet               no progress lines on stderr\n"
    "  --help                this text\n"
    "\n"
    "Exit status: 0 ok, 1 the build failed (the reason is printed), 2 bad usage.\n";

int usageError(const std::string& why) {
  std::fprintf(stderr, "okrobot map: %s\n%s", why.c_str(), kUsage);
  return 2;
}

std::string defaultConfigPath() {
  if (fs::exists("config/okrobot.yaml")) return "config/okrobot.yaml";
  const auto in_source = fs::path(OKROBOT_SOURCE_DIR) / "config/okrobot.yaml";
  return fs::exists(in_source) ? in_source.string() : "";
}

/// "key=value" -> (key, JSON value): JSON when it parses, else the text as a string.
bool parseOption(const std::string& text, nlohmann::json& options) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0) return false;
  const std::string key = text.substr(0, eq);
  const std::string value = text.substr(eq + 1);
  nlohmann::json parsed = nlohmann::json::parse(value, nullptr, false);
  options[key] = parsed.is_discarded() ? nlohmann::json(value) : parsed;
  return true;
}

void writeFileAtomically(const fs::path& path, const std::vector<std::uint8_t>& bytes) {
  store::AtomicFileWriter writer(path);
  writer.write(bytes);
  writer.commit();
}

}  // namespace

int runMap(const std::vector<std::string>& args) {
  if (args.empty()) return usageError("missing action (build)");
  if (args[0] == "--help" || args[0] == "-h") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (args[0] != "build") return usageError("unknown action '" + args[0] + "'");
  std::string scan_path, out_dir, config_path = defaultConfigPath();
  std::vector<std::string> overrides;
  nlohmann::json options_json = nlohmann::json::object();
  int threads = -1, scale = 4;
  bool quiet = false;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](std::string& v) {
      if (i + 1 >= args.size()) return false;
      v = args[++i];
      return true;
    };
    std::string v;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--out") {
      if (!value(out_dir) || out_dir.empty()) return usageError("--out needs a folder");
    } else if (a == "--backend") {
      if (!value(v)) return usageError("--backend needs a name");
      overrides.push_back("perception.backend=" + v);
    } else if (a == "--set") {
      if (!value(v) || v.find('=') == std::string::npos) return usageError("--set needs KEY=VALUE");
      overrides.push_back(v);
    } else if (a == "--option") {
      if (!value(v) || !parseOption(v, options_json)) return usageError("--option needs KEY=VALUE");
    } else if (a == "--config") {
      if (!value(config_path)) return usageError("--config needs a file");
    } else if (a == "--threads" || a == "--scale") {
      if (!value(v)) return usageError(a + " needs a number");
      try {
        std::size_t used = 0;
        const int n = std::stoi(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
        if (a == "--threads") {
          if (n < 0 || n > 256) return usageError("--threads must be 0..256");
          threads = n;
        } else {
          if (n < 1 || n > 32) return usageError("--scale must be 1..32");
          scale = n;
        }
      } catch (const std::exception&) {
        return usageError(a + " must be a number, got '" + v + "'");
      }
    } else if (a == "--quiet") {
      quiet = true;
    } else if (!a.empty() && a[0] == '-') {
      return usageError("unknown option '" + a + "'");
    } else if (scan_path.empty()) {
      scan_path = a;
    } else {
      return usageError("more than one SCAN given");
    }
  }
  if (scan_path.empty()) return usageError("missing SCAN");
  if (out_dir.empty()) return usageError("missing --out DIR");

  try {
    Config config = loadConfig(config_path, overrides, {perception::backendRegistry().choice(),
                                                        robot::linkRegistry().choice()});
    setUpLogging(config.log);
    // Validated before any work, with the same messages as the API ("options.<key>").
    const mapping::MapOptions options = mapping::mapOptionsFromJson(dumpJson(options_json));
    const auto backend = perception::makeBackend(config.perception);
    const auto scan = scan::openScan(scan_path);
    const auto detector = backend->makeDetector(server::detectorContext(*scan, options));
    ThreadPool pool(static_cast<std::size_t>(threads >= 0 ? threads : config.engine.threads));

    const auto start = std::chrono::steady_clock::now();
    std::mutex print_mutex;
    double last_print = -1;
    Progress progress;
    progress.report = [&](double fraction, const std::string& phase) {
      if (quiet) return;
      std::lock_guard lock(print_mutex);
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (t - last_print < 1.0 && fraction < 1.0) return;
      last_print = t;
      std::fprintf(stderr, "map: %-16s %5.1f%%  %6.1f s\n", phase.c_str(), 100 * fraction, t);
    };
    const mapping::MapResult map =
        mapping::buildMap(*scan, options, backend->info(), detector.get(), pool, progress);
    mapping::writeMapFile(out_dir, map);
    mapping::OccupancyImageOptions image_options;
    image_options.pixels_per_cell = scale;
    writeFileAtomically(fs::path(out_dir) / "occupancy.png",
                        mapping::encodePng(mapping::renderOccupancy(map.grid, image_options)));
    nlohmann::json summary = nlohmann::json::parse(mapping::mapSummaryJson(map), nullptr, false);
    summary["files"] = {{"map", (fs::path(out_dir) / mapping::kMapFileName).string()},
                        {"occupancy", (fs::path(out_dir) / "occupancy.png").string()}};
    std::cout << dumpJson(summary, 2) << "\n";
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot map: %s: %s%s\n", std::string(codeName(e.code())).c_str(), e.what(),
                 e.field().empty() ? "" : (" (" + e.field() + ")").c_str());
    return 1;
  }
}

}  // namespace okrobot::cli
