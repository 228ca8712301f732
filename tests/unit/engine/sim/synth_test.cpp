#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "engine/scan/scan.h"
#include "engine/sim/synth.h"

namespace okrobot::sim {
namespace {

std::filesystem::path tempPath(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("okrobot_sim_test_" + std::to_string(::getpid()) + "_" + name);
}

TEST(Synth, WritesAScanTheReaderAccepts) {
  SynthOptions o;
  o.seed = 1;
  o.frames = 12;
  o.threads = 2;
  const auto path = tempPath("a.r3d");
  const SynthResult r = synthesizeScan(o, path);
  EXPECT_EQ(r.frames, 12);
  EXPECT_GE(r.tasks, 10);
  ASSERT_TRUE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));

  const auto scan = scan::openScan(path);
  const scan::ScanInfo& info = scan->info();
  EXPECT_EQ(info.frame_count, 12u);
  EXPECT_EQ(info.rgb_width, 720);
  EXPECT_EQ(info.rgb_height, 960);
  EXPECT_EQ(info.depth_width, 192);
  EXPECT_EQ(info.depth_height, 256);
  EXPECT_TRUE(info.has_confidence);
  EXPECT_DOUBLE_EQ(info.fps, 30.0);
  // First pose is the world.
  EXPECT_TRUE(info.T_world_camera[0].linear().isApprox(Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix(), 1e-6))
      << "OpenCV view of an identity OpenGL pose";
  EXPECT_LT(info.T_world_camera[0].translation().norm(), 1e-9);

  const scan::Frame f = scan->frame(5);
  ASSERT_EQ(f.depth.size(), 192u * 256u);
  int valid = 0, high = 0;
  for (std::size_t i = 0; i < f.depth.size(); ++i) {
    valid += f.depth[i] > 0.1f && f.depth[i] < 6.0f;
    high += f.confidence[i] == 2;
  }
  EXPECT_GT(valid, 192 * 256 * 7 / 10);
  EXPECT_GT(high, 192 * 256 / 4);

  const auto extras = scan->extraEntries();
  for (const char* name : {"okrobot/scene.json", "okrobot/tasks.json", "okrobot/gt_grid.json",
                           "okrobot/true_poses.json", "okrobot/instances/5.ids"})
    EXPECT_TRUE(std::find(extras.begin(), extras.end(), name) != extras.end()) << name;
  // Ground-truth ids come through the reader (FrameParts), not as raw entry bytes.
  EXPECT_TRUE(f.instance_ids.empty()) << "ids are decoded only when asked for";
  scan::FrameParts ids_only;
  ids_only.rgb = ids_only.depth = ids_only.confidence = false;
  ids_only.instance_ids = true;
  const auto ids = scan->frame(5, ids_only).instance_ids;
  ASSERT_EQ(ids.size(), 192u * 256u);
  const RgbdImage image = scan::toRgbdImage(scan->frame(5, {true, true, true, true}));
  EXPECT_TRUE(image.consistent());
  EXPECT_EQ(image.instance_ids, ids);
  EXPECT_EQ(image.depthWidth(), 192);
  EXPECT_EQ(image.rgb_width, 720);
  EXPECT_DOUBLE_EQ(image.intrinsics.fx, f.K(0, 0));
  EXPECT_TRUE(image.T_world_camera.isApprox(f.T_world_camera));
  const auto scene = nlohmann::json::parse(scan->readExtraEntry("okrobot/scene.json"));
  std::set<int> known;
  for (const auto& o2 : scene["objects"]) known.insert(o2["id"].get<int>());
  int labelled = 0;
  for (const std::uint16_t id : ids) {
    if (id) {
      ++labelled;
      EXPECT_TRUE(known.count(id)) << id;
    }
  }
  EXPECT_GT(labelled, 192 * 256 * 9 / 10);
  const auto tasks = nlohmann::json::parse(scan->readExtraEntry("okrobot/tasks.json"));
  EXPECT_GE(tasks["tasks"].size(), 10u);
  std::filesystem::remove(path);
}

TEST(Synth, SameSeedSameBytes) {
  SynthOptions o;
  o.seed = 3;
  o.frames = 4;
  o.rooms = 2;
  const auto a = tempPath("b1.r3d"), b = tempPath("b2.r3d");
  synthesizeScan(o, a);
  o.threads = 1;
  synthesizeScan(o, b);
  const auto sa = scan::openScan(a), sb = scan::openScan(b);
  for (std::size_t n = 0; n < 4; ++n) {
    EXPECT_EQ(sa->rgbJpeg(n), sb->rgbJpeg(n));
    EXPECT_EQ(sa->frame(n).depth, sb->frame(n).depth);
    EXPECT_TRUE(sa->info().T_world_camera[n].isApprox(sb->info().T_world_camera[n], 1e-12));
  }
  EXPECT_EQ(sa->readExtraEntry("okrobot/scene.json"), sb->readExtraEntry("okrobot/scene.json"));
  std::filesystem::remove(a);
  std::filesystem::remove(b);
}

TEST(Synth, CancelLeavesNoFile) {
  SynthOptions o;
  o.frames = 200;
  Progress p;
  p.report = [&](double fraction, const std::string&) {
    if (fraction > 0.05) p.stop.requestStop();
  };
  const auto path = tempPath("c.r3d");
  EXPECT_ANY_THROW(synthesizeScan(o, path, p));
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));
}

}  // namespace
}  // namespace okrobot::sim
