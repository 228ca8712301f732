// The grasp router: IK of a grasp's waypoints (the joints put the grasp centre where the grasp
// says), the route's refusal when something stands in the approach, the choice of the first ranked
// grasp whose route is clear, IK's reason for a grasp out of reach, the base's sweep, a top-down
// grasp leant or tipped to reach with the honest shortfall where it cannot, the obstacle points'
// map voxels the camera sees through, and the drop's IK (the wrist as picked, the object's centre
// over the point).
#include "engine/task/grasp_route.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace okrobot::task {
namespace {

const model::StretchModel& stretch() {
  static const model::StretchModel m = model::StretchModel::load(std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf");
  return m;
}

const model::JointValues kStowed{{"joint_lift", 0.5}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 3.0},
                                 {"joint_wrist_pitch", 0.0}, {"joint_wrist_roll", 0.0}};

// A side grasp where the level gripper is with the arm out 0.3 m at lift 0.8, approached along
// the arm (-y of the base, the base at the world's origin), jaws along x.
manipulation::Grasp sideGrasp(double shift_x = 0) {
  const model::JointValues q{{"joint_lift", 0.8}, {"joint_arm", 0.3}, {"joint_wrist_yaw", 0.0},
                             {"joint_wrist_pitch", 0.0}, {"joint_wrist_roll", 0.0}};
  manipulation::Grasp g;
  g.center = stretch().linkPose("link_grasp_center", q).translation() + Eigen::Vector3d(shift_x, 0, 0);
  g.approach = -Eigen::Vector3d::UnitY();
  g.closing = Eigen::Vector3d::UnitX();
  g.width = 0.05;
  g.score = 0.9;
  manipulation::finishGrasp(g);
  return g;
}

// A 10 x 10 cm sheet of points across the approach, `back` metres before the grasp centre.
std::vector<Eigen::Vector3d> sheetAcross(const manipulation::Grasp& g, double back) {
  std::vector<Eigen::Vector3d> points;
  const Eigen::Vector3d c = g.center - back * g.approach;
  for (double dx = -0.05; dx <= 0.05; dx += 0.01)
    for (double dz = -0.05; dz <= 0.05; dz += 0.01) points.push_back(c + Eigen::Vector3d(dx, 0, dz));
  return points;
}

TEST(GraspRoute, TheWaypointsJointsPutTheGraspCentreOnTheApproach) {
  const GraspRouter router(stretch());
  const manipulation::Grasp g = sideGrasp();
  const auto solved = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved) << router.lastIkFailure();
  const GraspPlan& plan = solved->plan;
  ASSERT_EQ(plan.waypoints.size(), 4u);
  EXPECT_TRUE(plan.slide.empty());  // along the arm: the base holds still
  // The base's line-up, then each waypoint's joints: the grasp centre where the grasp says.
  Eigen::Isometry3d T_world_moved = Eigen::Isometry3d::Identity();
  T_world_moved.translate(Eigen::Vector3d(plan.base_translation, 0, 0));
  T_world_moved.rotate(Eigen::AngleAxisd(plan.base_rotation, Eigen::Vector3d::UnitZ()));
  for (std::size_t k = 0; k < 4; ++k) {
    const Eigen::Vector3d at = T_world_moved * stretch().linkPose("link_grasp_center", plan.waypoints[k]).translation();
    EXPECT_LT((at - g.waypoints[k]).norm(), 0.01) << "waypoint " << k;
  }
  // The arm's extension grows along the approach; the gripper opens for 5 cm and the clearance, not wide.
  EXPECT_LT(plan.waypoints.front().at("joint_arm"), plan.waypoints.back().at("joint_arm") - 0.15);
  EXPECT_LT(plan.aperture, kGripperOpen);
  EXPECT_GE(fingerGap(stretch(), plan.aperture), 0.05 + 2 * 0.025 - 1e-3);
}

TEST(GraspRoute, ASheetAcrossTheApproachRefusesTheRouteNamingTheMove) {
  const GraspRouter router(stretch());
  const manipulation::Grasp g = sideGrasp();
  auto solved = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved);
  GraspPlan clear_plan = solved->plan;
  EXPECT_EQ(router.route(clear_plan, {Eigen::Vector3d(3, 3, 0.5)}, Eigen::Isometry3d::Identity(), kStowed, StopToken()), "");
  ASSERT_EQ(clear_plan.to_pre.size(), 3u);
  EXPECT_EQ(clear_plan.to_pre.front().what, "raise the lift");
  // Between the pre-grasp (0.20 m back) and the object: the moves to the pre-grasp pass, the approach does not.
  GraspPlan blocked_plan = solved->plan;
  const std::string why =
      router.route(blocked_plan, sheetAcross(g, 0.10), Eigen::Isometry3d::Identity(), kStowed, StopToken());
  EXPECT_EQ(why.rfind("approach the object: ", 0), 0u) << why;
}

