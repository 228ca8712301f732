#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "engine/sim/scene_generator.h"
#include "engine/sim/tasks.h"

namespace okrobot::sim {
namespace {

Scene seedScene(std::uint64_t seed) {
  SceneOptions o;
  o.seed = seed;
  return generateScene(o);
}

TEST(Tasks, SeedOneHasTenFeasibleTasksOfEveryKind) {
  const Scene s = seedScene(1);
  const auto tasks = generateTasks(s);
  EXPECT_GE(tasks.size(), 10u);
  std::set<QueryKind> kinds;
  for (const auto& t : tasks) kinds.insert(t.pick.kind);
  EXPECT_TRUE(kinds.count(QueryKind::ambiguous));
  EXPECT_TRUE(kinds.count(QueryKind::on) || kinds.count(QueryKind::near));
}

TEST(Tasks, EveryTaskIsPhysicallyPossible) {
  for (std::uint64_t seed : {1, 2, 3, 5, 8}) {
    const Scene s = seedScene(seed);
    const TaskOptions opt;
    const auto tasks = generateTasks(s, opt);
    EXPECT_GE(tasks.size(), 5u) << "seed " << seed;
    for (const auto& t : tasks) {
      const Object* pick = s.find(t.pick_id);
      const Object* place = s.find(t.place_id);
      ASSERT_TRUE(pick && place);
      EXPECT_EQ(pick->kind, ObjectKind::graspable);
      EXPECT_NE(place->id, pick->support_id) << "the place is not where it already is";
      // The intended objects are among what the queries mean.
      EXPECT_TRUE(std::count(t.pick.matches.begin(), t.pick.matches.end(), t.pick_id)) << t.pick.text;
      EXPECT_TRUE(std::count(t.place.matches.begin(), t.place.matches.end(), t.place_id)) << t.place.text;
      if (t.pick.kind == QueryKind::ambiguous) {
        EXPECT_GE(t.pick.matches.size(), 2u) << t.pick.text;
      }
      for (std::uint16_t id : t.pick.matches) EXPECT_EQ(s.find(id)->label, pick->label);
      // Standing spots: free floor for the robot base, within arm reach of the target.
      for (const auto& [xy, obj] : {std::pair{t.pick_stand_xy, pick}, std::pair{t.place_stand_xy, place}}) {
        FreeSpaceQuery q;
        q.z_max = 1.5;
        EXPECT_TRUE(isDiscFree(s, xy, opt.robot_radius - 0.03, q)) << obj->label << " stand " << xy.transpose();
        const double d = (obj->T_world_object.translation().head<2>() - xy).norm();
        EXPECT_LE(d, opt.max_reach + 1e-9);
        EXPECT_GE(d, opt.min_reach - 1e-9);
      }
      EXPECT_LE(pick->T_world_object.translation().z(), opt.max_height);
      // The receptacle's surface is bigger than the object.
      const Aabb ob = objectBounds(*pick);
      const double small = std::min(ob.max.x() - ob.min.x(), ob.max.y() - ob.min.y());
      bool fits = false;
      for (const auto& surf : place->surfaces) fits |= std::min(surf.size.x(), surf.size.y()) > std::min(small, 0.11);
      EXPECT_TRUE(fits) << pick->label << " into " << place->label;
    }
  }
}

TEST(Tasks, DeterministicAndSerialisable) {
  const Scene s = seedScene(3);
  EXPECT_EQ(tasksToJson(s, generateTasks(s)), tasksToJson(s, generateTasks(s)));
  EXPECT_NE(tasksToJson(s, generateTasks(s)).find("\"ambiguous\""), std::string::npos);
}

}  // namespace
}  // namespace okrobot::sim
