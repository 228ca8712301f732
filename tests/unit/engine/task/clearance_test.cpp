// Clearance lines through the map's voxels: a bookcase's side panel between the base and the book
// blocks the arm and the camera; the open front does not.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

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

// A 4 m x 4 m grid of 10 cm cells, free but for the cells holding `obstacles`.
mapping::ObstacleGrid gridWith(const std::vector<Eigen::Vector2d>& obstacles) {
  mapping::ObstacleGrid g;
  g.resolution = 0.1;
  g.width = g.height = 40;
  g.cells.assign(40 * 40, mapping::CellState::free);
  for (const auto& p : obstacles) {
    const Eigen::Vector2i c = g.cellOf(p);
    g.cells[g.index(c.x(), c.y())] = mapping::CellState::obstacle;
  }
  g.inflated = g.cells;
  return g;
}

// The Stretch's base box in base_link's frame (config/stretch.urdf: 0.34 x 0.33 centred 0.11 m
// behind base_link), grown 1 cm.
const Eigen::AlignedBox2d kBaseBox(Eigen::Vector2d(-0.29, -0.175), Eigen::Vector2d(0.07, 0.175));

TEST(TurnSweep, TheBackOfTheBoxSwingsIntoACellBesideTheBaseOnlyWhenTurningTowardsIt) {
  // A cell 0.25-0.35 m to the base's left (+y at yaw 0), beside base_link: clear of the box now.
  const Eigen::Vector2d pivot(2.05, 2.05);
  const auto grid = gridWith({pivot + Eigen::Vector2d(0, 0.3)});
  EXPECT_FALSE(turnSweepHits(grid, pivot, 0, 0, kBaseBox, 0.02)) << "standing still meets nothing";
  // Clockwise a quarter turn: the back of the box swings to +y, through the cell.
  const auto hit = turnSweepHits(grid, pivot, 0, -M_PI / 2, kBaseBox, 0.02);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->x(), 2.05, 1e-9);
  EXPECT_NEAR(hit->y(), 2.35, 1e-9);
  // Anticlockwise the back swings to -y; the front corner reaches 0.195 m to the left, short of it.
  EXPECT_FALSE(turnSweepHits(grid, pivot, 0, M_PI / 2, kBaseBox, 0.02));
  // Partway clockwise (0.2 rad), the back corner is still to the left of the cell's row.
  EXPECT_FALSE(turnSweepHits(grid, pivot, 0, -0.2, kBaseBox, 0.02));
  // The turn is the short way round: from 0 to 3/2 pi is the clockwise quarter turn.
  EXPECT_TRUE(turnSweepHits(grid, pivot, 0, 1.5 * M_PI, kBaseBox, 0.02));
}

TEST(TurnSweep, ATurnByAnAngleGoesTheWayItIsGiven) {
  // The cell of the test above, 0.3 m to the base's left. Half a turn anticlockwise swings the
  // back of the box (behind base_link) from -x through -y to +x, never to +y: clear. Half a turn
  // clockwise swings it through +y, into the cell.
  const Eigen::Vector2d pivot(2.05, 2.05);
  const auto grid = gridWith({pivot + Eigen::Vector2d(0, 0.3)});
  EXPECT_FALSE(turnSweepHitsBy(grid, pivot, 0, M_PI, kBaseBox, 0.02));
  EXPECT_TRUE(turnSweepHitsBy(grid, pivot, 0, -M_PI, kBaseBox, 0.02));
  // To the same heading -pi/2: the short way (clockwise) meets it, and so does the long way
  // round, which ends with the back over it.
  EXPECT_TRUE(turnSweepHitsBy(grid, pivot, 0, -M_PI / 2, kBaseBox, 0.02));
  EXPECT_TRUE(turnSweepHitsBy(grid, pivot, 0, 1.5 * M_PI, kBaseBox, 0.02));
  // A quarter anticlockwise swings the back only from -x to -y: clear.
  EXPECT_FALSE(turnSweepHitsBy(grid, pivot, 0, M_PI / 2, kBaseBox, 0.02));
}