TEST(GraspRoute, TheFirstRankedGraspWithAClearRouteIsChosen) {
  const GraspRouter router(stretch());
  const manipulation::Grasp blocked = sideGrasp(0.0), free = sideGrasp(0.25);
  const std::vector<Eigen::Vector3d> points = sheetAcross(blocked, 0.10);
  const ChosenGrasp both = router.choose({blocked, free}, 0, points, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  ASSERT_TRUE(both.chosen) << both.blocked;
  EXPECT_LT((both.chosen->grasp.center - free.center).norm(), 1e-9);
  EXPECT_NE(both.blocked.find("approach the object"), std::string::npos) << both.blocked;
  const ChosenGrasp none = router.choose({blocked}, 0, points, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  EXPECT_FALSE(none.chosen);
  EXPECT_FALSE(none.blocked.empty());
  // Starting past the blocked one (a second attempt starts at the second best).
  const ChosenGrasp second = router.choose({blocked, free}, 1, points, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  ASSERT_TRUE(second.chosen);
  EXPECT_TRUE(second.blocked.empty());
}

TEST(GraspRoute, AGraspReachedDirectlyComesBeforeABetterOneWhoseWayMustBePlannedRound) {
  // A post where the gripper swings out as the wrist unfolds (lift 0.5 to 0.8 m): both orders of
  // the best grasp's moves meet it, and OMPL plans round it. A second grasp 0.3 m along the
  // base's x (away from the post; the base lines up to it) goes straight out, and is chosen.
  const GraspRouter router(stretch());
  model::JointValues sideways = kStowed;
  sideways["joint_wrist_yaw"] = 1.5;
  const Eigen::Vector3d swing = stretch().linkPose("link_grasp_center", sideways).translation();
  std::vector<Eigen::Vector3d> post;
  for (double z = 0.40; z <= 1.0; z += 0.01) post.push_back(Eigen::Vector3d(swing.x(), swing.y(), z));
  const manipulation::Grasp best = sideGrasp(0.0), other = sideGrasp(swing.x() > 0 ? -0.3 : 0.3);
  const auto solved = router.solve(best, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved);
  GraspPlan plan = solved->plan;
  EXPECT_NE(router.route(plan, post, Eigen::Isometry3d::Identity(), kStowed, StopToken(), false), "");
  ASSERT_EQ(router.route(plan, post, Eigen::Isometry3d::Identity(), kStowed, StopToken()), "");
  ASSERT_FALSE(plan.planned.empty()) << "the post should block the moves in turn";
  const ChosenGrasp alone = router.choose({best}, 0, post, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  ASSERT_TRUE(alone.chosen) << alone.blocked;
  EXPECT_FALSE(alone.chosen->plan.planned.empty());
  const ChosenGrasp both = router.choose({best, other}, 0, post, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  ASSERT_TRUE(both.chosen) << both.blocked;
  EXPECT_LT((both.chosen->grasp.center - other.center).norm(), 1e-9);
  EXPECT_TRUE(both.chosen->plan.planned.empty());
  EXPECT_NE(both.blocked.find("unfold the wrist"), std::string::npos) << both.blocked;  // why the best was passed over
}

TEST(GraspRoute, AFingerMeetingSomethingBesideTheObjectOpensOnlyJustWiderThanIt) {
  // A post beside the object (a bowl's rim round an apple), 2 cm before the grasp centre, moved
  // out from the object in 5 mm steps: where the fingers opened for 2.5 cm each side meet it, the
  // jaws open for 1 cm each side instead, and the route is clear.
  const GraspRouter router(stretch());
  const manipulation::Grasp g = sideGrasp();
  const auto solved = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved);
  const double wide = solved->plan.aperture;
  bool narrowed = false;
  for (double out = 0.035; out <= 0.09 && !narrowed; out += 0.005) {
    std::vector<Eigen::Vector3d> post;
    for (double dz = -0.03; dz <= 0.03; dz += 0.005) post.push_back(g.center - 0.02 * g.approach + Eigen::Vector3d(out, 0, dz));
    GraspPlan plan = solved->plan;
    const std::string why = router.route(plan, post, Eigen::Isometry3d::Identity(), kStowed, StopToken());
    if (why.rfind("approach the object: link_gripper_finger", 0) != 0) continue;
    const ChosenGrasp c = router.choose({g}, 0, post, Eigen::Isometry3d::Identity(), kStowed, StopToken());
    if (!c.chosen) continue;  // the narrower fingers meet it too
    narrowed = true;
    EXPECT_LT(c.chosen->plan.aperture, wide) << out;
    EXPECT_GE(fingerGap(stretch(), c.chosen->plan.aperture), g.width + 2 * 0.01 - 1e-3);
    EXPECT_LT(fingerGap(stretch(), c.chosen->plan.aperture), g.width + 2 * 0.025 - 1e-3);
    // Without the narrower room it stays refused.
    GraspRouteOptions o;
    o.narrow_clearance_m = o.finger_clearance_m;
    EXPECT_FALSE(GraspRouter(stretch(), o).choose({g}, 0, post, Eigen::Isometry3d::Identity(), kStowed, StopToken()).chosen);
  }
  EXPECT_TRUE(narrowed) << "no post position that only the wider opening meets";
}

TEST(GraspRoute, APreGraspThatMeetsSomethingStandsNearerAlongTheSameApproach) {
  // A post beside where the fingers are at the 0.20 m pre-grasp (a shelf's board edge, a TV
  // screen's corner over the stand), moved out from the approach line in 5 mm steps: where it
  // refuses the pre-grasp itself (no way round can end there), the same grasp's pre-grasp stands
  // nearer (0.12, then 0.10 m back) and the route is clear.
  const GraspRouter router(stretch());
  const manipulation::Grasp g = sideGrasp();
  const auto solved = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved);
  ASSERT_NEAR(solved->plan.standoff, 0.20, 1e-9);
  bool nearer = false;
  for (double out = 0.03; out <= 0.15 && !nearer; out += 0.005) {
    std::vector<Eigen::Vector3d> post;
    for (double dz = -0.02; dz <= 0.02; dz += 0.005)
      post.push_back(g.center - 0.20 * g.approach + out * g.closing + Eigen::Vector3d(0, 0, dz));
    GraspPlan plan = solved->plan;
    const std::string why = router.route(plan, post, Eigen::Isometry3d::Identity(), kStowed, StopToken());
    if (why.empty() || !plan.pre_grasp_blocked) continue;
    const ChosenGrasp c = router.choose({g}, 0, post, Eigen::Isometry3d::Identity(), kStowed, StopToken());
    // The nearer pre-grasps meet it too (the grasp tilted down may pass it instead).
    if (!c.chosen || (c.chosen->grasp.approach - g.approach).norm() > 1e-9) continue;
    nearer = true;
    EXPECT_LT(c.chosen->plan.standoff, 0.20 - 1e-9) << out;
    EXPECT_GT(c.chosen->plan.standoff, 0.08) << "behind the approach's first waypoint";
    EXPECT_LT((c.chosen->grasp.center - g.center).norm(), 1e-9);  // the same grasp
    // Its pre-grasp's joints put the grasp centre that far back along the approach.
    const GraspPlan& p = c.chosen->plan;
    Eigen::Isometry3d T_world_moved = Eigen::Isometry3d::Identity();
    T_world_moved.translate(Eigen::Vector3d(p.base_translation, 0, 0));
    T_world_moved.rotate(Eigen::AngleAxisd(p.base_rotation, Eigen::Vector3d::UnitZ()));
    const Eigen::Vector3d pre = T_world_moved * stretch().linkPose("link_grasp_center", p.waypoints.front()).translation();
    EXPECT_LT((pre - (g.center - p.standoff * g.approach)).norm(), 0.01);
  }
  EXPECT_TRUE(nearer) << "no post position that only the 0.20 m pre-grasp meets";
}

TEST(GraspRoute, ABoardJustUnderALevelApproachIsPassedOverTiltedDown) {
  const GraspRouter router(stretch());
  const manipulation::Grasp g = sideGrasp();
  // A board `below` under the grasp centre, from 5 cm past it back to 40 cm before it, 30 cm wide
  // (at 3.5 cm the level gripper meets it with the checks' margins; from 5 cm it passes).
  const auto board = [&](double below) {
    std::vector<Eigen::Vector3d> points;
    for (double back = -0.05; back <= 0.40; back += 0.01)
      for (double side = -0.15; side <= 0.15; side += 0.01)
        points.push_back(g.center - back * g.approach + side * g.closing - Eigen::Vector3d(0, 0, below));
    return points;
  };
  const std::vector<Eigen::Vector3d> points = board(0.035);
  auto level = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(level);
  const std::string why = router.route(level->plan, points, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  EXPECT_FALSE(why.empty()) << "the level approach should meet the board";
  const ChosenGrasp chosen = router.choose({g}, 0, points, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  ASSERT_TRUE(chosen.chosen) << chosen.blocked;
  EXPECT_LT(chosen.chosen->grasp.approach.z(), -0.2);  // tilted down
  EXPECT_LT((chosen.chosen->grasp.center - g.center).norm(), 1e-9);  // the same contact points
}

TEST(GraspRoute, AGraspOutOfReachHasNoPlanAndIkSaysWhy) {
  const GraspRouter router(stretch());
  manipulation::Grasp far = sideGrasp();
  far.center += Eigen::Vector3d(0, -1.5, 0);
  manipulation::finishGrasp(far);
  EXPECT_FALSE(router.solve(far, Eigen::Isometry3d::Identity()));
  EXPECT_EQ(router.lastIkFailure().rfind("pre-grasp: ", 0), 0u) << router.lastIkFailure();
  const ChosenGrasp none = router.choose({far}, 0, {}, Eigen::Isometry3d::Identity(), kStowed, StopToken());
  EXPECT_FALSE(none.chosen);
  EXPECT_TRUE(none.blocked.empty());  // nothing reachable, so no route was refused
}

TEST(GraspRoute, TheBaseSweepMeetsWhatIsBehindItOnlyWhenItBacksUp) {
  const GraspRouter router(stretch());
  // The base box (URDF: 0.34 m long, centred 0.11 m behind base_link) ends near x = -0.28.
  const std::vector<Eigen::Vector3d> behind = {Eigen::Vector3d(-0.33, 0.0, 0.1)};
  EXPECT_FALSE(router.baseSweepHits(behind, Eigen::Isometry3d::Identity(), 0.0, 0.2));
  const auto hit = router.baseSweepHits(behind, Eigen::Isometry3d::Identity(), -0.1, 0.0);
  ASSERT_TRUE(hit);
  EXPECT_EQ(*hit, behind.front());
  // Under the box where it stands: the robot itself (or noise), never a hit.
  EXPECT_FALSE(router.baseSweepHits({Eigen::Vector3d(-0.1, 0.0, 0.1)}, Eigen::Isometry3d::Identity(), -0.1, 0.1));
  // 3 cm beyond where the box's back gets to (-0.29 - 0.1): within the leading side's 5 cm margin
  // (a table leg's voxels 4 mm beyond the sweep, seed 8); 7 cm beyond it is not.
  EXPECT_TRUE(router.baseSweepHits({Eigen::Vector3d(-0.42, 0.05, 0.1)}, Eigen::Isometry3d::Identity(), -0.1, 0.0));
  EXPECT_FALSE(router.baseSweepHits({Eigen::Vector3d(-0.46, 0.05, 0.1)}, Eigen::Isometry3d::Identity(), -0.1, 0.0));
}

TEST(GraspRoute, TheLineUpChecksTheArmItCarriesNotOnlyTheBase) {
  // The side grasp's plan with a 0.2 m line-up forwards, the arm carried in at lift 0.8; a point
  // 12 cm ahead of the left finger, at its height: out of the base's box and disc (it is 0.8 m up
  // and beside the base), in the finger's way as the base drives.
  const GraspRouter router(stretch());
  const auto solved = router.solve(sideGrasp(), Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved);
  model::JointValues carried = kStowed;
  carried["joint_lift"] = 0.8;
  model::JointValues open = carried;
  open["gripper_aperture"] = solved->plan.aperture;
  const Eigen::Vector3d finger = stretch().linkPose("link_gripper_finger_left", open).translation();
  const std::vector<Eigen::Vector3d> ahead = {finger + Eigen::Vector3d(0.12, 0, 0)};
  ASSERT_FALSE(router.baseSweepHits(ahead, Eigen::Isometry3d::Identity(), 0.0, 0.2));
  GraspPlan forwards = solved->plan;
  forwards.base_translation = 0.2;
  const std::string why = router.route(forwards, ahead, Eigen::Isometry3d::Identity(), carried, StopToken());
  EXPECT_EQ(why.rfind("line up the base: ", 0), 0u) << why;
  // Lined up backwards the finger moves away from it: the line-up passes.
  GraspPlan backwards = solved->plan;
  backwards.base_translation = -0.2;
  const std::string other = router.route(backwards, ahead, Eigen::Isometry3d::Identity(), carried, StopToken());
  EXPECT_EQ(other.find("line up the base"), std::string::npos) << other;
}

// A top-down grasp at (x, y, z) of the base frame (the base at the world's origin), jaws along
// `closing`.
manipulation::Grasp topDownGrasp(const Eigen::Vector3d& center, const Eigen::Vector3d& closing) {
  manipulation::Grasp g;
  g.center = center;
  g.approach = -Eigen::Vector3d::UnitZ();
  g.closing = closing;
  g.width = 0.05;
  g.score = 0.9;
  manipulation::finishGrasp(g);
  return g;
}

TEST(GraspRoute, ATopDownGraspAboveWhatTheWristReachesPointingDownLeansTowardsTheRobot) {
  const GraspRouter router(stretch());
  // A sponge on a 0.9 m counter, 0.7 m out along the arm: pointing down, the grasp centre is at
  // most ~0.96 m high and 0.64 m out, so neither it nor a pre-grasp above it is reachable.
  const Eigen::Vector3d on_counter(-0.02, -0.70, 0.93);
  const manipulation::Grasp g = topDownGrasp(on_counter, Eigen::Vector3d::UnitX());
  model::IkRequest down;
  down.position = g.waypoints.back();
  down.orientation = stretch().relativePose("base_link", "link_grasp_center",
                                            model::JointValues{{"joint_wrist_pitch", -1.57}}).linear();
  EXPECT_FALSE(model::StretchIk(stretch()).solve(down).ok()) << "the grasp should be out of reach pointing down";
  const auto solved = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved) << router.lastIkFailure();
  const Eigen::Vector3d a = solved->grasp.approach;
  EXPECT_LT(a.z(), -0.3);  // still from above...
  EXPECT_GT(a.z(), -0.8);  // ...leant
  EXPECT_LT(a.y(), -0.3);  // the gripper comes in from the robot's side
  EXPECT_LT((solved->grasp.center - on_counter).norm(), 1e-9);  // the same contact points
  // The joints put the grasp centre on the leant approach.
  ASSERT_EQ(solved->plan.waypoints.size(), 4u);
  Eigen::Isometry3d T_world_moved = Eigen::Isometry3d::Identity();
  T_world_moved.translate(Eigen::Vector3d(solved->plan.base_translation, 0, 0));
  T_world_moved.rotate(Eigen::AngleAxisd(solved->plan.base_rotation, Eigen::Vector3d::UnitZ()));
  const Eigen::Vector3d at =
      T_world_moved * stretch().linkPose("link_grasp_center", solved->plan.waypoints.back()).translation();
  EXPECT_LT((at - on_counter).norm(), 0.01);
  // Jaws along the arm: leaning about them tilts the gripper sideways, which reaches no farther.
  EXPECT_FALSE(router.solve(topDownGrasp(on_counter, Eigen::Vector3d::UnitY()), Eigen::Isometry3d::Identity()));
  EXPECT_EQ(router.lastIkFailure().rfind("pre-grasp: ", 0), 0u) << router.lastIkFailure();
}

TEST(GraspRoute, AFlatObjectAcrossTheArmsLineIsReachedTippedOutwardAndTheShortfallIsHonest) {
  const GraspRouter router(stretch());
  // A remote on a bed (0.55 m high) lying along the base's x, so the jaws close along the arm's
  // line (-y). Pointing straight down the grasp centre reaches 0.69 m out; 0.715 m is beyond it.
  const Eigen::Vector3d on_bed(-0.02, -0.715, 0.55);
  const manipulation::Grasp g = topDownGrasp(on_bed, Eigen::Vector3d::UnitY());
  model::IkRequest down;
  down.position = g.waypoints.front();
  down.orientation = stretch().relativePose("base_link", "link_grasp_center",
                                            model::JointValues{{"joint_wrist_pitch", -1.57}, {"joint_wrist_roll", 1.57}}).linear();
  EXPECT_FALSE(model::StretchIk(stretch()).solve(down).ok()) << "the pre-grasp should be out of reach pointing down";
  const auto solved = router.solve(g, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(solved) << router.lastIkFailure();
  const Eigen::Vector3d a = solved->grasp.approach, c = solved->grasp.closing;
  EXPECT_LT(a.y(), -0.05);  // tipped outward, away from the robot...
  EXPECT_LT(std::abs(a.x() * on_bed.y() - a.y() * on_bed.x()), 1e-6);  // ...straight out, not sideways
  EXPECT_GT(std::acos(-a.z()), 0.05);
  EXPECT_LE(std::asin(std::abs(c.z())), 0.25 + 1e-6);  // the jaws within 14 degrees of level
  EXPECT_LT((solved->grasp.center - on_bed).norm(), 1e-9);

  // Mid-bed, 0.95 m out: out of reach however tipped. The shortfall is how much nearer the base
  // must bring it, not IK's residual (which trades position for orientation): nearer by that
  // (and 1 cm) reaches, 2 cm less does not.
  const Eigen::Vector3d mid_bed(-0.02, -0.95, 0.55);
  EXPECT_FALSE(router.solve(topDownGrasp(mid_bed, Eigen::Vector3d::UnitY()), Eigen::Isometry3d::Identity()));
  const double beyond = router.lastIkBeyond();
  EXPECT_GT(beyond, 0.1) << router.lastIkFailure();
  EXPECT_NE(router.lastIkFailure().find(" m beyond the fully extended arm"), std::string::npos) << router.lastIkFailure();
  const Eigen::Vector3d in = Eigen::Vector3d(0.02, 0.95, 0).normalized();
  EXPECT_TRUE(router.solve(topDownGrasp(mid_bed + (beyond + 0.01) * in, Eigen::Vector3d::UnitY()),
                           Eigen::Isometry3d::Identity()))
      << beyond;
  EXPECT_FALSE(router.solve(topDownGrasp(mid_bed + (beyond - 0.02) * in, Eigen::Vector3d::UnitY()),
                            Eigen::Isometry3d::Identity()))
      << beyond;
}

// A 64 x 48 depth camera at the origin looking along the world's z (OpenCV axes = world axes),
// every pixel reading `depth` (0: no reading).
RgbdImage cameraReading(float depth) {
  RgbdImage image;
  image.intrinsics = {60, 60, 32, 24, 64, 48};
  image.depth.assign(image.depthPixels(), depth);
  return image;
}

// A map voxel at `p` that `points` points fell in; returns `p`.
Eigen::Vector3f addVoxel(mapping::VoxelMap& map, const Eigen::Vector3f& p, std::uint32_t points) {
  mapping::Voxel v;
  v.position = p;
  v.points = points;
  map.voxels.push_back(v);
  return p;
}

bool holds(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3f& p) {
  return std::any_of(points.begin(), points.end(),
                     [&](const Eigen::Vector3d& q) { return (q - p.cast<double>()).norm() < 1e-6; });
}

TEST(GraspObstacles, MapVoxelsTheCameraSeesThroughAreLeftOut) {
  // The camera looking at a wall 2 m off.
  RgbdImage image = cameraReading(2.0f);
  const std::vector<std::uint8_t> no_mask(image.depthPixels(), 0);
  mapping::VoxelMap voxels;
  // The wall behind the first is seen: gone since the scan; the second is what the camera sees;
  // the third is below the image: the map stands.
  const Eigen::Vector3f in_front = addVoxel(voxels, {0.013f, 0.017f, 1.0f}, 5);
  const Eigen::Vector3f on_wall = addVoxel(voxels, {0.023f, -0.031f, 1.97f}, 5);
  const Eigen::Vector3f out_of_view = addVoxel(voxels, {0.0f, 1.2f, 0.5f}, 5);
  const std::vector<Eigen::Vector3d> points =
      graspObstacles(image, no_mask, voxels, Eigen::Isometry3d::Identity(), Eigen::Vector2d::Zero());
  EXPECT_FALSE(holds(points, in_front));
  EXPECT_TRUE(holds(points, on_wall));
  EXPECT_TRUE(holds(points, out_of_view));
  // Without readings round its pixel (a black, shiny or too-near surface) the voxel stands.
  image.depth.assign(image.depthPixels(), 0.0f);
  EXPECT_TRUE(holds(graspObstacles(image, no_mask, voxels, Eigen::Isometry3d::Identity(), Eigen::Vector2d::Zero()),
                    in_front));
}

TEST(GraspObstacles, AFewStrayPointsOverADenseSurfaceAreThatSurfacesNoise) {
  // No depth readings: the map's voxels stand as they are. Floor voxels (under 3 cm: never
  // obstacles) and voxels over them, 5 cm up.
  const RgbdImage image = cameraReading(0.0f);
  const std::vector<std::uint8_t> no_mask(image.depthPixels(), 0);
  mapping::VoxelMap voxels;
  const auto voxelAt = [&](const Eigen::Vector3f& p, std::uint32_t points) { return addVoxel(voxels, p, points); };
  voxelAt({0.62f, 0.52f, 0.015f}, 1000);
  const Eigen::Vector3f stray = voxelAt({0.63f, 0.51f, 0.055f}, 2);     // the floor's depth noise
  voxelAt({0.82f, 0.52f, 0.015f}, 1000);
  const Eigen::Vector3f seen = voxelAt({0.83f, 0.53f, 0.06f}, 100);       // something seen often: stands
  voxelAt({1.02f, 0.52f, 0.015f}, 30);
  const Eigen::Vector3f sparse = voxelAt({1.03f, 0.53f, 0.06f}, 2);      // over a sparse floor: stands
  const Eigen::Vector3f alone = voxelAt({0.42f, 0.52f, 0.06f}, 1);       // over nothing: stands
  const Eigen::Vector3f beside = voxelAt({0.68f, 0.52f, 0.06f}, 2);      // beside, not over, the floor voxel
  const std::vector<Eigen::Vector3d> points =
      graspObstacles(image, no_mask, voxels, Eigen::Isometry3d::Identity(), Eigen::Vector2d::Zero());
  EXPECT_FALSE(holds(points, stray));
  EXPECT_TRUE(holds(points, seen));
  EXPECT_TRUE(holds(points, sparse));
  EXPECT_TRUE(holds(points, alone));
  EXPECT_TRUE(holds(points, beside));
  EXPECT_EQ(points.size(), 4u) << "the floor's own voxels are not obstacles";
}

TEST(GraspObstacles, AMaskRunningOverTheObjectsEdgeDoesNotHideWhatIsBesideIt) {
  // The camera at the origin looking along the world's z at a wall 2 m off (so "up" is away from
  // the camera here); an object 0.2 m wide 1 m off (pixels 26-37), a rim beside it 6 px beyond its
  // edge and 5 cm higher (pixels 44-45: x 0.21-0.23 m), and the detector's mask 2 px wider than the
  // object all round, its edge reading the wall. Boxed from the whole mask, the object would reach
  // over the rim.
  RgbdImage image = cameraReading(2.0f);
  std::vector<std::uint8_t> mask(image.depthPixels(), 0);
  const auto at = [&](int u, int v) { return static_cast<std::size_t>(v) * 64 + u; };
  for (int v = 18; v <= 29; ++v) {
    for (int u = 26; u <= 37; ++u) image.depth[at(u, v)] = 1.0f;
    for (int u = 44; u <= 45; ++u) image.depth[at(u, v)] = 1.05f;
  }
  for (int v = 16; v <= 31; ++v)
    for (int u = 24; u <= 39; ++u) mask[at(u, v)] = 1;
  const std::vector<Eigen::Vector3d> points =
      graspObstacles(image, mask, mapping::VoxelMap{}, Eigen::Isometry3d::Identity(), Eigen::Vector2d::Zero());
  const auto count = [&](double z, double x_lo, double x_hi) {
    return std::count_if(points.begin(), points.end(), [&](const Eigen::Vector3d& p) {
      return std::abs(p.z() - z) < 0.002 && p.x() >= x_lo && p.x() <= x_hi;
    });
  };
  EXPECT_GE(count(1.05, 0.19, 0.25), 5) << "the rim beside the object is an obstacle";
  EXPECT_EQ(count(1.0, -0.11, 0.09), 0) << "the object itself is not";
}

}  // namespace
}  // namespace okrobot::task

namespace okrobot::task {
namespace {

// A hold where `q` put the fingers, with the centre the camera saw of the object at `center_base`.
HeldObject holdAt(const model::JointValues& q, const Eigen::Vector3d& center_base) {
  const Eigen::Isometry3d T_base_grip = stretch().linkPose("link_grasp_center", q);
  return {{q.at("joint_wrist_yaw"), q.at("joint_wrist_pitch"), q.at("joint_wrist_roll")},
          T_base_grip.inverse() * center_base};
}

// Where the held object's centre hangs in the drop solution `s` (base frame before the drop).
Eigen::Vector3d hangingCenter(const model::IkSolution& s, const HeldObject& held) {
  model::JointValues q = kStowed;
  for (const auto& [name, value] : s.joints) q[name] = value;
  return planarPose({s.base_translation_m, 0, s.base_rotation_rad}) * stretch().linkPose("link_grasp_center", q) *
         held.center_in_grip;
}

TEST(DropSolve, AnObjectPickedFromAboveIsLetGoPointingDownWithItsCentreOverThePoint) {
  // Picked pointing down; the object's centre 8 cm under the fingers (a bottle held at its neck).
  const model::JointValues picked{{"joint_lift", 0.9}, {"joint_arm", 0.3}, {"joint_wrist_yaw", 0.0},
                                  {"joint_wrist_pitch", -1.5}, {"joint_wrist_roll", 0.0}};
  const Eigen::Vector3d fingers = stretch().linkPose("link_grasp_center", picked).translation();
  const HeldObject held = holdAt(picked, fingers - Eigen::Vector3d(0, 0, 0.08));
  const Eigen::Vector3d point(0.05, -0.55, 0.8);
  const model::StretchIk ik(stretch());
  // Position-only IK alone lets go with another wrist: the test would not tell the two apart otherwise.
  const model::IkSolution plain = ik.solve({point, std::nullopt});
  ASSERT_TRUE(plain.ok()) << plain.message;
  ASSERT_GT(std::abs(plain.joints.at("joint_wrist_pitch") + 1.5), 0.2);

  const std::vector<model::IkSolution> ways = dropSolutions(stretch(), ik, point, held, kStowed);
  ASSERT_GE(ways.size(), 2u);
  const model::IkSolution& s = ways.front();
  EXPECT_NEAR(s.joints.at("joint_wrist_pitch"), -1.5, 0.05);
  const Eigen::Vector3d c = hangingCenter(s, held);
  EXPECT_LT((c - point).head<2>().norm(), 0.005) << c.transpose();
  EXPECT_NEAR(c.z(), point.z() - 0.08, 0.01);  // under the fingers, as it stood
  // The last way, where the others' moves would hit something, is position-only IK at the point.
  EXPECT_EQ(ways.back().joints, plain.joints);
}

TEST(DropSolve, TheObjectsCentreNotTheFingersComesOverThePoint) {
  // Picked level from the side; the centre the camera saw lies 4 cm beyond the fingers along the
  // approach and 2 cm across it.
  const model::JointValues picked{{"joint_lift", 0.8}, {"joint_arm", 0.3}, {"joint_wrist_yaw", 0.0},
                                  {"joint_wrist_pitch", 0.0}, {"joint_wrist_roll", 0.0}};
  const Eigen::Vector3d fingers = stretch().linkPose("link_grasp_center", picked).translation();
  const HeldObject held = holdAt(picked, fingers + Eigen::Vector3d(0.02, -0.04, 0));
  const Eigen::Vector3d point(0.0, -0.6, 0.9);
  const std::vector<model::IkSolution> ways = dropSolutions(stretch(), model::StretchIk(stretch()), point, held, kStowed);
  ASSERT_FALSE(ways.empty());
  const model::IkSolution& s = ways.front();
  const Eigen::Vector3d c = hangingCenter(s, held);
  EXPECT_LT((c - point).head<2>().norm(), 0.005) << c.transpose();
  model::JointValues q = kStowed;
  for (const auto& [name, value] : s.joints) q[name] = value;
  const Eigen::Vector3d grip =
      planarPose({s.base_translation_m, 0, s.base_rotation_rad}) * stretch().linkPose("link_grasp_center", q).translation();
  EXPECT_GT((grip - point).head<2>().norm(), 0.03);  // the fingers aimed off by the hang
  EXPECT_NEAR(grip.z(), point.z(), 0.01);            // at the height asked for
}

TEST(DropSolve, HoldingNothingKnownIsPositionOnlyIkAtThePoint) {
  const model::StretchIk ik(stretch());
  const Eigen::Vector3d point(0.0, -0.6, 0.9);
  const std::vector<model::IkSolution> ways = dropSolutions(stretch(), ik, point, std::nullopt, kStowed);
  const model::IkSolution plain = ik.solve({point, std::nullopt});
  ASSERT_TRUE(plain.ok());
  ASSERT_EQ(ways.size(), 1u);
  EXPECT_EQ(ways.front().joints, plain.joints);
  EXPECT_TRUE(dropSolutions(stretch(), ik, Eigen::Vector3d(0, -2.0, 0.9), std::nullopt, kStowed).empty());  // out of reach
}

}  // namespace
}  // namespace okrobot::task
