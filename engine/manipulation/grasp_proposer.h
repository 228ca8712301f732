#pragma once
/// Grasp proposals from one head-camera frame (REFERENCE.md section 1 step 8): antipodal
/// parallel-jaw candidates on the object's cloud plus HomeRobot's top-down heuristic, kept when the
/// centre projects into the object mask, rescored S - theta^4/10, dropped when the gripper box model
/// collides with the cloud or the reach check refuses; the best one comes back with its waypoints.
/// Pure function of its inputs; thread-safe.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/rgbd_image.h"
#include "engine/manipulation/antipodal.h"
#include "engine/manipulation/grasp.h"
#include "engine/manipulation/grasp_cloud.h"
#include "engine/manipulation/gripper_model.h"

namespace okrobot::manipulation {

/// "Can the arm reach this grasp pose?" The lead wires this to the Stretch IK (engine/model);
/// until then conservativeReach stands in.
using ReachCheck = std::function<bool(const Grasp&)>;

/// Limits of the conservative stand-in reach check (Stretch numbers, REFERENCE.md section 4).
struct ReachLimits {
  double min_height = 0.0;       ///< grasp centre at or above the floor, metres
  double max_height = 1.2;       ///< lift top 1.1 m plus the wrist's drop to the grasp centre, metres
  double max_horizontal = 1.1;   ///< from the robot: arm 0.52 m + base offset + gripper + a small base move
  double max_upward = 0.25;      ///< approach z component at most this: no grasps from below
};

/// A reach check from `robot_position_world` (the head camera's position will do) and `limits`.
ReachCheck conservativeReach(const Eigen::Vector3d& robot_position_world, const ReachLimits& limits = {});

/// Why no grasp came back.
enum class GraspFailure : std::uint8_t {
  none,           ///< a grasp was found
  no_points,      ///< the mask holds no pixel with valid depth (or too few for normals)
  no_candidates,  ///< points, but no antipodal pair and no top-down grasp fits the jaws
  none_in_mask,   ///< no candidate's centre projects into the mask
  all_colliding,  ///< every candidate left in the mask collides with the cloud
  unreachable,    ///< every collision-free candidate is refused by the reach check
};

/// Stable name of a failure ("none", "no_points", ...).
const char* graspFailureName(GraspFailure failure);

/// Options of proposeGrasp.
struct GraspOptions {
  GraspCloudOptions cloud;
  AntipodalOptions antipodal;  ///< max_width is clamped to gripper.max_opening - 2 * open_margin
  GripperModel gripper;
  bool top_down = true;              ///< add HomeRobot's top-down candidates (and their tilted variants)
  /// Approach angles below the horizontal of the top-band candidates, radians: pi/2 is HomeRobot's
  /// straight-down grasp; the others lean toward the robot (for objects under shelves).
  std::vector<double> top_tilts = {1.5707963267948966, 1.0471975511965976, 0.5235987755982988, 0.0};
  double top_band = 0.02;            ///< "highest points": within this of the top, metres
  double top_depth = 0.04;           ///< top-down centre this far below the top (at most half the height)
  double min_clearance = 0.004;      ///< a gripper box nearer than this to a cloud point collides, metres
  int mask_tolerance_px = 1;         ///< the centre's pixel or one this close must be in the mask
  /// S = w_a * antipodality + w_c * clearance + w_f * fit + w_e * enclosure (weights sum to 1).
  /// Enclosure: of the object points in the fingers' plane, the fraction between the fingers and
  /// behind their tips (a deep grasp, not a pinch of the near edge).
  double weight_antipodal = 0.45;
  double weight_clearance = 0.25;
  double weight_fit = 0.15;
  double weight_enclosure = 0.15;
  ReachCheck reach;                  ///< empty: conservativeReach from the camera position
  int keep = 10;                     ///< survivors returned in `ranked`
};

/// What proposeGrasp found.
struct GraspResult {
  bool found = false;
  GraspFailure reason = GraspFailure::none;
  std::string message;               ///< a sentence for people when !found
  Grasp best;                        ///< valid when found
  std::vector<Grasp> ranked;         ///< survivors, best rescored first (at most options.keep)
  int object_points = 0;             ///< points with normals on the object
  int candidates = 0;                ///< candidates proposed (antipodal + top-down)
  int in_mask = 0;                   ///< ... whose centre projects into the mask
  int collision_free = 0;            ///< ... of those, not colliding
  int reachable = 0;                 ///< ... of those, reachable
};

/// Propose and choose a grasp for the object under `mask` (one byte per depth pixel, nonzero =
/// object) in `image`. Throws Error(invalid_argument) on mismatched sizes; every expected failure
/// is a result with a reason.
GraspResult proposeGrasp(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                         const GraspOptions& options = {});

/// The same on a prepared cloud (tests, or a caller that already has one). `image` supplies the
/// intrinsics and pose for the mask projection.
GraspResult proposeGrasp(const GraspCloud& cloud, const RgbdImage& image,
                         const std::vector<std::uint8_t>& mask, const GraspOptions& options = {});

/// Top-down candidates (HomeRobot's heuristic) over the highest points of `object` (world, z up):
/// closing along the minor and the major horizontal axis of the top band, centre under the band's
/// middle, `top_depth` below the top but at least `min_tip_height` above the lowest object point.
/// One grasp per axis and tilt: the approach leaves the vertical toward `toward_object` (the
/// camera-to-object direction) by `tilts` (radians below the horizontal: pi/2 = straight down).
/// A band over 12 cm long whose major axis runs within 60 degrees of the view also gets the
/// minor-axis grasps a quarter of its length nearer the camera (a remote lying along the arm:
/// a top-down grasp reaches less far than a level one).
std::vector<Grasp> topDownCandidates(const std::vector<Eigen::Vector3d>& object, double top_band,
                                     double top_depth, double max_width, double min_tip_height,
                                     const Eigen::Vector3d& toward_object, const std::vector<double>& tilts);

}  // namespace okrobot::manipulation
