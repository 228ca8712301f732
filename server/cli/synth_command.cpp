// `okrobot synth`: write a synthetic home as a real Record3D .r3d scan plus its ground truth, or
// just its ground-truth occupancy grid / task list.
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/synth.h"
#include "engine/sim/tasks.h"
#include "server/cli/commands.h"

namespace okrobot::cli {

namespace {

constexpr const char* kUsage =
    "usage: okrobot synth --seed N --out HOME.r3d [options]\n"
    "       okrobot synth --seed N --gt-grid GRID.png|GRID.json [--rooms K]\n"
    "       okrobot synth --seed N --tasks TASKS.json [--rooms K]\n"
    "\n"
    "Generate a synthetic home (deterministic per seed) and write it as a real Record3D .r3d scan:\n"
    "a hand-held walk through the rooms with RGB 720x960, LiDAR depth 192x256 and confidence, poses in\n"
    "Record3D's convention (world = first camera). Ground truth goes into extra entries under okrobot/\n"
    "(scene.json, tasks.json, gt_grid.json, true_poses.json, instances/N.ids).\n"
    "\n"
    "  --seed N           home and walk seed (default 1)\n"
    "  --out FILE         the .r3d to write (written to FILE.tmp, then renamed)\n"
    "  --rooms K          rooms, 1..6 (default 3)\n"
    "  --frames F         frames (default 1800 = 60 s at 30 fps)\n"
    "  --fps 30|60        frame rate (default 30)\n"
    "  --noise LEVEL      sensor realism: none, low, default, high (default: default)\n"
    "  --jpeg-quality Q   1..100 (default 85)\n"
    "  --encoding E       depth/conf LZFSE blocks: lzfse (default: bvx2, what the app writes), lzvn, stored\n"
    "  --no-instances     do not write per-frame instance-id images\n"
    "  --threads T        render threads (default: one per core)\n"
    "  --gt-grid FILE     write the true 10 cm occupancy grid (obstacles 0.1-1.5 m) as PNG or JSON\n"
    "  --tasks FILE       write the feasible pick/place task list as JSON\n"
    "  --quiet            no progress lines\n"
    "  --help             this text\n"
    "\n"
    "Exit status: 0 ok, 1 failure, 2 bad usage.\n";

int usageError(const std::string& why) {
  std::fprintf(stderr, "okrobot synth: %s\n%s", why.c_str(), kUsage);
  return 2;
}

bool parseInt(const std::string& text, long long lo, long long hi, long long& out) {
  try {
    std::size_t used = 0;
    const long long v = std::stoll(text, &used);
    if (used != text.size() || v < lo || v > hi) return false;
    out = v;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

void writeFile(const std::string& path, const void* data, std::size_t size) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw Error(Code::io_error, "cannot create " + tmp);
    f.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!f) throw Error(Code::io_error, "cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw Error(Code::io_error, "cannot rename " + tmp);
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

int runSynth(const std::vector<std::string>& args) {
  sim::SynthOptions options;
  std::string out, grid_path, tasks_path;
  bool quiet = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](std::string& v) {
      if (i + 1 >= args.size()) return false;
      v = args[++i];
      return true;
    };
    std::string v;
    long long n = 0;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--seed") {
      if (!value(v) || !parseInt(v, 0, (1ll << 62), n)) return usageError("--seed needs a non-negative integer");
      options.seed = static_cast<std::uint64_t>(n);
    } else if (a == "--out") {
      if (!value(out)) return usageError("--out needs a file name");
    } else if (a == "--rooms") {
      if (!value(v) || !parseInt(v, 1, 6, n)) return usageError("--rooms needs 1..6");
      options.rooms = static_cast<int>(n);
    } else if (a == "--frames") {
      if (!value(v) || !parseInt(v, 1, 20000, n)) return usageError("--frames needs 1..20000");
      options.frames = static_cast<int>(n);
    } else if (a == "--fps") {
      if (!value(v) || !parseInt(v, 1, 120, n) || (n != 30 && n != 60)) return usageError("--fps needs 30 or 60");
      options.fps = static_cast<int>(n);
    } else if (a == "--noise") {
      if (!value(v)) return usageError("--noise needs none, low, default or high");
      try {
        options.sensor = sim::SensorOptions::preset(v);
      } catch (const Error& e) {
        return usageError(e.what());
      }
    } else if (a == "--jpeg-quality") {
      if (!value(v) || !parseInt(v, 1, 100, n)) return usageError("--jpeg-quality needs 1..100");
      options.jpeg_quality = static_cast<int>(n);
    } else if (a == "--encoding") {
      if (!value(v)) return usageError("--encoding needs lzvn, lzfse or stored");
      if (v == "lzvn") options.encoding = scan::LzfseEncoding::lzvn;
      else if (v == "lzfse") options.encoding = scan::LzfseEncoding::lzfse;
      else if (v == "stored") options.encoding = scan::LzfseEncoding::stored;
      else return usageError("--encoding needs lzvn, lzfse or stored, got '" + v + "'");
    } else if (a == "--no-instances") {
      options.instance_ids = false;
    } else if (a == "--threads") {
      if (!value(v) || !parseInt(v, 0, 256, n)) return usageError("--threads needs 0..256");
      options.threads = static_cast<std::size_t>(n);
    } else if (a == "--gt-grid") {
      if (!value(grid_path)) return usageError("--gt-grid needs a .png or .json file name");
      if (!endsWith(grid_path, ".png") && !endsWith(grid_path, ".json"))
        return usageError("--gt-grid file must end in .png or .json");
    } else if (a == "--tasks") {
      if (!value(tasks_path)) return usageError("--tasks needs a file name");
    } else if (a == "--quiet" || a == "-q") {
      quiet = true;
    } else {
      return usageError("unknown argument '" + a + "'");
    }
  }
  if (out.empty() && grid_path.empty() && tasks_path.empty())
    return usageError("give --out, --gt-grid or --tasks");
  try {
    if (!grid_path.empty() || !tasks_path.empty()) {
      sim::SceneOptions so;
      so.seed = options.seed;
      so.rooms = options.rooms;
      const sim::Scene scene = sim::generateScene(so);
      if (!grid_path.empty()) {
        const sim::OccupancyGrid grid = sim::groundTruthGrid(scene);
        if (endsWith(grid_path, ".png")) {
          const auto png = sim::gridToPng(grid);
          writeFile(grid_path, png.data(), png.size());
        } else {
          const std::string json = sim::gridToJson(grid);
          writeFile(grid_path, json.data(), json.size());
        }
        if (!quiet)
          std::fprintf(stderr, "okrobot synth: wrote %s (%d x %d cells of %.2f m)\n", grid_path.c_str(), grid.width,
                       grid.height, grid.resolution);
      }
      if (!tasks_path.empty()) {
        sim::TaskOptions to;
        to.seed = options.seed;
        const auto tasks = sim::generateTasks(scene, to);
        const std::string json = sim::tasksToJson(scene, tasks);
        writeFile(tasks_path, json.data(), json.size());
        if (!quiet) std::fprintf(stderr, "okrobot synth: wrote %s (%zu tasks)\n", tasks_path.c_str(), tasks.size());
      }
    }
    if (!out.empty()) {
      Progress progress;
      int last_decile = -1;
      progress.report = [&](double fraction, const std::string& stage) {
        const int decile = static_cast<int>(fraction * 10);
        if (quiet || decile == last_decile) return;
        last_decile = decile;
        std::fprintf(stderr, "okrobot synth: %3.0f%% %s\n", fraction * 100, stage.c_str());
      };
      const sim::SynthResult r = sim::synthesizeScan(options, out, progress);
      std::printf("%s: %d frames (%.1f s at %d fps), %d objects, %d tasks, walk %.1f m, %.1f MB, made in %.1f s\n",
                  r.path.string().c_str(), r.frames, r.duration_s, options.fps, r.objects, r.tasks,
                  r.path_length_m, static_cast<double>(r.bytes) / 1e6, r.seconds);
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot synth: %s: %s\n", std::string(codeName(e.code())).c_str(), e.what());
    return e.code() == Code::invalid_argument ? 2 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "okrobot synth: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace okrobot::cli
