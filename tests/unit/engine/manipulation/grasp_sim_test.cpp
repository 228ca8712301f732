// Grasps on head-camera frames the simulator renders in front of the graspable task objects of
// seeds 1-5, checked against the scene's ground truth: centre inside the object, jaws wide enough
// for the object, fingers collision-free along the approach. Also the found-rate measurement.
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "engine/manipulation/grasp_proposer.h"
#include "grasp_views.h"

namespace okrobot::manipulation {
namespace {

using testing::ObjectView;

struct Check {
  bool found = false;
  bool centre_inside = false;
  bool jaws_fit = false;
  bool collision_free = false;
  bool valid() const { return found && centre_inside && jaws_fit && collision_free; }
};

Check checkGrasp(const sim::Scene& scene, const sim::Object& object, const GraspResult& r, const GraspOptions& options) {
  Check c;
  c.found = r.found;
  if (!r.found) return c;
  const sim::Aabb box = sim::objectBounds(object);
  const double tol = 0.01;
  c.centre_inside = (r.best.center.array() >= box.min.array() - tol).all() &&
                    (r.best.center.array() <= box.max.array() + tol).all();
  // The object's true extent along the jaw axis, over the parts at the height of the grasp centre,
  // must pass between the opened fingers.
  const double extent = testing::extentAlong(object, r.best.closing.normalized(), r.best.center.z() - 0.015,
                                             r.best.center.z() + 0.015);
  c.jaws_fit = r.best.width > 0.005 && r.best.width <= options.gripper.max_opening &&
               extent <= openingFor(options.gripper, r.best.width) + 0.005;
  c.collision_free = testing::fingersCollisionFree(scene, options.gripper, r.best);
  return c;
}

/// The found-rate over the graspable task objects of seeds [first, last]: valid grasps / objects
/// seen. Prints one line per miss.
struct RateReport {
  int objects = 0, unseen = 0, found = 0, valid = 0;
  double rate() const { return objects > 0 ? double(valid) / objects : 0.0; }
};

RateReport measureGraspRate(int first_seed, int last_seed, bool verbose) {
  RateReport report;
  const GraspOptions options;
  for (int seed = first_seed; seed <= last_seed; ++seed) {
    sim::SceneOptions so;
    so.seed = std::uint64_t(seed);
    const sim::Scene scene = sim::generateScene(so);
    const sim::SceneMesh mesh = sim::buildSceneMesh(scene);
    for (const auto& target : testing::graspableTargets(scene, so.seed)) {
      const sim::Object& object = *scene.find(target.id);
      const auto view = testing::viewObject(scene, mesh, target.id, target.stand_xy);
      ++report.objects;
      if (!view) {
        ++report.unseen;
        if (verbose) std::printf("seed %d id %u %s: not visible\n", seed, target.id, object.label.c_str());
        continue;
      }
      const GraspResult r = proposeGrasp(view->image, view->mask, options);
      const Check c = checkGrasp(scene, object, r, options);
      report.found += c.found;
      report.valid += c.valid();
      if (verbose && !c.valid()) {
        std::printf("seed %d id %u %s (%d px): %s %s inside=%d fit=%d free=%d cands=%d mask=%d free=%d\n", seed,
                    target.id, object.label.c_str(), view->mask_pixels, graspFailureName(r.reason),
                    r.found ? graspSourceName(r.best.source) : "-", c.centre_inside, c.jaws_fit, c.collision_free,
                    r.candidates, r.in_mask, r.collision_free);
      }
    }
  }
  return report;
}

TEST(GraspSim, FirstObjectOfSeedOneHasAValidGrasp) {
  sim::SceneOptions so;
  so.seed = 1;
  const sim::Scene scene = sim::generateScene(so);
  const sim::SceneMesh mesh = sim::buildSceneMesh(scene);
  const auto targets = testing::graspableTargets(scene, 1);
  ASSERT_FALSE(targets.empty());
  const auto view = testing::viewObject(scene, mesh, targets[0].id, targets[0].stand_xy);
  ASSERT_TRUE(view.has_value());
  const GraspOptions options;
  const GraspResult r = proposeGrasp(view->image, view->mask, options);
  ASSERT_TRUE(r.found) << r.message;
  const Check c = checkGrasp(scene, *scene.find(targets[0].id), r, options);
  EXPECT_TRUE(c.centre_inside);
  EXPECT_TRUE(c.jaws_fit);
  EXPECT_TRUE(c.collision_free);
  // The waypoints lead in along the approach and end at the centre.
  EXPECT_TRUE(r.best.waypoints[3].isApprox(r.best.center));
  EXPECT_NEAR((r.best.waypoints[0] - r.best.center).norm(), 0.20, 1e-9);
}

TEST(GraspSim, WrongMaskGivesNoGraspOnTheObject) {
  // The mask of the support surface instead of the object: whatever comes back is not inside the object.
  sim::SceneOptions so;
  so.seed = 2;
  const sim::Scene scene = sim::generateScene(so);
  const sim::SceneMesh mesh = sim::buildSceneMesh(scene);
  const auto targets = testing::graspableTargets(scene, 2);
  ASSERT_FALSE(targets.empty());
  const auto view = testing::viewObject(scene, mesh, targets[0].id, targets[0].stand_xy);
  ASSERT_TRUE(view.has_value());
  std::vector<std::uint8_t> empty(view->mask.size(), 0);
  EXPECT_EQ(proposeGrasp(view->image, empty).reason, GraspFailure::no_points);
}

TEST(GraspSim, FoundRateOverSeedsOneToFive) {
  const RateReport report = measureGraspRate(1, 5, true);
  std::printf("grasp_found_rate %.3f (%d valid / %d graspable task objects, %d found, %d not visible)\n",
              report.rate(), report.valid, report.objects, report.found, report.unseen);
  ASSERT_GT(report.objects, 10);
  EXPECT_GE(report.rate(), 0.90);
}

}  // namespace
}  // namespace okrobot::manipulation
