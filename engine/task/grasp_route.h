#pragma once
/// From a grasp proposal to the joints that make it and a way there that the arm check clears:
/// IK for the pre-grasp (the base lines up) and the approach (the base held, or sliding along its
/// x when the approach is not along the arm), a tilted retry for high side grasps, then the order
/// of the arm's moves from its current posture (lift, wrist, arm out; the wrist first; else an
/// OMPL plan round what a move would hit) and the approach, each checked against obstacle points.
/// The task runs it on the robot; `okrobot bench plan` runs the same on rendered views, so the
/// benchmark measures what the robot would do.

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "engine/core/pose2d.h"
#include "engine/core/stop_token.h"
#include "engine/core/rgbd_image.h"
#include "engine/manipulation/grasp.h"
#include "engine/mapping/voxel_map.h"
#include "engine/model/stretch_ik.h"
#include "engine/model/stretch_model.h"
#include "engine/task/arm_motion.h"

namespace okrobot::task {

/// stretch_driver's gripper_aperture command for the usual opening (REFERENCE.md section 4).
inline constexpr double kGripperOpen = 0.5;

/// Options of the router.
struct GraspRouteOptions {
  std::string arm_planner = "rrtconnect";  ///< planning::armPlannerRegistry() name, for routes round obstacles
  double arm_plan_budget_s = 1.0;          ///< per OMPL plan
  /// A plan round an obstacle keeps the arm this far from every point where it can (the moves
  /// themselves keep ArmMotionOptions::margin_m, 2 cm); where it cannot, the usual margin.
  double route_margin_m = 0.04;
  /// Room between each fingertip and the object on the approach (grasp centre and control error).
  double finger_clearance_m = 0.025;
  /// The same room when a finger meets something beside the object on the wider approach (an
  /// apple in a bowl): the jaws opened only just wider than the object.
  double narrow_clearance_m = 0.01;
  /// The base's footprint disc round base_link (a real Stretch's and the sim's), kept clear up to
  /// the head's height when the base moves for a grasp: it cannot pass under a table.
  double footprint_radius_m = 0.21;
  double footprint_top_m = 1.5;
  /// More room ahead of the base when it moves for a grasp (line-up, slides): a map voxel's mean
  /// lies up to half its 5 cm from the surface, and localisation is a few centimetres off.
  double sweep_margin_m = 0.05;
};

/// Joint targets of one grasp: the base motion, then lift/arm/wrist per approach waypoint.
struct GraspPlan {
  double base_translation = 0;
  double base_rotation = 0;
  std::vector<model::JointValues> waypoints;  ///< p - standoff a, p - 0.08a, p - 0.04a, p
  /// Base x (from the pre-grasp base) at each approach waypoint after the first, when the
  /// approach is not along the arm and the base slides with it; empty: the base is held still.
  std::vector<double> slide;
  /// How the arm gets from its posture to the pre-grasp: these moves in turn, or (when not empty)
  /// along `planned`, an OMPL path round an obstacle.
  std::vector<ArmMove> to_pre;
  std::vector<model::JointValues> planned;
  /// The gripper opens this far for the approach: the object's width and a margin each side,
  /// not wide open (open fingers sweep 11 cm each side, into the board the object stands on).
  double aperture = kGripperOpen;
  /// How far back along the approach the pre-grasp stands (metres).
  double standoff = 0.20;
  /// Set by GraspRouter::route when the pre-grasp itself is in collision (no way round can end there).
  bool pre_grasp_blocked = false;
};

/// A grasp (possibly tilted from the proposal) and its joint plan.
struct SolvedGrasp {
  manipulation::Grasp grasp;
  GraspPlan plan;
};

/// The grasp chosen among ranked proposals, or why none was.
struct ChosenGrasp {
  std::optional<SolvedGrasp> chosen;
  std::string blocked;  ///< why the first reachable grasp's route was refused (empty: none reachable)
};

/// Holds IK solvers for the model (which must outlive it). Not for use from several threads at
/// once (lastIkFailure).
class GraspRouter {
 public:
  explicit GraspRouter(const model::StretchModel& model, GraspRouteOptions options = {});

