#pragma once
/// The pick-and-drop state machine (REFERENCE.md section 1 step 10, with recovery): localize ->
/// navigate to the object -> perceive it with the head camera, plan a grasp -> approach, close,
/// verify -> lift, retract, stow -> navigate to the receptacle -> perceive it, compute the drop
/// point -> place, open, retract -> report. The only engine stage that drives a RobotLink.
///
/// Frames: `map` is the map's frame (z up, floor z = 0, the frame of mapping::MapResult);
/// `odom` is the robot's odometry frame. An Alignment relates the two in the plane.
///
/// Expected outcomes (object not found, no path, grasp failed, link lost, canceled ...) come back
/// as a TaskOutcome with a FailCode, never as an exception; only programming errors and bad
/// options throw.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/core/pose2d.h"
#include "engine/core/stop_token.h"

namespace okrobot::mapping {
struct MapResult;
}
namespace okrobot::perception {
class Backend;
class Detector;
}
namespace okrobot::robot {
class RobotLink;
struct RobotState;
}  // namespace okrobot::robot
namespace okrobot::model {
class StretchModel;
}

namespace okrobot::task {

/// Planar rigid transforms between frames (map <- odom). Compose like 2-D isometries.
struct Transform2D {
  double x = 0;
  double y = 0;
  double yaw = 0;

