// The plan preview on a hand-built map of a 6 m x 4 m room: a mug on a table, a bin, two cups
// (ambiguous), a vase on a 2.2 m high shelf (out of reach). The voxels carry real lexical-encoder
// embeddings of their labels, so the queries go through the real encoder and runQuery; the base
// goals through placeBaseWithinReach with the real Stretch IK; the paths through A*.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/config.h"
#include "engine/core/error.h"
#include "engine/mapping/map_builder.h"
#include "engine/model/stretch_ik.h"
#include "engine/model/stretch_model.h"
#include "engine/perception/lexical_encoder.h"
#include "engine/planning/arm_planner.h"
#include "engine/task/plan_preview.h"

namespace okrobot::task {
namespace {

using mapping::CellState;

struct Room {
  mapping::MapResult map;
  perception::LexicalEncoder encoder;
  model::StretchModel model = model::StretchModel::load(std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf");
  model::StretchIk ik{model};
};

/// Fill the voxels of box [lo, hi] with `label`'s embedding; mark its footprint as obstacle when
/// `obstacle` (anything the base cannot drive through).
void addObject(mapping::MapResult& m, const perception::TextEncoder& enc, const std::string& label,
               const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, bool obstacle) {
  const std::vector<float> e = enc.encode(label);
  const float s = static_cast<float>(m.voxels.voxel_size);
  for (float z = lo.z() + s / 2; z < hi.z(); z += s)
    for (float y = lo.y() + s / 2; y < hi.y(); y += s)
      for (float x = lo.x() + s / 2; x < hi.x(); x += s) {
        mapping::Voxel v;
        v.position = Eigen::Vector3f(x, y, z);
        v.rgb = {200, 60, 40};
        v.points = 30;
        v.weight = 1;
        v.embedding_row = static_cast<std::int32_t>(m.voxels.embeddingRows());
        for (float f : e) m.voxels.embeddings_f16.push_back(mapping::floatToHalf(f));
        m.voxels.voxels.push_back(v);
      }
  if (!obstacle) return;
  for (int j = 0; j < m.grid.height; ++j)
    for (int i = 0; i < m.grid.width; ++i) {
      const Eigen::Vector2d c = m.grid.center(i, j);
      if (c.x() >= lo.x() && c.x() <= hi.x() && c.y() >= lo.y() && c.y() <= hi.y())
        m.grid.cells[m.grid.index(i, j)] = CellState::obstacle;
    }
}

/// A 6 m x 4 m room of 10 cm cells with walls round it and no voxels yet (not inflated).
void emptyRoom(Room& r) {
  auto& m = r.map;
  m.perception = r.encoder.info();
  m.voxels.embedding_dim = perception::LexicalEncoder::kDim;
  m.voxels.float16 = true;
  m.grid.resolution = 0.1;
  m.grid.width = 60;
  m.grid.height = 40;
  m.grid.cells.assign(60 * 40, CellState::free);
  for (int i = 0; i < 60; ++i) m.grid.cells[m.grid.index(i, 0)] = m.grid.cells[m.grid.index(i, 39)] = CellState::obstacle;
  for (int j = 0; j < 40; ++j) m.grid.cells[m.grid.index(0, j)] = m.grid.cells[m.grid.index(59, j)] = CellState::obstacle;
}

const Room& room() {
  static const Room* r = [] {
    auto* out = new Room;
    auto& m = out->map;
    emptyRoom(*out);
    const auto& enc = out->encoder;
    addObject(m, enc, "table", {2.5f, 1.7f, 0.70f}, {3.5f, 2.3f, 0.75f}, true);
    addObject(m, enc, "mug", {2.95f, 1.85f, 0.75f}, {3.05f, 1.95f, 0.85f}, false);
    addObject(m, enc, "bin", {0.8f, 0.8f, 0.0f}, {1.1f, 1.1f, 0.40f}, true);
    addObject(m, enc, "cup", {4.5f, 3.0f, 0.45f}, {4.6f, 3.1f, 0.55f}, true);
    addObject(m, enc, "cup", {1.5f, 3.0f, 0.45f}, {1.6f, 3.1f, 0.55f}, true);
    addObject(m, enc, "vase", {5.0f, 0.5f, 2.20f}, {5.1f, 0.6f, 2.35f}, true);
    m.grid.inflation_radius = 0.2;
    m.grid.inflated = mapping::inflateObstacles(m.grid, 0.2);
    return out;
  }();
  return *r;
}

const Pose2D kStart{5.0, 2.0, 0.0};

/// The IK's grasp centre, put back into the map frame from the base goal.
Eigen::Vector3d reachedPoint(const Room& r, const planning::ReachablePlacement& p) {
  const auto& s = p.ik;
  const Eigen::Isometry3d T_base_grasp = r.ik.graspPose(s.base_translation_m, s.base_rotation_rad, s.joints);
  const Pose2D& g = p.placement.pose;
  const double c = std::cos(g.yaw), sn = std::sin(g.yaw);
  const Eigen::Vector3d q = T_base_grasp.translation();
  return {g.x + c * q.x() - sn * q.y(), g.y + sn * q.x() + c * q.y(), q.z()};
}

TEST(PlanPreview, MugToBinPlansBothLegs) {
  const Room& r = room();
  const PlanPreview p = previewPickDrop(r.map, r.encoder, r.ik, "mug", "bin", kStart);
  ASSERT_TRUE(p.pick.ok()) << p.pick.reason;
  ASSERT_TRUE(p.place.ok()) << p.place.reason;
  EXPECT_TRUE(p.ok());
  // The pick target is the mug's centre, not the table's.
  ASSERT_TRUE(p.pick.target);
  EXPECT_NEAR(p.pick.target->x(), 3.0, 0.02);
  EXPECT_NEAR(p.pick.target->y(), 1.9, 0.02);
  EXPECT_NEAR(p.pick.target->z(), 0.8, 0.02);
  EXPECT_EQ(p.pick.query.status, query::QueryStatus::found);
  // Nothing between the base goal and the mug.
  ASSERT_TRUE(p.pick.reach);
  EXPECT_FALSE(p.pick.behindObstacle());
  // The place target is over the bin's top (0.4 m) by the drop clearance, at its centre.
  ASSERT_TRUE(p.place.target);
  EXPECT_NEAR(p.place.target->x(), 0.95, 0.02);
  EXPECT_NEAR(p.place.target->y(), 0.95, 0.02);
  EXPECT_NEAR(p.place.target->z(), 0.375 + 0.025 + 0.2, 0.03);
  for (const PlanLeg* leg : {&p.pick, &p.place}) {
    const auto& goal = leg->placement.placement;
    const planning::GridView view = planning::GridView::inflatedOf(r.map.grid);
    EXPECT_TRUE(view.passable(view.cellOf({goal.pose.x, goal.pose.y}))) << leg->text;
    EXPECT_TRUE(leg->placement.ik.ok()) << leg->placement.ik.message;
    EXPECT_LT(std::hypot(goal.pose.x - leg->target->x(), goal.pose.y - leg->target->y()), 1.0);
    // IK's grasp centre lands on the target.
    EXPECT_LT((reachedPoint(r, leg->placement) - *leg->target).norm(), 0.01) << leg->text;
    // The path ends at the base goal with its yaw.
    ASSERT_FALSE(leg->path.waypoints.empty());
    EXPECT_NEAR(leg->path.waypoints.back().x, goal.pose.x, 1e-9);
    EXPECT_NEAR(leg->path.waypoints.back().y, goal.pose.y, 1e-9);
    EXPECT_NEAR(leg->path.waypoints.back().yaw, goal.pose.yaw, 1e-9);
    EXPECT_GT(leg->path.length_m, 0.3);
  }
  // The pick path starts at the start, the place path at the pick base goal.
  EXPECT_LT(std::hypot(p.pick.path.waypoints.front().x - kStart.x, p.pick.path.waypoints.front().y - kStart.y), 0.08);
  const auto& pick_goal = p.pick.placement.placement.pose;
  EXPECT_LT(std::hypot(p.place.path.waypoints.front().x - pick_goal.x, p.place.path.waypoints.front().y - pick_goal.y), 0.08);
}

TEST(PlanPreview, AMugInAGlassCabinetIsReachedByIkButBehindAnObstacle) {
  // The same room with a cabinet's panels (voxels only: the grid does not see glass from the
  // floor band's side) 10 cm round the mug, up to 1.05 m.
  Room r;
  r.map = room().map;
  const Eigen::Vector3f lo(2.85f, 1.75f, 0.75f), hi(3.15f, 2.05f, 1.05f);
  addObject(r.map, r.encoder, "cabinet", lo, {lo.x() + 0.05f, hi.y(), hi.z()}, false);
  addObject(r.map, r.encoder, "cabinet", {hi.x() - 0.05f, lo.y(), lo.z()}, hi, false);
  addObject(r.map, r.encoder, "cabinet", lo, {hi.x(), lo.y() + 0.05f, hi.z()}, false);
  addObject(r.map, r.encoder, "cabinet", {lo.x(), hi.y() - 0.05f, lo.z()}, hi, false);
  const PlanPreview p = previewPickDrop(r.map, r.encoder, r.ik, "mug", "bin", kStart);
  ASSERT_TRUE(p.pick.ok()) << p.pick.reason;
  EXPECT_TRUE(p.pick.placement.ik.ok());
  ASSERT_TRUE(p.pick.reach);
  EXPECT_GT(p.pick.reach->arm_blocked, 0);
  EXPECT_GT(p.pick.reach->camera_blocked, 0);
  EXPECT_TRUE(p.pick.behindObstacle());
  // The bin beside the wall stays clear.
  ASSERT_TRUE(p.place.reach);
  EXPECT_FALSE(p.place.behindObstacle());
}

TEST(PlanPreview, NotFoundEndsTheLegAndKeepsTheAnswer) {
  const Room& r = room();
  const PlanPreview p = previewPickDrop(r.map, r.encoder, r.ik, "elephant", "bin", kStart);
  EXPECT_EQ(p.pick.reason, "not_found");
  EXPECT_FALSE(p.pick.target);
  EXPECT_EQ(p.pick.query.status, query::QueryStatus::not_found);
  EXPECT_TRUE(p.pick.path.waypoints.empty());
  EXPECT_FALSE(p.ok());
  // The place leg is still planned, from the start.
  ASSERT_TRUE(p.place.ok()) << p.place.reason;
  EXPECT_LT(std::hypot(p.place.path.waypoints.front().x - kStart.x, p.place.path.waypoints.front().y - kStart.y), 0.08);
}

TEST(PlanPreview, AmbiguousEndsTheLegWithTheCandidates) {
  const Room& r = room();
  const PlanPreview p = previewPickDrop(r.map, r.encoder, r.ik, "cup", "bin", kStart);
  EXPECT_EQ(p.pick.reason, "ambiguous");
  EXPECT_FALSE(p.pick.target);
  EXPECT_GE(p.pick.query.candidates.size(), 2u);
}

TEST(PlanPreview, TooHighIsTargetOutOfReach) {
  const Room& r = room();
  const PlanPreview p = previewPickDrop(r.map, r.encoder, r.ik, "vase", "bin", kStart);
  EXPECT_EQ(p.pick.reason, "target_out_of_reach");
  ASSERT_TRUE(p.pick.target);
  EXPECT_EQ(p.pick.placement.ik.status, model::IkStatus::too_high) << p.pick.placement.ik.message;
  EXPECT_TRUE(p.pick.path.waypoints.empty());
}

TEST(PlanPreview, ADropOverAHighReceptacleIsAsHighAsTheArmGetsNotHigher) {
  const Room& r = room();
  const auto reaches = [&](double z) { return r.ik.solve({Eigen::Vector3d(0, -0.35, z), std::nullopt}).ok(); };
  // Low: the method's 0.2 m over the top.
  EXPECT_DOUBLE_EQ(dropHeight(0.5, 0.2, r.ik), 0.7);
  // Find the highest z the arm reaches there (1 cm steps): a top 0.15 m under it cannot have its
  // 0.2 m, and gets the highest reachable 2 cm step instead, at least 0.1 m over the top.
  double highest = 0.5;
  while (reaches(highest + 0.01)) highest += 0.01;
  ASSERT_GT(highest, 1.0);
  const double top = highest - 0.15;
  const double z = dropHeight(top, 0.2, r.ik);
  EXPECT_TRUE(reaches(z)) << z;
  EXPECT_GE(z, top + kMinDropClearance - 1e-9);
  EXPECT_LT(z, top + 0.2);
  EXPECT_GT(z, highest - 0.03);
  // Too high for even 0.1 m over it: the 0.2 m stands (and IK will say why it is out of reach).
  EXPECT_DOUBLE_EQ(dropHeight(highest, 0.2, r.ik), highest + 0.2);
}

TEST(PlanPreview, PlanLegReasons) {
  const Room& r = room();
  const planning::PathPlanner planner(r.map.grid);
  const PlanPreviewOptions options;
  // Start off the map.
  PlanLeg leg = planLeg(r.map, planner, r.ik, {3.0, 1.9, 0.8}, {-3.0, 2.0, 0}, options);
  EXPECT_EQ(leg.reason, "start_outside_grid");
  // A target inside the wall ring but with the start enclosed: a pocket in the corner.
  mapping::MapResult pocket = r.map;
  for (int k = 0; k < 12; ++k) {
    pocket.grid.inflated[pocket.grid.index(k, 12)] = CellState::obstacle;
    pocket.grid.inflated[pocket.grid.index(12, k)] = CellState::obstacle;
  }
  const planning::PathPlanner pocket_planner(pocket.grid);
  leg = planLeg(pocket, pocket_planner, r.ik, {3.0, 1.9, 0.8}, {0.4, 0.4, 0}, options);
  EXPECT_EQ(leg.reason, "no_free_cell_near_target");
  // A stop token that is already stopped.
  StopToken stop;
  stop.requestStop();
  leg = planLeg(r.map, planner, r.ik, {3.0, 1.9, 0.8}, kStart, options, &stop);
  EXPECT_EQ(leg.reason, "canceled");
  // Bad options throw.
  PlanPreviewOptions bad;
  bad.max_placement_candidates = 0;
  EXPECT_THROW(planLeg(r.map, planner, r.ik, {3.0, 1.9, 0.8}, kStart, bad), Error);
}

TEST(PlanPreview, ARelationTurnsToTheOtherObjectItFitsWhenTheFirstHasNowhereToStand) {
  // A 2 m x 2 m bed against the wall; on it a remote, a toy 0.25 m from it mid-bed (1 m from
  // every edge: beyond the arm from any free cell) and a toy 0.35 m from it 0.25 m from the bed's
  // edge. "The toy near the remote" fits both; the method's nearest pair ranks the mid-bed one
  // first.
  Room r;
  auto& m = r.map;
  emptyRoom(r);
  addObject(m, r.encoder, "bed", {2.0f, 0.1f, 0.45f}, {4.0f, 2.1f, 0.5f}, true);
  addObject(m, r.encoder, "toy", {3.0f, 1.0f, 0.5f}, {3.1f, 1.1f, 0.6f}, false);
  addObject(m, r.encoder, "remote", {3.0f, 1.35f, 0.5f}, {3.1f, 1.4f, 0.55f}, false);
  addObject(m, r.encoder, "toy", {3.0f, 1.75f, 0.5f}, {3.1f, 1.85f, 0.6f}, false);
  m.grid.inflation_radius = 0.2;
  m.grid.inflated = mapping::inflateObstacles(m.grid, 0.2);
  const Pose2D start{1.0, 3.0, 0.0};

  const PlanPreview p = previewPickDrop(m, r.encoder, r.ik, "the toy near the remote", "bed", start);
  ASSERT_EQ(p.pick.query.status, query::QueryStatus::found) << p.pick.query.reason;
  ASSERT_GE(p.pick.query.candidates.size(), 2u);
  EXPECT_NEAR(p.pick.query.candidates[0].center.y(), 1.05, 0.03);  // the mid-bed toy ranks first
  EXPECT_TRUE(answersAlike(p.pick.query, 1));
  // Its own leg has nowhere to stand...
  const planning::PathPlanner planner(m.grid);
  const PlanLeg first = planLeg(m, planner, r.ik, p.pick.query.candidates[0].center.cast<double>(), start, {});
  EXPECT_TRUE(first.reason == "no_free_cell_near_target" || first.reason == "target_out_of_reach") << first.reason;
  // ...so the preview plans the other toy the words fit.
  ASSERT_TRUE(p.pick.ok()) << p.pick.reason;
  ASSERT_TRUE(p.pick.target);
  EXPECT_NEAR(p.pick.target->y(), 1.8, 0.03);
  EXPECT_TRUE(p.pick.placement.ik.ok());

  // Without a relation only the first answers: "toy" here is two toys, not one and a spare.
  query::QueryResult plain = p.pick.query;
  plain.parsed.relation = query::Relation::none;
  EXPECT_TRUE(answersAlike(plain, 0));
  EXPECT_FALSE(answersAlike(plain, 1));
  // Nor one farther from the anchor than the first by more than kRelationSlack.
  query::QueryResult far = p.pick.query;
  far.candidates[1].anchor_distance = far.candidates[0].anchor_distance + kRelationSlack + 0.01f;
  EXPECT_FALSE(answersAlike(far, 1));
  EXPECT_FALSE(answersAlike(far, 5));
}

TEST(PlanPreview, ThroughAGapOfFourFreeCellsToAStandTheMapsOwnInflationAllows) {
  // A wall across the room at x = 3.0-3.1 m with a gap of four free cells (y 1.8-2.2 m), which
  // the map's 0.2 m inflation closes; a mug on a table beyond it.
  Room r;
  auto& m = r.map;
  emptyRoom(r);
  for (int j = 0; j < 40; ++j)
    if (j < 18 || j > 21) m.grid.cells[m.grid.index(30, j)] = CellState::obstacle;
  addObject(m, r.encoder, "table", {4.6f, 0.8f, 0.70f}, {5.4f, 1.4f, 0.75f}, true);
  addObject(m, r.encoder, "mug", {4.95f, 1.25f, 0.75f}, {5.05f, 1.35f, 0.85f}, false);
  m.grid.inflation_radius = 0.2;
  m.grid.inflated = mapping::inflateObstacles(m.grid, 0.2);
  const Pose2D start{1.0, 2.0, 0.0};

  // The map's own inflation: no way through.
  const planning::PathPlanner own(m.grid);
  const PlanLeg closed = planLeg(m, own, r.ik, {5.0, 1.3, 0.8}, start, {});
  EXPECT_TRUE(noWayOrStand(closed.reason)) << closed.reason;

  const PlanPreview p = previewPickDrop(m, r.encoder, r.ik, "mug", "table", start);
  ASSERT_TRUE(p.pick.ok()) << p.pick.reason;
  // The path crosses the wall's line in the gap's middle two cells, clear of the wall by 0.2 m.
  bool crossed = false;
  const auto& w = p.pick.path.waypoints;
  for (std::size_t k = 1; k < w.size(); ++k) {
    if ((w[k - 1].x - 3.05) * (w[k].x - 3.05) > 0) continue;
    const double t = (3.05 - w[k - 1].x) / (w[k].x - w[k - 1].x);
    const double y = w[k - 1].y + t * (w[k].y - w[k - 1].y);
    EXPECT_GT(y, 1.9 - 1e-6);
    EXPECT_LT(y, 2.1 + 1e-6);
    crossed = true;
  }
  EXPECT_TRUE(crossed);
  // The stand is free with the map's own inflation, and the arm reaches the mug from it.
  const planning::GridView view = planning::GridView::inflatedOf(m.grid);
  const Pose2D& goal = p.pick.placement.placement.pose;
  EXPECT_TRUE(view.passable(view.cellOf({goal.x, goal.y})));
  EXPECT_GT(goal.x, 3.1);
  EXPECT_TRUE(p.pick.placement.ik.ok());

  // The narrow grid keeps the gap's middle two cells and nothing of the wall.
  const mapping::ObstacleGrid narrow = narrowGrid(m.grid);
  EXPECT_DOUBLE_EQ(narrow.inflation_radius, kNarrowInflation);
  for (int j = 17; j <= 22; ++j)
    EXPECT_EQ(narrow.inflated[narrow.index(30, j)] == CellState::free, j == 19 || j == 20) << j;
}

TEST(PlanPreview, GeometryOnlyMapAndEmptyTextThrow) {
  const Room& r = room();
  mapping::MapResult geometry = r.map;
  geometry.voxels.embedding_dim = 0;
  geometry.voxels.embeddings_f16.clear();
  try {
    previewPickDrop(geometry, r.encoder, r.ik, "mug", "bin", kStart);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::conflict);
  }
  EXPECT_THROW(previewPickDrop(r.map, r.encoder, r.ik, "", "bin", kStart), Error);
}

TEST(PlanningConfig, ArmPlannerKeyIsCheckedAgainstTheRegistry) {
  const auto choice = planning::armPlannerRegistry().choice();
  EXPECT_EQ(parseConfig("", {}, {choice}).planning.arm, "rrtconnect");
  EXPECT_EQ(parseConfig("planning:\n  arm: prm\n", {}, {choice}).planning.arm, "prm");
  try {
    parseConfig("", {"planning.arm=rrtstar"}, {choice});
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "planning.arm");
    EXPECT_NE(std::string(e.what()).find("rrtconnect"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("prm"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseConfig("", {"planning.arm_time_budget_s=0"}, {}), Error);
  EXPECT_THROW(parseConfig("", {"planning.previews_kept=0"}, {}), Error);
}

}  // namespace
}  // namespace okrobot::task
