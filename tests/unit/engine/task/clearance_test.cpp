// Clearance lines through the map's voxels: a bookcase's side panel between the base and the book
// blocks the arm and the camera; the open front does not.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/task/clearance.h"

namespace okrobot::task {
namespace {

/// A map with a vertical panel x = panel_x (y in 0..1, z in 0..1.2) and a book at (2, 0.5, 0.6).
mapping::VoxelMap shelfMap(bool with_panel) {
  mapping::VoxelMap map;
  map.voxel_size = 0.05;
  const auto add = [&](double x, double y, double z) {
    mapping::Voxel v;
    v.position = Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    v.points = 3;
    map.voxels.push_back(v);
  };
  if (with_panel)
    for (double y = 0.025; y < 1.0; y += 0.05)
      for (double z = 0.025; z < 1.2; z += 0.05) add(1.725, y, z);
  for (double x = 1.975; x <= 2.03; x += 0.05)
    for (double y = 0.475; y <= 0.53; y += 0.05)
      for (double z = 0.575; z <= 0.68; z += 0.05) add(x, y, z);
  return map;
}

const Eigen::AlignedBox3d kBook(Eigen::Vector3d(1.95, 0.45, 0.55), Eigen::Vector3d(2.05, 0.55, 0.7));

/// A base pose 0.7 m from the book along `bearing`, its arm (-y) pointing at the book.
Pose2D facing(double bearing) {
  const double d = 0.7;
  Pose2D pose;
  pose.x = 2.0 + d * std::cos(bearing);
  pose.y = 0.5 + d * std::sin(bearing);
  pose.yaw = bearing + M_PI / 2 - M_PI;  // -y of the base towards the book
  return pose;
}

TEST(Clearance, OccupiedVoxelsAreFoundByTheirKey) {
  const VoxelOccupancy occupancy(shelfMap(true));
  EXPECT_TRUE(occupancy.occupied({1.73, 0.51, 0.61}));
  EXPECT_TRUE(occupancy.occupied({2.01, 0.49, 0.6}));
  EXPECT_FALSE(occupancy.occupied({1.5, 0.5, 0.6}));
  EXPECT_FALSE(occupancy.occupied({-1.73, -0.51, 0.61})) << "negative coordinates have their own keys";
}

TEST(Clearance, ThePanelBlocksTheArmAndTheCameraFromTheSideButNotFromTheFront) {
  const VoxelOccupancy occupancy(shelfMap(true));
  // From -x the panel at x = 1.725 lies between the base and the book.
  const ReachView side = reachView(occupancy, facing(M_PI), kBook);
  EXPECT_GE(side.arm_blocked, 1);
  EXPECT_GE(side.camera_blocked, 1);
  EXPECT_FALSE(side.clear());
  // From +y (the shelf's open front) nothing is in the way.
  const ReachView front = reachView(occupancy, facing(M_PI / 2), kBook);
  EXPECT_EQ(front.arm_blocked, 0);
  EXPECT_EQ(front.camera_blocked, 0);
  EXPECT_TRUE(front.clear());
}

TEST(Clearance, WithoutThePanelTheSideIsClearAndTheBookItselfNeverCounts) {
  const VoxelOccupancy occupancy(shelfMap(false));
  const ReachView side = reachView(occupancy, facing(M_PI), kBook);
  EXPECT_EQ(side.arm_blocked, 0);
  EXPECT_EQ(side.camera_blocked, 0);
  const Eigen::AlignedBox3d nothing(Eigen::Vector3d(9, 9, 9), Eigen::Vector3d(9.1, 9.1, 9.1));
  EXPECT_GT(occupancy.blockedAlong({1.5, 0.5, 0.6}, {2.3, 0.5, 0.6}, nothing), 0) << "the book counts when not ignored";
}

}  // namespace
}  // namespace okrobot::task