TEST(TurnSweep, CellsBeyondTheBoxsReachNeverCountAndNeitherDoUnexploredOnes) {
  const Eigen::Vector2d pivot(2.05, 2.05);
  auto grid = gridWith({pivot + Eigen::Vector2d(0.5, 0.0), pivot + Eigen::Vector2d(0.0, -0.5)});  // 0.45 m off; the box reaches 0.37
  for (double to = -3.0; to <= 3.0; to += 0.5)
    EXPECT_FALSE(turnSweepHits(grid, pivot, 0, to, kBaseBox, 0.02)) << to;
  // The same cell near: a full swing meets it.
  grid = gridWith({pivot + Eigen::Vector2d(-0.3, 0.0)});
  EXPECT_TRUE(turnSweepHits(grid, pivot, M_PI / 2, 0, kBaseBox, 0.02)) << "the back ends over it";
  EXPECT_FALSE(turnSweepHits(grid, pivot, M_PI / 2, M_PI, kBaseBox, 0.02)) << "the back swings from -y to +x";
  grid.cells.assign(grid.cells.size(), mapping::CellState::unexplored);
  EXPECT_FALSE(turnSweepHits(grid, pivot, 0, M_PI, kBaseBox, 0.02));
}

TEST(BaseMoves, ALineUpThenATurnMeetsWhatTheBoxSweepsAndNotWhatItLeavesAlone) {
  // The cell of the turn tests, 0.3 m to the base's left (+y at yaw 0).
  const Pose2D at{2.05, 2.05, 0.0};
  const auto grid = gridWith({Eigen::Vector2d(2.05, 2.35)});
  EXPECT_FALSE(baseMovesHit(grid, at, 0.0, 0.0, kBaseBox, 0.02)) << "no move";
  EXPECT_FALSE(baseMovesHit(grid, at, 0.1, M_PI / 2, kBaseBox, 0.02)) << "forwards, then the back swings to -y";
  // A quarter turn clockwise swings the back through the cell, after a line-up either way.
  const auto hit = baseMovesHit(grid, at, 0.02, -M_PI / 2, kBaseBox, 0.02);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->y(), 2.35, 1e-9);
  EXPECT_TRUE(baseMovesHit(grid, at, -0.04, -M_PI / 2, kBaseBox, 0.02));
  // Forwards 0.5 m first, the same turn swings the back clear of it.
  EXPECT_FALSE(baseMovesHit(grid, at, 0.5, -M_PI / 2, kBaseBox, 0.02));
  // A line-up alone towards two cells (x 2.1-2.3, y 2.1-2.2) within the side's 0.195 m (with the
  // margin) to the left: short of them it passes, on past x = 2.1 the box's side meets them.
  const auto row = gridWith({Eigen::Vector2d(2.1, 2.19), Eigen::Vector2d(2.2, 2.19)});
  EXPECT_FALSE(baseMovesHit(row, {1.3, 2.0, 0.0}, 0.1, 0.0, kBaseBox, 0.02));
  EXPECT_TRUE(baseMovesHit(row, {1.3, 2.0, 0.0}, 0.8, 0.0, kBaseBox, 0.02));
  // Where the box meets a cell already, nothing can be told.
  EXPECT_FALSE(baseMovesHit(row, {2.15, 2.0, 0.0}, 0.1, -M_PI / 2, kBaseBox, 0.02));
}

TEST(DriveSweep, ADiagonalThroughAPassageClearsWallsTheBoxPassesAndMeetsOnesItSweeps) {
  // Walls along x at y = 1.6-1.7 and y = 2.2-2.3 (a 0.5 m passage, centre y = 1.95), from x = 1.0
  // to 3.0. The box is 0.37 m wide with a 2 cm margin: 6.5 cm to spare each side at the centre.
  std::vector<Eigen::Vector2d> walls;
  for (double x = 1.05; x < 3.0; x += 0.1) walls.insert(walls.end(), {{x, 1.65}, {x, 2.25}});
  const auto grid = gridWith(walls);
  EXPECT_FALSE(driveSweepHits(grid, {1.2, 1.95}, {2.8, 1.95}, kBaseBox, 0.02)) << "straight along the middle";
  // A 6 cm shift over 1.6 m turns the box by 2.1 degrees: its back corners swing 1.1 cm out,
  // within the 2 cm left at the start (y 1.92: the box's lower side at 1.725, the wall's at 1.7).
  EXPECT_FALSE(driveSweepHits(grid, {1.2, 1.92}, {2.8, 1.98}, kBaseBox, 0.02));
  // 5 cm lower at the start, the back corner meets the wall.
  EXPECT_TRUE(driveSweepHits(grid, {1.2, 1.87}, {2.8, 1.93}, kBaseBox, 0.02));
  // 0.5 m over 1.6 m: the box's side meets the wall.
  const auto hit = driveSweepHits(grid, {1.2, 1.75}, {2.8, 2.15}, kBaseBox, 0.02);
  ASSERT_TRUE(hit);
  EXPECT_TRUE(std::abs(hit->y() - 1.65) < 0.06 || std::abs(hit->y() - 2.25) < 0.06) << hit->transpose();
  // The box's back with its margin (0.31 m behind base_link) starts 9 cm beyond a cell behind the
  // start: clear; the front (9 cm ahead) ends over a cell 5 cm beyond the end: met.
  const auto behind = gridWith({{0.75, 1.95}});
  EXPECT_FALSE(driveSweepHits(behind, {1.2, 1.95}, {2.0, 1.95}, kBaseBox, 0.02));
  const auto ahead = gridWith({{2.05, 1.95}});
  EXPECT_TRUE(driveSweepHits(ahead, {1.2, 1.95}, {2.0, 1.95}, kBaseBox, 0.02));
}