  /// Maps a pose in the source frame into the target frame.
  Pose2D apply(const Pose2D& pose) const;
  /// Maps a point in the source frame into the target frame.
  Eigen::Vector2d apply(const Eigen::Vector2d& point) const;
  Transform2D inverse() const;
  /// (this * other): first `other`, then this.
  Transform2D compose(const Transform2D& other) const;
};

/// The map-to-robot alignment the user gave (two floor points of the map: where the robot stands
/// and a point it faces; or a full pose), tied to the odom pose the robot had when it was given.
struct Alignment {
  Pose2D robot_in_map;    ///< where the user says the robot stands, map frame
  Pose2D robot_in_odom;   ///< the robot's odom pose at that moment
  /// map <- odom implied by the two poses above.
  Transform2D mapFromOdom() const;
};

/// The robot pose in the map from two clicked floor points: stands at `stand`, faces `face`.
/// Throws Error(Code::invalid_argument, field "face") when the points are closer than 5 cm.
Pose2D poseFromTwoPoints(const Eigen::Vector2d& stand, const Eigen::Vector2d& face);

/// The job's phases, in the order they normally run.
enum class Phase : std::uint8_t {
  localizing,
  navigating_to_object,
  perceiving_object,
  grasping,
  lifting,
  navigating_to_receptacle,
  perceiving_receptacle,
  dropping,
  done,
};
/// Stable name ("localizing", "navigating_to_object", ...).
const char* phaseName(Phase phase);

/// Why a job failed (the API's error_code strings).
enum class FailCode : std::uint8_t {
  none,
  object_not_found,
  ambiguous_query,
  no_path,
  unreachable,
  grasp_failed,
  object_dropped,
  drop_failed,
  localization_failed,
  robot_link_lost,
  runstopped,
  not_homed,
  canceled,
  timeout,
  interrupted,
  low_battery,
};
/// Stable name ("object_not_found", ...); "" for none.
const char* failCodeName(FailCode code);

/// A candidate chosen by the user from a query answer: the object is near `center` (map frame).
struct ConfirmedTarget {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d extent = Eigen::Vector3d::Zero();  ///< bounding box size, 0 when unknown
};

/// What to do.
struct PickDropRequest {
  std::string pick;   ///< "blue mug"
  std::string place;  ///< "kitchen sink"
  std::optional<ConfirmedTarget> confirm_pick;   ///< pins the object (skips ambiguity)
  std::optional<ConfirmedTarget> confirm_place;  ///< pins the receptacle
};

/// Safety gates and limits. Timeouts are robot-clock seconds (the simulator's clock when it
/// publishes one).
struct TaskOptions {
  double min_battery_fraction = 0.15;      ///< below: refuse (low_battery); unknown battery passes
  int max_candidates = 3;                  ///< objects tried when the first is not where the map says
  int max_grasp_attempts = 3;              ///< grasps tried per object
  int max_base_poses = 3;                  ///< placements tried per target
  int max_replans = 3;                     ///< base re-plans per navigation leg
  /// The OMPL planner (planning::armPlannerRegistry() name) and its budget for an arm path round
  /// an obstacle that the straight moves to a pre-grasp would hit (`planning.arm`, `planning.arm_time_budget_s`).
  std::string arm_planner = "rrtconnect";
  double arm_plan_budget_s = 1.0;
  double navigate_timeout_s = 180;
  double perceive_timeout_s = 30;
  double grasp_timeout_s = 120;
  double drop_timeout_s = 90;
  double localize_timeout_s = 30;
  /// ICP of head-camera depth against the map: fitness (mean point distance, metres) above this
  /// fails the localisation.
  double icp_max_fitness_m = 0.06;
  bool refine_localization = true;         ///< run ICP at the start and after each navigation leg
  bool update_map = true;                  ///< head-camera frames update the live grid and voxels
  /// The base's footprint radius about base_link (REFERENCE.md section 4: ~0.22 m), checked with
  /// its collision box where a path's turns may meet furniture.
  double base_radius_m = 0.22;
};

/// Every change the job reports: phase, overall progress, distance left on a navigation leg.
struct TaskUpdate {
  Phase phase = Phase::localizing;
  double progress = 0;               ///< 0..1 of the whole job
  double distance_remaining_m = -1;  ///< navigation legs; -1 otherwise
  int attempt = 1;                   ///< 1-based attempt of the current phase
  std::string message;               ///< for people: "driving to the mug (2.3 m left)"
  bool phase_changed = false;        ///< the first update of a phase (persist it)
};

/// What the job planned and did (the API's `plan`).
struct TaskPlan {
  std::optional<Eigen::Vector3d> pick_target;   ///< map frame
  std::optional<Eigen::Vector3d> place_target;  ///< map frame
  std::vector<Pose2D> base_goals;               ///< map frame, in the order they were driven to
  std::vector<Pose2D> path;                     ///< the last planned path, map frame
  struct GraspRecord {
    Eigen::Vector3d center = Eigen::Vector3d::Zero();    ///< map frame
    Eigen::Vector3d approach = Eigen::Vector3d::UnitX(); ///< unit, map frame
    double width = 0;
    double score = 0;
    std::string source;  ///< antipodal|top_down|top_tilted
  };
  std::optional<GraspRecord> grasp;
  std::optional<Eigen::Vector3d> drop_point;    ///< map frame
  /// Localisation refinements: correction applied (metres, radians) and ICP fitness (metres).
  struct Localization {
    double dx = 0, dy = 0, dyaw = 0;
    double fitness_m = 0;
    bool accepted = false;
    Pose2D odom;  ///< the base's odometry pose when the camera looked
    Pose2D map;   ///< where the base then was in the map, by the alignment after this refinement
  };
  std::vector<Localization> localizations;
  /// For ambiguous_query: which query was ambiguous ("pick" or "place") and the candidates a
  /// person can choose from (map frame centres).
  std::string ambiguous;
  std::vector<Eigen::Vector3d> candidates;
};

/// Seconds spent in one phase (robot clock).
struct PhaseTiming {
  Phase phase = Phase::localizing;
  double seconds = 0;
};

/// The end of a job.
struct TaskOutcome {
  bool succeeded = false;
  FailCode code = FailCode::none;
  std::string message;           ///< why, in words, with the numbers
  Phase phase = Phase::done;     ///< the phase it ended in
  int attempts = 0;              ///< recoveries used overall
  TaskPlan plan;
  std::vector<PhaseTiming> timings;
};

/// Everything a job reads. References must outlive the call.
struct TaskContext {
  const mapping::MapResult& map;
  const perception::Backend& perception;
  /// Detector for head-camera frames (the labels backend reads the map's scene ground truth and
  /// the simulator's instance ids); null: the job relies on the map alone for the object and the
  /// receptacle (no re-perception).
  const perception::Detector* head_detector = nullptr;
  robot::RobotLink& robot;
  const model::StretchModel& model;
  Alignment alignment;
};

/// The gate that refuses a job before it starts (runstopped, not_homed, low battery, link down
/// -> robot_link_lost), with a sentence; nullopt when the robot may move.
struct GateFailure {
  FailCode code = FailCode::none;
  std::string message;
};
std::optional<GateFailure> checkGates(const robot::RobotState& state, const TaskOptions& options);

/// Runs one pick-and-drop job to its end on the calling thread (blocking; minutes). `on_update`
/// is called on the calling thread for every phase change and progress tick (cheap, must not
/// throw). On any exit the robot is left stopped (zero velocity, no active goal).
/// Cancelling `stop` ends the job with FailCode::canceled within about a control period.
TaskOutcome runPickDrop(const TaskContext& context, const PickDropRequest& request, const TaskOptions& options,
                        const std::function<void(const TaskUpdate&)>& on_update, const StopToken& stop);

}  // namespace okrobot::task
