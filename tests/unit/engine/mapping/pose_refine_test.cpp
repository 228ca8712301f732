// Pose refinement on a real synthetic scan whose reported poses drift, scored against the walk's
// true poses (okrobot/true_poses.json, written by the synthesizer and never read by the build).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/mapping/map_builder.h"
#include "engine/perception/perception.h"
#include "engine/scan/frame.h"
#include "engine/scan/scan.h"
#include "engine/sim/synth.h"

namespace okrobot::mapping {
namespace {

namespace fs = std::filesystem;

struct DriftingScan {
  fs::path dir;
  fs::path path;
  ~DriftingScan() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

// One room, 20 s, with three times the default drift (up to about 4.5 cm) and the default depth
// noise.
const DriftingScan& drifting() {
  static const DriftingScan s = [] {
    DriftingScan out;
    out.dir = fs::temp_directory_path() / ("okrobot_pose_refine_test_" + std::to_string(::getpid()));
    fs::create_directories(out.dir);
    out.path = out.dir / "drift.r3d";
    sim::SynthOptions o;
    o.seed = 2;
    o.rooms = 1;
    o.frames = 600;
    o.sensor.drift_translation_m_per_sqrt_s *= 3;
    o.sensor.drift_yaw_rad_per_sqrt_s *= 3;
    sim::synthesizeScan(o, out.path);
    return out;
  }();
  return s;
}

const perception::BackendInfo kGeometry{"none", "", 0, false};

// Camera position errors (metres) of `poses` against the true walk.
std::vector<double> positionErrors(const scan::Scan& scan, const std::vector<Eigen::Isometry3d>& poses) {
  const std::vector<std::uint8_t> bytes = scan.readExtraEntry("okrobot/true_poses.json");
  const nlohmann::json truth = nlohmann::json::parse(bytes.begin(), bytes.end()).at("poses");
  std::vector<double> out;
  for (std::size_t k = 0; k < truth.size() && k < poses.size(); ++k) {
    double p[7];
    for (int i = 0; i < 7; ++i) p[i] = truth[k].at(i).get<double>();
    out.push_back((scan::poseFromRecord3d(p).translation() - poses[k].translation()).norm());
  }
  return out;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

MapResult buildGeometry(const scan::Scan& scan, bool refine, std::size_t threads) {
  ThreadPool pool(threads);
  MapOptions o;
  o.refine_poses = refine;
  return buildMap(scan, o, kGeometry, nullptr, pool);
}

double maxOf(const std::vector<double>& v) { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }

// Only part of the drift can come out here: a wall first seen late in the walk is mapped with the
// drift of that moment, and registration only takes out the drift since a surface was first seen.
// Measured when written: mean 1.68 cm against 2.02 reported, max 3.62 against 4.42.
TEST(PoseRefine, ReducesTheDriftOfAWalkThroughOneRoom) {
  const auto scan = scan::openScan(drifting().path);
  const MapResult m = buildGeometry(*scan, true, 0);
  ASSERT_EQ(m.T_scan_camera.size(), scan->info().frame_count);
  const std::vector<double> reported = positionErrors(*scan, scan->info().T_world_camera);
  const std::vector<double> refined = positionErrors(*scan, m.T_scan_camera);
  ASSERT_EQ(reported.size(), refined.size());
  ASSERT_GT(maxOf(reported), 0.03) << "the scan should drift for this test to mean anything";
  EXPECT_TRUE(m.pose_refinement.enabled);
  EXPECT_GT(m.pose_refinement.accepted, m.pose_refinement.keyframes / 2);
  EXPECT_LT(mean(refined), 0.9 * mean(reported)) << "mean camera error " << mean(refined) << " m, reported " << mean(reported);
  EXPECT_LT(maxOf(refined), 0.9 * maxOf(reported)) << "max camera error " << maxOf(refined) << " m, reported " << maxOf(reported);
}

TEST(PoseRefine, OffLeavesTheReportedPoses) {
  const auto scan = scan::openScan(drifting().path);
  const MapResult m = buildGeometry(*scan, false, 1);
  EXPECT_FALSE(m.pose_refinement.enabled);
  EXPECT_EQ(m.pose_refinement.keyframes, 0);
  ASSERT_EQ(m.T_scan_camera.size(), scan->info().frame_count);
  for (std::size_t i = 0; i < m.T_scan_camera.size(); ++i)
    ASSERT_EQ(m.T_scan_camera[i].matrix(), scan->info().T_world_camera[i].matrix()) << i;
}

// A real scan whose frame `bad` fails to decode, as a damaged entry does.
class FailingFrame final : public scan::Scan {
 public:
  FailingFrame(std::unique_ptr<scan::Scan> inner, std::size_t bad) : inner_(std::move(inner)), bad_(bad) {}
  const scan::ScanInfo& info() const override { return inner_->info(); }
  scan::Frame frame(std::size_t n, const scan::FrameParts& parts) const override {
    if (n == bad_) {
      // Slow to fail, so that other workers reach the frames that wait for this keyframe.
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      throw Error(Code::corrupt_input, "frame " + std::to_string(n) + " is damaged");
    }
    return inner_->frame(n, parts);
  }
  std::vector<std::uint8_t> rgbJpeg(std::size_t n) const override { return inner_->rgbJpeg(n); }
  std::vector<std::uint8_t> iconJpeg() const override { return inner_->iconJpeg(); }
  std::vector<std::string> extraEntries() const override { return inner_->extraEntries(); }
  std::vector<std::uint8_t> readExtraEntry(const std::string& name) const override { return inner_->readExtraEntry(name); }
  std::size_t memoryBytes() const override { return inner_->memoryBytes(); }

 private:
  std::unique_ptr<scan::Scan> inner_;
  std::size_t bad_;
};

TEST(PoseRefine, AKeyframeThatFailsToDecodeEndsTheBuildWithItsError) {
  // Frame 110 is a keyframe (0.33 s apart at 30 fps: 0, 10, ..., 110) that the frames after it
  // wait for, and not one of the floor fit's frames (0, 12, 25, ...); the build must fail with
  // the frame's error, not hang.
  const FailingFrame failing(scan::openScan(drifting().path), 110);
  MapOptions o;
  o.refine_poses = true;
  for (std::size_t threads : {0u, 1u, 3u}) {
    ThreadPool pool(threads);
    try {
      buildMap(failing, o, kGeometry, nullptr, pool);
      ADD_FAILURE() << "a damaged frame was accepted (" << threads << " threads)";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::corrupt_input) << e.what();
      EXPECT_NE(std::string(e.what()).find("frame 110"), std::string::npos) << e.what();
    }
  }
}

TEST(PoseRefine, OptionsAreCheckedByName) {
  EXPECT_TRUE(MapOptions{}.refine_poses);
  EXPECT_FALSE(mapOptionsFromJson(R"({"refine_poses": false})").refine_poses);
  EXPECT_DOUBLE_EQ(mapOptionsFromJson(R"({"refine_interval_s": 1})").refine_interval_s, 1.0);
  for (const char* bad : {R"({"refine_poses": 1})", R"({"refine_interval_s": 0.01})", R"({"refine_interval_s": 11})"}) {
    try {
      mapOptionsFromJson(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("options.refine_"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace okrobot::mapping