  /// The grasp's joint plan with the base at T_base_world (`world`: any fixed frame the grasp is
  /// in, the task's odom); for a side grasp above what the level gripper reaches (a high shelf),
  /// the same grasp tilted up about its jaw axis, in 0.15 rad steps; for a top-down grasp out of
  /// reach (too far, or its pre-grasp above the lift's top), the same grasp leaning towards the
  /// robot about its jaw axis, 0.3 to 0.9 rad, else tipped straight outward with its jaw axis
  /// within 0.25 rad of level (a remote lying across the arm's line). nullopt when IK cannot
  /// reach it; lastIkFailure() says why.
  std::optional<SolvedGrasp> solve(const manipulation::Grasp& grasp, const Eigen::Isometry3d& T_base_world) const;

  /// Orders the arm's moves from `current` (the arm is first drawn in, the gripper set to the
  /// plan's aperture) to the plan's pre-grasp so that none hits `obstacles_world`, then checks
  /// the base's line-up and slides and the approach. Fills plan.to_pre (or plan.planned);
  /// returns empty when clear, else why not, in words. `plan_round` false: no OMPL plan where
  /// the ordered moves are blocked (refused instead).
  std::string route(GraspPlan& plan, const std::vector<Eigen::Vector3d>& obstacles_world,
                    const Eigen::Isometry3d& T_base_world, const model::JointValues& current,
                    const StopToken& stop, bool plan_round = true) const;

  /// The first of the eight ranked from index `first` whose moves reach the pre-grasp directly
  /// (in turn, no OMPL plan); else the first of `ranked`, from `first` on, that IK reaches and
  /// whose route is clear (a leant top-down grasp whose route is blocked leant further first; one
  /// whose approach meets a finger with the jaws opened narrow_clearance_m wider than the object
  /// each side; one whose pre-grasp itself meets something with the pre-grasp 0.12, then 0.10 m
  /// back instead of 0.20); when
  /// none is, the first three side grasps from `first` tilted down about their jaw axis by 0.3,
  /// then 0.5 rad (the wrist passes over the board the object stands on).
  ChosenGrasp choose(const std::vector<manipulation::Grasp>& ranked, std::size_t first,
                     const std::vector<Eigen::Vector3d>& obstacles_world, const Eigen::Isometry3d& T_base_world,
                     const model::JointValues& current, const StopToken& stop) const;

  /// The first obstacle point (world) that the base's box (the model's base_link box, grown
  /// 1 cm) or its footprint disc (+1 cm, up to footprint_top_m) meets when the base moves along
  /// its x from `lo` to `hi` metres of the frame T_base_world (and sweep_margin_m further on the
  /// side it moves to); points inside the box or the disc
  /// where it stands are not counted (noise, the robot itself).
  std::optional<Eigen::Vector3d> baseSweepHits(const std::vector<Eigen::Vector3d>& obstacles_world,
                                               const Eigen::Isometry3d& T_base_world, double lo, double hi) const;

  /// Why the last solve() found no IK solution (empty before any failure).
  std::string lastIkFailure() const;
  /// How far beyond the arm's reach that failure's target lay (0: it was not too far). For a
  /// grasp too far away, how much nearer the base must bring it for IK to reach all its waypoints
  /// in the grasp's orientation (IK's own residual trades position for orientation and says 3 cm
  /// where the gripper pointing down falls 17 cm short); searched on the first call after a failure.
  double lastIkBeyond() const;
  /// base_link's collision box, grown 1 cm, in base_link's frame (empty: none in the model).
  const Eigen::AlignedBox3d& baseBox() const noexcept { return base_box_; }

