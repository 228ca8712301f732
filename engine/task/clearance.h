#pragma once
/// Straight-line clearance through the map's voxels: is the arm's line from the base to an object
/// free of shelves and walls, and does the head camera see the object from there? Base placement
/// (REFERENCE step 6) scores distance and obstacle clearance on the 2-D grid only, so it happily
/// puts the base beside a bookcase's side panel, from where the arm would extend through the panel
/// and the camera sees the panel instead of the book. These checks rank such placements last.

#include <cstdint>
#include <optional>
#include <vector>
#include <unordered_set>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/pose2d.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/mapping/voxel_map.h"

namespace okrobot::task {

/// The integer key of the voxel, `size` metres a side, that holds `p` (map frame): unique for
/// +-52 km at 5 cm.
std::int64_t voxelKey(const Eigen::Vector3d& p, double size);

/// Occupied voxels of a map (any voxel with a point), looked up by their integer key.
class VoxelOccupancy {
 public:
  explicit VoxelOccupancy(const mapping::VoxelMap& map);

  bool occupied(const Eigen::Vector3d& p) const;

  /// Occupied voxels met along the segment a -> b (sampled every half voxel, each voxel counted
  /// once), not counting those whose centre lies inside `ignore`.
  int blockedAlong(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::AlignedBox3d& ignore) const;

 private:
  std::int64_t keyOf(const Eigen::Vector3d& p) const { return voxelKey(p, size_); }

  double size_;
  std::unordered_set<std::int64_t> keys_;
};

/// Where the Stretch's arm and head camera are, relative to base_link (metres).
struct ReachGeometry {
  double arm_x_m = 0;          ///< x of the arm's line of extension
  double arm_start_y_m = -0.2; ///< y where the retracted arm ends (the arm extends along -y)
  Eigen::Vector3d camera_base = Eigen::Vector3d(0, 0, 1.3);  ///< head camera
};

/// What a base pose offers for reaching `object` (map frame box).
struct ReachView {
  int arm_blocked = 0;     ///< occupied voxels on the best arm line (centre height or over the top)
  int camera_blocked = 0;  ///< occupied voxels between the camera and the object's centre
  /// At most `tolerance` voxels on each line. A 5 cm panel crossed square-on is one voxel, so the
  /// default is none; placements that are not clear are only ranked later, never refused.
  bool clear(int tolerance = 0) const noexcept { return arm_blocked <= tolerance && camera_blocked <= tolerance; }
};

ReachView reachView(const VoxelOccupancy& occupancy, const Pose2D& base_map, const Eigen::AlignedBox3d& object,
                    const ReachGeometry& geometry = {});

/// Whether the base's footprint box (base frame, metres), grown by `margin`, meets an obstacle
/// cell of `grid` while the base turns in place at `pivot` from `yaw_from` to `yaw_to` the short
/// way round (as BaseController turns). The box sits behind base_link, so a turn swings its back
/// corners through 0.33 m where the path only kept its centre clear by the grid's inflation.
/// Returns the centre of a cell it meets, if any.
std::optional<Eigen::Vector2d> turnSweepHits(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& pivot,
                                             double yaw_from, double yaw_to, const Eigen::AlignedBox2d& footprint,
                                             double margin);
/// The same for a turn by `turn_rad` (signed, either way round, up to a full turn).
std::optional<Eigen::Vector2d> turnSweepHitsBy(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& pivot,
                                               double yaw_from, double turn_rad, const Eigen::AlignedBox2d& footprint,
                                               double margin);

/// Where the footprint box (grown by `margin`) of a base at `at` (the grid's frame) meets an
/// obstacle cell as the base moves `translation` metres along its heading (forwards or back, in
/// 2 cm steps), then turns in place by `turn_rad`: the centre of a cell it meets, or nullopt when
/// clear, or when the box meets one where it stands already (parked close: the grid cannot tell
/// which moves would make it worse). For the small base moves of a grasp's or a drop's IK.
std::optional<Eigen::Vector2d> baseMovesHit(const mapping::ObstacleGrid& grid, const Pose2D& at, double translation,
                                            double turn_rad, const Eigen::AlignedBox2d& footprint, double margin);

/// Whether the footprint box (grown by `margin`), heading from `from` to `to`, meets an obstacle
/// cell of `grid` while the base drives straight between them. Returns the centre of a cell it
/// meets, if any.
std::optional<Eigen::Vector2d> driveSweepHits(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& from,
                                              const Eigen::Vector2d& to, const Eigen::AlignedBox2d& footprint,
                                              double margin);

/// A way out of a spot where the base cannot turn: a turn in place, then a straight move backwards.
struct BackOut {
  double turn_rad = 0;  ///< signed, 0 for none
  double back_m = 0;    ///< > 0
};

/// The base drives forwards only and parks beside furniture; in a corner (furniture on the arm
/// side, a wall ahead) its turn in place at `pose` towards `toward` may swing the footprint box
/// (grown by `margin`) into an obstacle cell both ways round. Then this finds the escape with the
/// smallest turn first (none, then pi/8 steps either way up to half a turn), and for it the
/// shortest move back (0.1 m steps up to `max_back_m`), after which one of the two turns towards
/// `toward` is clear. The escape itself is checked without the margin, its move backwards only
/// over the region behind the box with the sides half a cell in: parked, the box may lie within
/// a cell's blur of the furniture it slides along. nullopt when the turn is clear already
/// (or smaller than `min_turn_rad`, which the follower drives through) or nothing works.
std::optional<BackOut> backOutForTurn(const mapping::ObstacleGrid& grid, const Pose2D& pose,
                                      const Eigen::Vector2d& toward, const Eigen::AlignedBox2d& footprint,
                                      double margin, double min_turn_rad, double max_back_m = 1.0);

/// A position-mode base move: a turn in place (radians, signed) or a straight drive (metres,
/// negative backwards).
struct BaseMove {
  bool turn = false;
  double value = 0;
};

/// The moves that take the base back the way it came along `poses` (the poses it passed, oldest
/// first, each a few centimetres or a few degrees on from the last), up to `max_back_m` of
/// driving: each turn in place turned back, each drive driven backwards facing the way it was
/// driven, drives with no turn between them merged. Starts from the last pose's position with
/// the heading `yaw_now` (the base may have been turned a little since). Empty when there is
/// nothing to undo.
std::vector<BaseMove> retraceMoves(const std::vector<Pose2D>& poses, double yaw_now, double max_back_m);

/// The turn in place from `yaw_now` to `yaw_to` (radians, signed) the same way round as `planned`
/// (a planner's turn there, checked that way round): the short way when that is the way, else the
/// long way. A half turn planned anticlockwise stays anticlockwise from a heading a few degrees
/// past it, where the short way would be clockwise.
double turnTheWayRound(double yaw_now, double yaw_to, double planned);

}  // namespace okrobot::task
