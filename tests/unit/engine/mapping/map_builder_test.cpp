// buildMap on a real synthetic scan (written by engine/sim as a .r3d, read back by engine/scan):
// floor and gravity against the scene's ground truth, thread-count independence, map files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "engine/core/error.h"
#include "engine/mapping/map_builder.h"
#include "engine/mapping/map_file.h"
#include "engine/perception/perception.h"
#include "engine/scan/scan.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/synth.h"
#include "engine/sim/trajectory.h"

namespace okrobot::mapping {
namespace {

namespace fs = std::filesystem;

struct SynthHome {
  fs::path dir;
  fs::path scan_path;
  sim::Scene scene;
  Eigen::Isometry3d T_world_file;
};

// Removes the home's folder when the test process exits (ctest runs each test in its own process, so a left
// folder per test filled the disk).
struct RemovedAtExit {
  fs::path dir;
  ~RemovedAtExit() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

// One small home for every test of this file (synthesis takes seconds).
const SynthHome& home() {
  static const RemovedAtExit cleanup{fs::temp_directory_path() / ("okrobot_map_test_" + std::to_string(::getpid()))};
  static const SynthHome h = [] {
    SynthHome out;
    out.dir = cleanup.dir;
    fs::create_directories(out.dir);
    sim::SynthOptions o;
    o.seed = 3;
    o.rooms = 1;
    o.frames = 240;
    out.scan_path = out.dir / "home.r3d";
    sim::synthesizeScan(o, out.scan_path);
    sim::SceneOptions so;
    so.seed = o.seed;
    so.rooms = o.rooms;
    out.scene = sim::generateScene(so);
    sim::TrajectoryOptions to;
    to.seed = o.seed;
    to.frames = o.frames;
    to.fps = o.fps;
    out.T_world_file = sim::fileFrame(sim::planScanTrajectory(out.scene, to));
    return out;
  }();
  return h;
}

const perception::BackendInfo kGeometry{"none", "", 0, false};

MapResult build(std::size_t threads, const MapOptions& options = {}) {
  const auto scan = scan::openScan(home().scan_path);
  ThreadPool pool(threads);
  return buildMap(*scan, options, kGeometry, nullptr, pool);
}

TEST(MapBuilder, FloorIsLevelAndAtZeroInTheSceneWorld) {
  const MapResult m = build(2);
  const Eigen::Isometry3d T_world_map = home().T_world_file * m.T_scan_map;
  // The map's z axis is the world's up.
  const double tilt_deg = std::acos(std::clamp(T_world_map.linear().col(2).dot(Eigen::Vector3d::UnitZ()), -1.0, 1.0)) *
                          180.0 / 3.14159265358979;
  EXPECT_LT(tilt_deg, 1.0);
  // Map z = 0 is the world floor, over the whole home.
  const auto bounds = home().scene.bounds();
  for (double x : {bounds.min.x(), bounds.max.x()})
    for (double y : {bounds.min.y(), bounds.max.y()}) {
      const Eigen::Vector3d p_map = T_world_map.inverse() * Eigen::Vector3d(x, y, 0);
      EXPECT_LT(std::abs(p_map.z()), 0.02) << x << "," << y;
    }
  EXPECT_GT(m.floor.inliers, 1000);
  EXPECT_LT(m.floor.residual_m, 0.02);
  // The first camera is not level (a phone looks down), so the fit had work to do.
  EXPECT_GT(m.floor.tilt_deg, 0.0);
  EXPECT_GT(m.voxels.voxels.size(), 1000u);
  EXPECT_EQ(m.frames_used, 240);
  // align_walls: the synthetic home's walls run along world x and y, so the map's x axis lies
  // along one of them (a multiple of 90 degrees).
  const Eigen::Vector3d x_world = T_world_map.linear().col(0);
  const double yaw = std::atan2(x_world.y(), x_world.x());
  EXPECT_LT(std::abs(std::remainder(yaw, 3.14159265358979 / 2)) * 180 / 3.14159265358979, 1.0) << yaw << " wall yaw " << m.floor.wall_yaw_deg;
}

TEST(MapBuilder, ObstaclesAgreeWithGroundTruth) {
  const MapResult m = build(2);
  const Eigen::Isometry3d T_world_map = home().T_world_file * m.T_scan_map;
  const sim::OccupancyGrid truth = sim::groundTruthGrid(home().scene);
  // Every map obstacle cell has a true obstacle within one cell (10 cm tolerance).
  int obstacles = 0, right = 0;
  for (int j = 0; j < m.grid.height; ++j)
    for (int i = 0; i < m.grid.width; ++i) {
      if (m.grid.at(i, j) != CellState::obstacle) continue;
      ++obstacles;
      const Eigen::Vector2d c = m.grid.center(i, j);
      const Eigen::Vector3d w = T_world_map * Eigen::Vector3d(c.x(), c.y(), 0.5);
      const Eigen::Vector2i t = truth.cellOf(w.head<2>());
      bool near = false;
      for (int dj = -1; dj <= 1 && !near; ++dj)
        for (int di = -1; di <= 1 && !near; ++di)
          near = truth.inside(t.x() + di, t.y() + dj) && truth.at(t.x() + di, t.y() + dj) == sim::Cell::occupied;
      right += near;
    }
  ASSERT_GT(obstacles, 50);
  EXPECT_GE(static_cast<double>(right) / obstacles, 0.95);
  EXPECT_GT(m.grid.largest_free_region_cells, 100);
}

TEST(MapBuilder, SameResultForAnyThreadCount) {
  const MapResult a = build(0), b = build(1), c = build(3);
  for (const MapResult* m : {&b, &c}) {
    ASSERT_EQ(a.voxels.voxels.size(), m->voxels.voxels.size());
    for (std::size_t i = 0; i < a.voxels.voxels.size(); ++i) {
      const Voxel &x = a.voxels.voxels[i], &y = m->voxels.voxels[i];
      ASSERT_EQ(std::memcmp(x.position.data(), y.position.data(), 12), 0) << i;
      ASSERT_EQ(x.rgb, y.rgb);
      ASSERT_EQ(x.points, y.points);
    }
    EXPECT_EQ(a.grid.cells, m->grid.cells);
    EXPECT_EQ(a.T_scan_map.matrix(), m->T_scan_map.matrix());
  }
}

TEST(MapBuilder, FloorOverrideAndBadOptions) {
  MapOptions o;
  o.floor_plane = Eigen::Vector4d(0, 0, 1, 0);  // deliberately wrong: the scan's frame is not level
  const MapResult m = build(1, o);
  EXPECT_TRUE(m.floor.overridden);
  EXPECT_EQ(m.floor.plane_scan, Eigen::Vector4d(0, 0, 1, 0));
  MapOptions bad;
  bad.voxel_size = 2;
  try {
    build(1, bad);
    FAIL() << "voxel_size 2 accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "options.voxel_size");
  }
}

TEST(MapBuilder, CancelStopsTheBuild) {
  const auto scan = scan::openScan(home().scan_path);
  ThreadPool pool(1);
  StopToken stop;
  stop.requestStop();
  try {
    buildMap(*scan, {}, kGeometry, nullptr, pool, {}, stop);
    FAIL() << "not canceled";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::canceled);
  }
}

// A detector that reads RGB pixels (as the torch backend does): the build must hand it full size.
class RgbReadingDetector final : public perception::Detector {
 public:
  std::vector<perception::Instance> detect(const RgbdImage&, std::uint64_t, const StopToken&) const override { return {}; }
  const std::vector<std::string>& prompts() const override { return prompts_; }