 private:
  /// The top-down grasp `g` leant towards the robot by the least of kLeans above `more_than`
  /// radians that IK reaches.
  std::optional<SolvedGrasp> solveLeaning(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world,
                                          double more_than) const;
  /// The top-down grasp `g` tipped straight outward, about the horizontal line across the line
  /// from the robot to it, by the least of kTips that IK reaches with the jaw axis near level.
  std::optional<SolvedGrasp> solveTipped(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world) const;
  /// The plan of `g` as it is, its pre-grasp the first of `standoffs` (metres back along the
  /// approach) that IK reaches.
  std::optional<GraspPlan> solveLevel(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world,
                                      std::span<const double> standoffs) const;
  std::optional<GraspPlan> solveLevel(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world) const;

  const model::StretchModel& model_;
  GraspRouteOptions options_;
  model::StretchIk ik_;
  model::StretchIk locked_ik_;
  model::StretchIk sliding_ik_;  ///< the base may translate along its x, not turn
  Eigen::Matrix3d body_to_grasp_center_;
  Eigen::AlignedBox3d base_box_;  ///< base_link's collision box, grown 1 cm (empty: none in the model)
  /// Why the last IK request failed: IK's message, its residual beyond the arm, and where a
  /// waypoint was too far, the grasp and base pose (and, once searched, how much nearer it must be).
  struct IkFailure {
    std::string message;
    double beyond_m = 0;
    std::optional<std::pair<manipulation::Grasp, Eigen::Isometry3d>> far;
    std::string where;     ///< the waypoint too far ("pre-grasp", "approach waypoint 2")
    std::string far_note;  ///< which variant `far` is ("", "tipped 0.25 rad")
  };
  mutable IkFailure last_failure_;
  mutable std::optional<double> far_shortfall_;  ///< the search's answer for last_failure_.far
};

/// Obstacle points (world frame) round an object for checking the arm's motions: the head
/// camera's frame of it without the object's own pixels (the mask grown 2 px), a sheet of points
/// under the object standing for the support the camera does not see, and the map's voxels within
/// 1.5 m of `base_xy` except those the camera sees through now (the frame's depth there lies well
/// beyond them: the object's own voxels where the map put it a few centimetres off, something
/// moved since the scan); nothing in the object's box (from its mask shrunk 2 px, grown 3 cm
/// sideways and up; 6 cm for the map's voxels, which come through the localisation) or on the floor,
/// and no map voxel that is a surface's depth noise (a few points over a voxel with twenty
/// times more).
/// `T_world_map` places the map's voxels in the image's world frame.
std::vector<Eigen::Vector3d> graspObstacles(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                                            const mapping::VoxelMap& voxels, const Eigen::Isometry3d& T_world_map,
                                            const Eigen::Vector2d& base_xy);

/// How the fingers hold an object once they closed on it: the wrist (yaw, pitch, roll) and the
/// centre the camera saw of the object, in link_grasp_center's frame. The object hangs from the
/// fingers as it was picked and moves with them.
struct HeldObject {
  std::array<double, 3> wrist{};
  Eigen::Vector3d center_in_grip = Eigen::Vector3d::Zero();
};

/// IK for letting go over `point_base` (base_link; the height is the grasp centre's), the ways
/// that reach in the order to try them. Holding something: first with the wrist pitched and rolled
/// as it picked it, so the object hangs as it stood (a bottle picked from above and let go with
/// the gripper level swings a bottle's length), the wrist's yaw as picked, then pointing along the
/// arm; then any wrist. Each is aimed so the object's centre, not the fingers, comes over the point
/// (across the floor). Last, and alone when holding nothing known, position-only IK at the point.
/// Empty when none reaches. `current`: the joints now (those IK does not set).
std::vector<model::IkSolution> dropSolutions(const model::StretchModel& model, const model::StretchIk& ik,
                                             const Eigen::Vector3d& point_base,
                                             const std::optional<HeldObject>& held,
                                             const model::JointValues& current);

/// The frame of a pose on the floor (x, y, yaw) as a 3-D transform: a turn about z, then the
/// shift (a base on the floor in odom, the base after a line-up in the base before it).
Eigen::Isometry3d planarPose(const Pose2D& pose);

/// Lift, arm and wrist targets of `joints` (the joints the task's moves send).
std::vector<std::pair<std::string, double>> jointTargets(const model::JointValues& joints);

}  // namespace okrobot::task
