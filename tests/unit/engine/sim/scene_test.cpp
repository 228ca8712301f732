#include <gtest/gtest.h>

#include <set>

#include "engine/core/error.h"
#include "engine/sim/scene.h"
#include "engine/sim/scene_generator.h"

namespace okrobot::sim {
namespace {

Scene seedScene(std::uint64_t seed, int rooms = 3) {
  SceneOptions o;
  o.seed = seed;
  o.rooms = rooms;
  return generateScene(o);
}

TEST(SceneGenerator, SameSeedSameHome) {
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  EXPECT_EQ(sceneToJson(seedScene(1), I), sceneToJson(seedScene(1), I));
  EXPECT_NE(sceneToJson(seedScene(1), I), sceneToJson(seedScene(2), I));
}

TEST(SceneGenerator, IdsUniqueAndEveryKindPresent) {
  for (std::uint64_t seed : {1, 2, 3, 7}) {
    const Scene s = seedScene(seed);
    std::set<std::uint16_t> ids;
    int graspable = 0, receptacle = 0, furniture = 0;
    for (const auto& o : s.objects) {
      EXPECT_NE(o.id, kNoInstance);
      EXPECT_TRUE(ids.insert(o.id).second) << "duplicate id " << o.id;
      EXPECT_FALSE(o.label.empty());
      EXPECT_FALSE(o.parts.empty()) << o.label;
      graspable += o.kind == ObjectKind::graspable;
      receptacle += o.kind == ObjectKind::receptacle;
      furniture += o.kind == ObjectKind::furniture;
    }
    EXPECT_GE(graspable, 8) << "seed " << seed;
    EXPECT_GE(receptacle, 3) << "seed " << seed;
    EXPECT_GE(furniture, 6) << "seed " << seed;
    EXPECT_EQ(s.rooms.size(), 3u);
    EXPECT_GE(s.doors.size(), 2u);
  }
}

TEST(SceneGenerator, TwoMugsOfDifferentColours) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    std::set<std::string> colours;
    for (const auto& o : seedScene(seed).objects)
      if (o.label == "mug") colours.insert(o.color_name);
    EXPECT_GE(colours.size(), 2u) << "seed " << seed;
  }
}

TEST(SceneGenerator, SmallThingsRestOnTheirSupport) {
  const Scene s = seedScene(1);
  for (const auto& o : s.objects) {
    if (o.kind != ObjectKind::graspable && o.kind != ObjectKind::receptacle) continue;
    const Eigen::Vector3d base = o.T_world_object.translation();
    const auto hit = surfaceBelow(s, base + Eigen::Vector3d(0, 0, 0.005), o.id);
    ASSERT_TRUE(hit) << o.label;
    EXPECT_NEAR(hit->z, base.z(), 0.006) << o.label << " " << o.id;
  }
}

TEST(SceneGenerator, RejectsBadRoomCount) {
  SceneOptions o;
  o.rooms = 0;
  EXPECT_THROW(generateScene(o), Error);
  o.rooms = 7;
  EXPECT_THROW(generateScene(o), Error);
  for (int k = 1; k <= 6; ++k) {
    o.rooms = k;
    EXPECT_EQ(generateScene(o).rooms.size(), static_cast<std::size_t>(k));
  }
}

// A hand-built scene: one 4 x 3 m room with a 1 x 1 x 0.5 box at (2, 1.5).
Scene boxRoom() {
  Scene s;
  Room r;
  r.name = "room";
  r.min = {0, 0};
  r.max = {4, 3};
  s.rooms.push_back(r);
  Object floor;
  floor.id = 1;
  floor.label = "floor";
  floor.kind = ObjectKind::structure;
  floor.T_world_object = yawPose({2, 1.5, -0.05}, 0);
  Part fp;
  fp.center = {0, 0, 0.025};
  fp.size = {4.1, 3.1, 0.05};
  floor.parts.push_back(fp);
  s.objects.push_back(floor);
  Object box;
  box.id = 2;
  box.label = "box";
  box.T_world_object = yawPose({2, 1.5, 0}, 0);
  Part bp;
  bp.center = {0, 0, 0.25};
  bp.size = {1, 1, 0.5};
  box.parts.push_back(bp);
  s.objects.push_back(box);
  Object bowl;
  bowl.id = 3;
  bowl.label = "bowl";
  bowl.T_world_object = yawPose({2, 1.5, 0.5}, 0);
  Part tp;
  tp.shape = Shape::tube;
  tp.center = {0, 0, 0.05};
  tp.size = {0.2, 0.2, 0.1};
  tp.wall = 0.01;
  bowl.parts.push_back(tp);
  s.objects.push_back(bowl);
  return s;
}

TEST(SceneQueries, DiscFree) {
  const Scene s = boxRoom();
  EXPECT_TRUE(isDiscFree(s, {0.5, 0.5}, 0.3));
  EXPECT_FALSE(isDiscFree(s, {2.0, 1.5}, 0.1));   // on the box
  EXPECT_FALSE(isDiscFree(s, {1.3, 1.5}, 0.25));  // 0.2 m from its side
  EXPECT_TRUE(isDiscFree(s, {1.3, 1.5}, 0.15));
  EXPECT_FALSE(isDiscFree(s, {5.0, 1.5}, 0.1));   // outside the room
  FreeSpaceQuery q;
  q.ignore_id = 2;
  q.z_min = 0.6;
  EXPECT_TRUE(isDiscFree(s, {1.5, 1.0}, 0.1, q));
}

TEST(SceneQueries, SurfaceBelow) {
  const Scene s = boxRoom();
  auto hit = surfaceBelow(s, {0.5, 0.5, 1.0});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->z, 0.0, 1e-9);
  EXPECT_EQ(hit->id, 1);
  hit = surfaceBelow(s, {1.7, 1.2, 1.0});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->z, 0.5, 1e-9);
  EXPECT_EQ(hit->id, 2);
  hit = surfaceBelow(s, {2.0, 1.5, 1.0});  // inside the bowl: its inner bottom
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->id, 3);
  EXPECT_TRUE(hit->inside);
  EXPECT_NEAR(hit->z, 0.51, 1e-9);
  EXPECT_FALSE(surfaceBelow(s, {9, 9, 1}));
  EXPECT_TRUE(pointInSolid(s, {2.0, 1.5, 0.25}));
  EXPECT_FALSE(pointInSolid(s, {2.0, 1.5, 0.55}));  // hollow of the bowl
  EXPECT_TRUE(pointInSolid(s, {2.095, 1.5, 0.55}));  // its wall
  const auto ids = objectsOverlapping(s, Aabb{{1.9, 1.4, 0.4}, {2.1, 1.6, 0.6}});
  EXPECT_EQ(ids, (std::vector<std::uint16_t>{2, 3}));
}

}  // namespace
}  // namespace okrobot::sim