 private:
  std::vector<std::string> prompts_;
};

perception::DetectorContext labelsContext(const scan::Scan& scan) {
  perception::DetectorContext context;
  const std::vector<std::uint8_t> scene = scan.readExtraEntry("okrobot/scene.json");
  context.scene_json.assign(scene.begin(), scene.end());
  return context;
}

TEST(MapBuilder, DecodesRgbAtTheDepthResolutionUnlessTheDetectorReadsIt) {
  const auto scan = scan::openScan(home().scan_path);
  ASSERT_EQ(scan->info().rgb_width, 720);
  ASSERT_EQ(scan->info().depth_width, 192);
  const auto labels = perception::makeBackend({})->makeDetector(labelsContext(*scan));
  ASSERT_FALSE(labels->readsRgbPixels());
  EXPECT_EQ(mapFrameParts(scan->info(), labels.get()).rgb_scale, 4) << "180 x 240 RGB over 192 x 256 depth";
  EXPECT_TRUE(mapFrameParts(scan->info(), labels.get()).instance_ids);
  EXPECT_EQ(mapFrameParts(scan->info(), nullptr).rgb_scale, 4);
  EXPECT_FALSE(mapFrameParts(scan->info(), nullptr).instance_ids);
  const RgbReadingDetector reads;
  EXPECT_EQ(mapFrameParts(scan->info(), &reads).rgb_scale, 1);
  scan::ScanInfo faceid = scan->info();
  faceid.rgb_width = 640;
  faceid.rgb_height = 480;
  faceid.depth_width = 640;
  faceid.depth_height = 480;
  EXPECT_EQ(mapFrameParts(faceid, nullptr).rgb_scale, 1) << "depth as large as the RGB";
}

TEST(MapBuilder, BestViewBoxesAreInFullSizeRgbPixels) {
  // The build decodes RGB at 1/4 for the labels backend; a voxel's best-view box must still be
  // the detection's box in the stored frame's pixels (thumbnails crop the full JPEG): the same
  // box the detector gives on that frame decoded at full size.
  const auto scan = scan::openScan(home().scan_path);
  const auto backend = perception::makeBackend({});
  const auto detector = backend->makeDetector(labelsContext(*scan));
  ThreadPool pool(1);
  const MapResult m = buildMap(*scan, {}, backend->info(), detector.get(), pool);
  scan::FrameParts full;
  full.instance_ids = true;
  int checked = 0;
  float widest = 0;
  for (std::size_t i = 0; i < m.voxels.voxels.size() && checked < 40; i += 97) {
    const BestView& best = m.voxels.voxels[i].best;
    if (best.frame < 0) continue;
    const RgbdImage image = scan::toRgbdImage(scan->frame(static_cast<std::size_t>(best.frame), full));
    ASSERT_EQ(image.rgb_width, 720);
    bool found = false;
    for (const auto& inst : detector->detect(image, static_cast<std::uint64_t>(best.frame)))
      found = found || (std::abs(inst.box.x0 - best.box[0]) < 1e-3f && std::abs(inst.box.y0 - best.box[1]) < 1e-3f &&
                        std::abs(inst.box.x1 - best.box[2]) < 1e-3f && std::abs(inst.box.y1 - best.box[3]) < 1e-3f);
    EXPECT_TRUE(found) << "voxel " << i << ": box " << best.box[0] << "," << best.box[1] << " - " << best.box[2] << ","
                       << best.box[3] << " is no detection's box in frame " << best.frame;
    widest = std::max(widest, best.box[2]);
    ++checked;
  }
  EXPECT_GE(checked, 10);
  EXPECT_GT(widest, 200.0f) << "boxes never reach past the quarter-size image";
}

TEST(MapFile, RoundTripAndCorruption) {
  const MapResult m = build(2);
  const fs::path dir = home().dir / "map";
  writeMapFile(dir, m);
  const MapResult r = readMapFile(dir);
  EXPECT_EQ(r.voxels.voxels.size(), m.voxels.voxels.size());
  EXPECT_EQ(r.grid.cells, m.grid.cells);
  EXPECT_EQ(r.grid.inflated, m.grid.inflated);
  EXPECT_TRUE(r.T_scan_map.matrix().isApprox(m.T_scan_map.matrix(), 1e-12));
  EXPECT_EQ(mapSummaryJson(r), mapSummaryJson(m));

  const fs::path file = dir / kMapFileName;
  std::vector<char> bytes(fs::file_size(file));
  std::ifstream(file, std::ios::binary).read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  auto expectCorrupt = [&](const std::vector<char>& data, const std::string& section) {
    std::ofstream(file, std::ios::binary | std::ios::trunc).write(data.data(), static_cast<std::streamsize>(data.size()));
    try {
      readMapFile(dir);
      ADD_FAILURE() << "accepted a corrupt file (" << section << ")";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::corrupt_input);
      EXPECT_EQ(e.field(), section) << e.what();
    }
  };
  auto flipped = bytes;
  flipped[bytes.size() - 3] ^= 0x5a;  // inside the last section (GINF)
  expectCorrupt(flipped, "GINF");
  auto version = bytes;
  version[8] = 9;
  expectCorrupt(version, "header");
  expectCorrupt(std::vector<char>(bytes.begin(), bytes.begin() + static_cast<long>(bytes.size() / 2)),
                bytes.size() / 2 > 200 ? "VOXL" : "META");
  expectCorrupt({}, "header");
  fs::remove(file);
  try {
    readMapFile(dir);
    ADD_FAILURE() << "missing file accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::not_found);
  }
}

}  // namespace
}  // namespace okrobot::mapping