// Parked facing -y in a corner: a sofa's side 0.25-0.35 m to the arm side (-x of the map here),
// its end at y = 2.4, and a wall 0.45 m ahead. The path leaves to the north-east, behind the base.
struct Corner {
  Eigen::Vector2d pivot{2.05, 2.05};
  double yaw = -M_PI / 2;
  Eigen::Vector2d toward{2.6, 3.0};
  std::vector<Eigen::Vector2d> cells;
  Corner() {
    for (double y = 1.65; y < 2.4; y += 0.1) cells.push_back({1.75, y});
    for (double x = 1.05; x < 3.0; x += 0.1) cells.push_back({x, 1.55});
  }
};

TEST(BackOut, FromACornerItBacksOutUntilTheTurnTowardsThePathIsClear) {
  const Corner c;
  const auto grid = gridWith(c.cells);
  const double turn = angleDiff(std::atan2(c.toward.y() - c.pivot.y(), c.toward.x() - c.pivot.x()), c.yaw);
  ASSERT_TRUE(turnSweepHitsBy(grid, c.pivot, c.yaw, turn, kBaseBox, 0.03)) << "the short way round meets the sofa";
  ASSERT_TRUE(turnSweepHitsBy(grid, c.pivot, c.yaw, turn - 2 * M_PI, kBaseBox, 0.03)) << "the long way the wall";
  const auto out = backOutForTurn(grid, Pose2D{c.pivot.x(), c.pivot.y(), c.yaw}, c.toward, kBaseBox, 0.03, 0.15);
  ASSERT_TRUE(out);
  EXPECT_EQ(out->turn_rad, 0.0) << "straight back along the sofa is free";
  // From there a turn towards the path is clear, and from 0.1 m less it is not (the shortest move).
  auto clearFrom = [&](double back) {
    const Eigen::Vector2d p = c.pivot - back * Eigen::Vector2d(std::cos(c.yaw), std::sin(c.yaw));
    const double t = angleDiff(std::atan2(c.toward.y() - p.y(), c.toward.x() - p.x()), c.yaw);
    return !turnSweepHitsBy(grid, p, c.yaw, t, kBaseBox, 0.03) ||
           !turnSweepHitsBy(grid, p, c.yaw, t > 0 ? t - 2 * M_PI : t + 2 * M_PI, kBaseBox, 0.03);
  };
  EXPECT_TRUE(clearFrom(out->back_m)) << out->back_m;
  EXPECT_FALSE(clearFrom(out->back_m - 0.1)) << out->back_m;
  // The back corner must pass the sofa's end (y = 2.4) by its 0.34 m reach: not less than 0.5 m back.
  EXPECT_GE(out->back_m, 0.5);
  EXPECT_LE(out->back_m, 1.0 + 1e-9);
}

TEST(BackOut, NoneWhereTheTurnIsClearOrEverythingIsBlocked) {
  const Corner c;
  const Pose2D parked{c.pivot.x(), c.pivot.y(), c.yaw};
  // Open floor: the turn is clear already.
  EXPECT_FALSE(backOutForTurn(gridWith({}), parked, c.toward, kBaseBox, 0.03, 0.15));
  // The path straight ahead: nothing to turn.
  EXPECT_FALSE(backOutForTurn(gridWith(c.cells), parked, c.pivot + Eigen::Vector2d(0, -0.3), kBaseBox, 0.03, 0.15));
  // Boxed in: a chair right behind and the walls round the corner -- no escape, not a wrong one.
  std::vector<Eigen::Vector2d> boxed = c.cells;
  for (double x = 1.75; x < 2.5; x += 0.1) boxed.push_back({x, 2.45});
  for (double y = 1.65; y < 2.5; y += 0.1) boxed.push_back({2.45, y});
  EXPECT_FALSE(backOutForTurn(gridWith(boxed), parked, c.toward, kBaseBox, 0.03, 0.15));
}

/// The poses a base passes driving east from the origin for `drive_m` (5 cm apart), then turning
/// in place there by `turn_rad` (0.15 rad apart).
std::vector<Pose2D> driveThenTurn(double drive_m, double turn_rad) {
  std::vector<Pose2D> poses;
  for (double x = 0; x <= drive_m + 1e-9; x += 0.05) poses.push_back({x, 0, 0});
  const int steps = static_cast<int>(std::ceil(std::abs(turn_rad) / 0.15));
  for (int k = 1; k <= steps; ++k) poses.push_back({poses.back().x, 0, wrapAngle(turn_rad * k / steps)});
  return poses;
}

TEST(Retrace, TheTurnIsTurnedBackTheWayItWasTurnedThenTheDriveDrivenBackwards) {
  // Turned 3.5 rad anticlockwise at the end (the long way round, where the short one was
  // blocked), and 0.04 rad more since: back is 3.54 rad clockwise (the short way, 2.74 rad the
  // other way round, would swing the box where it never went), then 0.3 m backwards facing east.
  const std::vector<Pose2D> poses = driveThenTurn(0.5, 3.5);
  const std::vector<BaseMove> moves = retraceMoves(poses, wrapAngle(3.5 + 0.04), 0.3);
  ASSERT_GE(moves.size(), 2u);
  double turned = 0;
  std::size_t k = 0;
  for (; k < moves.size() && moves[k].turn; ++k) {
    EXPECT_LT(moves[k].value, 0) << k;
    turned += moves[k].value;
  }
  EXPECT_NEAR(turned, -3.54, 1e-6);
  ASSERT_EQ(k + 1, moves.size()) << "one drive, merged";
  EXPECT_FALSE(moves[k].turn);
  EXPECT_NEAR(moves[k].value, -0.3, 1e-6);
}

TEST(Retrace, DrivesRoundACornerAreUndoneCornerByCornerAndNothingIsLeftToUndoAtTheStart) {
  // East 0.2 m, then north 0.2 m (a corner turned in place): back south facing north, turn back
  // to east, back west.
  std::vector<Pose2D> poses = driveThenTurn(0.2, M_PI / 2);
  for (double y = 0.05; y <= 0.2 + 1e-9; y += 0.05) poses.push_back({0.2, y, M_PI / 2});
  const std::vector<BaseMove> moves = retraceMoves(poses, M_PI / 2, 1.0);
  ASSERT_GE(moves.size(), 3u);
  EXPECT_FALSE(moves.front().turn);
  EXPECT_NEAR(moves.front().value, -0.2, 1e-6);
  double turned = 0, driven = 0;
  for (std::size_t k = 1; k + 1 < moves.size(); ++k) {
    EXPECT_TRUE(moves[k].turn) << k;
    turned += moves[k].value;
  }
  EXPECT_NEAR(turned, -M_PI / 2, 1e-6);
  EXPECT_NEAR(moves.back().value, -0.2, 1e-6);
  for (const BaseMove& m : moves) driven += m.turn ? 0 : -m.value;
  EXPECT_NEAR(driven, 0.4, 1e-6) << "stops at the first pose";
  EXPECT_TRUE(retraceMoves({poses.front()}, 0, 1.0).empty());
}

TEST(PlannedTurn, AHalfTurnGoesTheWayItWasPlannedFromAHeadingEitherSideOfIt) {
  // Planned anticlockwise from -2.03 to 1.11 (pi): from 0.05 rad clockwise of the start the short
  // way is clockwise (-3.09), so the turn is the long way (+3.19); from 0.05 rad the other side of
  // it, the short way (+3.09).
  EXPECT_NEAR(turnTheWayRound(-2.03 - 0.05, 1.11, M_PI), M_PI + 0.05, 1e-2);
  EXPECT_NEAR(turnTheWayRound(-2.03 + 0.05, 1.11, M_PI), M_PI - 0.05, 1e-2);
  // Clockwise plans stay clockwise; small turns are the short way either way.
  EXPECT_NEAR(turnTheWayRound(-2.03 + 0.05, 1.11, -M_PI), -(M_PI + 0.05), 1e-2);
  EXPECT_NEAR(turnTheWayRound(0.0, 0.3, 0.3), 0.3, 1e-12);
  EXPECT_NEAR(turnTheWayRound(0.0, -2.9, -2.9), -2.9, 1e-12);
}

}  // namespace
}  // namespace okrobot::task
