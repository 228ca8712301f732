// The pick-and-drop state machine: one Job per run, phases as methods, recoveries as loops with
// limits, failures as an internal Abort that becomes the TaskOutcome at the top.
#include "engine/task/pick_drop.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <cmath>
#include <memory>
#include <sstream>

#include "engine/core/error.h"
#include "engine/manipulation/drop_point.h"
#include "engine/manipulation/grasp_proposer.h"
#include "engine/mapping/map_builder.h"
#include "engine/model/stretch_ik.h"
#include "engine/model/stretch_model.h"
#include "engine/perception/perception.h"
#include "engine/planning/arm_planner.h"
#include "engine/planning/line_of_sight.h"
#include "engine/planning/lattice_planner.h"
#include "engine/planning/path_planner.h"
#include "engine/query/color.h"
#include "engine/query/query.h"
#include "engine/robot/robot_link.h"
#include "engine/task/arm_motion.h"
#include "engine/task/clearance.h"
#include "engine/task/grasp_route.h"
#include "engine/task/live_map.h"
#include "engine/task/localizer.h"
#include "engine/task/plan_preview.h"

namespace okrobot::task {

std::optional<GateFailure> checkGates(const robot::RobotState& state, const TaskOptions& options) {
  if (!state.connected)
    return GateFailure{FailCode::robot_link_lost, "the robot is not connected (no joint_states)"};
  if (state.runstopped) return GateFailure{FailCode::runstopped, "the robot is run-stopped: release the run-stop"};
  if (!state.homed) return GateFailure{FailCode::not_homed, "the robot is not homed: home it first"};
  if (state.battery_percentage >= 0 && state.battery_percentage < options.min_battery_fraction)
    return GateFailure{FailCode::low_battery,
                       "battery at " + std::to_string(static_cast<int>(state.battery_percentage * 100)) +
                           "% is below the " + std::to_string(static_cast<int>(options.min_battery_fraction * 100)) +
                           "% a job needs"};
  return std::nullopt;
}

namespace {

// Gripper commands (stretch_driver's gripper_aperture, REFERENCE.md section 4).
constexpr double kGripperWidest = 0.6;  ///< stretch_driver's gripper_aperture command at fully open
constexpr double kGripperClosed = -0.3;
/// An aperture above this after closing means the fingers stopped on something.
constexpr double kGripperHolding = -0.24;
constexpr double kCarryLift = 0.75;   ///< lift height while driving with an object, metres
constexpr double kStowYaw = 3.0;  ///< wrist yaw that tucks the empty gripper
/// Obstacle inflation the task plans with first: the sim's and a real Stretch's 0.21 m footprint
/// disc plus half a 10 cm cell's diagonal and some localisation error (the map's own 0.2 m lets a
/// free cell's centre lie 0.15 m from a wall's surface).
constexpr double kWideInflation = 0.28;
/// After the base was blocked on the way (a box corner against a wall in a doorway turn): the
/// inflation tried first from then on, for a wider berth.
constexpr double kWiderInflation = 0.36;
/// livePlanner's level for narrow passages (kNarrowInflation), tried after the map's own.
constexpr int kNarrowLevel = 3;
/// In-place turns: the base box's sweep is checked grown by this (the follower passes a corner
/// within 5 cm of it), for turns of at least kDrivenTurn (BaseController's
/// drive_heading_window_rad: smaller turns are driven through).
constexpr double kTurnMargin = 0.03;
/// Head-camera points this near base_link are the robot itself or what it carries: left out of
/// the live grid, which then clears nothing there.
constexpr double kSelfRadius = 0.45;
constexpr double kDrivenTurn = 0.15;
// retraceArrival: the path's poses kept each this far or this much turned, and how far back.
constexpr double kArrivalStep = 0.05;
constexpr double kArrivalTurn = 0.15;
constexpr double kRetraceMax = 0.6;
/// A lattice path's turn in place of more than this (radians) is turned the way the search checked
/// it, in position mode, not left to the follower: BaseController turns the short way round, and
/// from a pose a few degrees off the planned one a half turn goes the other way (seed 4's base
/// swung its box into a refrigerator that the search's way round cleared).
constexpr double kPlannedTurn = 2.6;
/// The box lattice's positions per 10 cm cell along each axis (5 cm apart).
constexpr int kSubdivision = 2;
/// A step backwards costs this many forward ones (the head camera looks ahead).
constexpr double kReverseCost = 3.0;
/// A base wedged by its disc leaves on its box alone within this of where it stands (metres).
constexpr double kBoxOnlyNearStart = 0.4;
/// A base stopped again within this distance (metres) of where it was stopped before on the same
/// leg is not sent that way a third time.
constexpr double kSameBlock = 0.25;
/// An instance the head camera sees farther than this from where the object is expected is not it.
constexpr double kSeenMaxDistance = 0.6;
/// The object found once, seen again: this near where it was (a failed grasp may push it).
constexpr double kRefindMaxDistance = 0.25;
/// Choosing among instances of the object word seen round where it is expected, a full match of
/// the colour the request names counts as this much nearer (metres): "the white bowl" is not the
/// bowl beside it that the map's candidate centre happens to lie closer to.
constexpr double kColorMetres = 0.5;
/// ... and one whose colour fits the word less than this is not it (the labels backend's green mug
/// 0.5 m from where the yellow one should be scores 0.06, the yellow one 0.99).
constexpr double kMinColorMatch = 0.25;
constexpr double kArmSpareExtension = 0.40;  ///< placements needing at most this arm (of 0.52 m) come first
constexpr double kArmMaxExtension = 0.52;    ///< the arm's full extension
/// A stand tried after every grasp was blocked from another lies at least this far from it
/// (metres): the next placement in the score's order is the next cell over, blocked alike.
constexpr double kOtherStandDistance = 0.25;
/// A stand taken because a grasp lay beyond the arm needs the arm out by this much less again.
constexpr double kReachMargin = 0.03;
/// How far beyond half the grasp's width from its centre the held object's points may lie.
constexpr double kHeldSlack = 0.015;
/// A drop is made this far over the receptacle's top (REFERENCE step 9), lower where the arm
/// cannot get that high (dropHeight).
constexpr double kDropClearance = 0.2;

/// How a job ends early: a code and a sentence. Thrown inside the Job, caught at its top.
struct Abort {
  FailCode code;
  std::string message;
};

std::string fmt(double value, int precision = 2) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << value;
  return s.str();
}

/// "the mug" for "mug", "the green mug" as it is (messages read "dropped the mug at the sink").
std::string withArticle(const std::string& text) {
  return text.rfind("the ", 0) == 0 || text.rfind("a ", 0) == 0 ? text : "the " + text;
}

/// Progress of the whole job at the start of each phase (the rest of the phase fills the gap).
double phaseStart(Phase phase) {
  switch (phase) {
    case Phase::localizing: return 0.0;
    case Phase::navigating_to_object: return 0.05;
    case Phase::perceiving_object: return 0.35;
    case Phase::grasping: return 0.40;
    case Phase::lifting: return 0.55;
    case Phase::navigating_to_receptacle: return 0.60;
    case Phase::perceiving_receptacle: return 0.85;
    case Phase::dropping: return 0.88;
    case Phase::done: return 1.0;
  }
  return 0;
}

double phaseEnd(Phase phase) {
  return phase == Phase::done ? 1.0 : phaseStart(static_cast<Phase>(static_cast<int>(phase) + 1));
}

/// A target the job works towards: the map's idea of where the thing is.
struct Target {
  Eigen::Vector3d center_map = Eigen::Vector3d::Zero();
  Eigen::Vector3d min_map = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_map = Eigen::Vector3d::Zero();
  Eigen::AlignedBox3d box() const { return {min_map, max_map}; }
  /// It answers the query as well as the first candidate (answersAlike): where the first has
  /// nowhere to stand, this one is the object meant too.
  bool alike = false;
  /// The camera takes an instance this far from center_map (metres) for it.
  double look_radius = kSeenMaxDistance;
  /// Not an object of the map but the top of the relation's anchor ("on the dresser"), where the
  /// map holds none (too few of its points in the scan): the camera looks for it there.
  bool on_anchor = false;
};

class Job {
 public:
  Job(const TaskContext& context, const PickDropRequest& request, const TaskOptions& options,
      const std::function<void(const TaskUpdate&)>& on_update, const StopToken& stop)
      : ctx_(context),
        request_(request),
        options_(options),
        on_update_(on_update),
        stop_(stop),
        ik_(context.model),
        router_(context.model, {.arm_planner = options.arm_planner, .arm_plan_budget_s = options.arm_plan_budget_s}),
        map_from_odom_(context.alignment.mapFromOdom()),
        live_(context.map.grid, liveOptions(context.map)) {}

  TaskOutcome run() {
    const double started = ctx_.robot.clockNow();
    phase_started_ = started;
    try {
      execute();
      outcome_.succeeded = true;
      outcome_.phase = Phase::done;
      outcome_.message = "dropped " + withArticle(request_.pick) + " at " + withArticle(request_.place);
      closePhase();
      report(Phase::done, 1.0, -1, "done");
    } catch (const Abort& abort) {
      fail(abort.code, abort.message);
    } catch (const Error& error) {
      fail(codeFor(error.code()), error.what());
    }
    safeStop();
    return outcome_;
  }

 private:
  // ------------------------------------------------------------------ the phases
  void execute() {
    if (const auto gate = checkGates(ctx_.robot.state(), options_)) throw Abort{gate->code, gate->message};
    const perception::TextEncoder* encoder = ctx_.perception.textEncoder();
    if (!encoder || ctx_.map.voxels.embedding_dim == 0)
      throw Abort{FailCode::object_not_found, "the map has no semantic features (geometry-only backend)"};

    enter(Phase::localizing);
    // The queries first: a job that cannot know what to pick or where to put it fails before moving.
    std::vector<Target> pick_targets = resolve(request_.pick, request_.confirm_pick, *encoder, true);
    std::vector<Target> place_targets = resolve(request_.place, request_.confirm_place, *encoder, false);
    outcome_.plan.place_target = place_targets.front().center_map;
    localize();

    bool holding = false;
    std::string last_reason;
    // Why each earlier candidate failed, for the final message ("the first bottle: ...").
    std::string earlier;
    for (std::size_t k = 0; k < pick_targets.size() && !holding; ++k) {
      if (k > 0) {
        // The next candidate is for an object that is not where the map says. One that was seen
        // and could not be reached or grasped is still the object meant: another one that looks
        // like it is not ("the bottle on the shelf" is not the bottle on the table). Except where
        // the words fit both ("the toy near the remote", two toys near it) and the first has
        // nowhere to stand within the arm's reach (mid-bed).
        const bool nowhere = last_reason.find("unreachable (target_out_of_reach") != std::string::npos ||
                             last_reason.find("unreachable (no_free_cell_near_target") != std::string::npos;
        if (last_reason.find("not where the map says") == std::string::npos && !(nowhere && pick_targets[k].alike))
          break;
        ++outcome_.attempts;
        earlier += (earlier.empty() ? "" : "; ") + std::string("candidate ") + std::to_string(k) + " at (" +
                   fmt(pick_targets[k - 1].center_map.x()) + ", " + fmt(pick_targets[k - 1].center_map.y()) +
                   "): " + last_reason;
      }
      Target target = pick_targets[k];
      never_seen_ = false;
      outcome_.plan.pick_target = target.center_map;
      // Another base pose when no grasp can be reached or every grasp's arm motion is blocked
      // from the first one.
      int pose = 0;
      blocked_stands_.clear();
      double any_nearer_arm = -1;  // the arm a stand must need to be nearer at all (the second try)
      for (int stand = 0; stand < 2 && !holding; ++stand) {
        if (stand > 0) {
          const bool unreached = last_reason.find("unreachable") != std::string::npos && unreached_grasp_;
          if (!unreached && !cloud_blocked_) break;
          ++outcome_.attempts;
          // Beyond the arm from where it stood: the nearest other stand (the placement score
          // trades distance for clearance, by 10 cm at a cell beside the bed) from which the
          // target needs the arm out by the shortfall (and kReachMargin) less; blocked motions:
          // the next placement in the score's order.
          if (unreached && unreached_beyond_ > 0) {
            const Pose2D stood = robotInMap();
            model::IkRequest request;
            request.position = planarPose(stood).inverse() * target.center_map;
            const model::IkSolution here = ik_.solve(request);
            const double arm_here = here.ok() && here.joints.count("joint_arm") ? here.joints.at("joint_arm") : kArmMaxExtension;
            near_stand_ = NearStand{Eigen::Vector2d(stood.x, stood.y), arm_here - unreached_beyond_ - kReachMargin};
            any_nearer_arm = arm_here - kReachMargin;
            pose = 0;
          } else {
            // Blocked from here (a shelf's side panel between the arm and the object), or every
            // grasp the camera's view gives meets the points round the object (a remote between
            // sofa cushions): a stand well away from this one, not the next cell over.
            const Pose2D stood = robotInMap();
            blocked_stands_.emplace_back(stood.x, stood.y);
            pose = 0;
          }
        }
        enter(Phase::navigating_to_object, static_cast<int>(k) + 1);
        const std::string grasp_reason = last_reason;
        bool there = navigateToReach(target.center_map, target.box(), Phase::navigating_to_object, &last_reason,
                                     target.max_map.z() + 0.1, &pose);
        // No stand that much nearer: one nearer at all. The shortfall is that of the grasp proposed
        // from where it stood; from another angle another grasp may reach (seed 7's sponge: 8 cm
        // short tipped, grasped leant from a stand 5 cm nearer in an earlier run).
        if (!there && near_stand_ && near_stand_->max_arm < any_nearer_arm &&
            last_reason.find("unreachable (target_out_of_reach") != std::string::npos) {
          near_stand_->max_arm = any_nearer_arm;
          pose = 0;
          there = navigateToReach(target.center_map, target.box(), Phase::navigating_to_object, &last_reason,
                                  target.max_map.z() + 0.1, &pose);
        }
        const bool nearer = near_stand_.has_value();
        near_stand_.reset();
        if (!there) {
          // No stand brings it nearer: why the grasp failed from where the base stood tells more.
          if ((nearer || !blocked_stands_.empty()) &&
              last_reason.find("unreachable (target_out_of_reach") != std::string::npos)
            last_reason = grasp_reason + (nearer ? "; no free stand brings it within the arm's reach"
                                                 : "; no other free stand within the arm's reach");
          break;
        }
        enter(Phase::perceiving_object, static_cast<int>(k) + 1);
        auto seen = perceiveObject(target, *encoder);
        if (!seen) {
          last_reason = "the " + query::parseQuery(request_.pick).object + " is not where the map says (" +
                        fmt(target.center_map.x()) + ", " + fmt(target.center_map.y()) + "); the camera saw " +
                        last_seen_;
          if (target.on_anchor) {
            const query::ParsedQuery words = query::parseQuery(request_.pick);
            last_reason = "the map has no " + words.object + " " + query::relationName(words.relation) + " the " +
                          words.anchor + ", and the camera saw none there either (at (" + fmt(target.center_map.x()) +
                          ", " + fmt(target.center_map.y()) + "): " + last_seen_ + ")";
          }
          never_seen_ = true;
          break;
        }
        // Where the head camera sees it is where a next stand aims: the map's candidate centre
        // may be some centimetres off (a remote's voxels spread along a sofa: 20 cm).
        const Eigen::Vector3d shift = mapFromOdom3(seen->center_odom) - target.center_map;
        target.center_map += shift;
        target.min_map += shift;
        target.max_map += shift;
        enter(Phase::grasping, static_cast<int>(k) + 1);
        unreached_grasp_ = false;
        unreached_beyond_ = 0;
        cloud_blocked_ = false;
        holding = grasp(*seen, *encoder, &last_reason);
      }
    }
    if (!holding) {
      const bool never_seen = never_seen_ || last_reason.find("not where the map says") != std::string::npos;
      const bool no_path = last_reason.find("no path") != std::string::npos;
      const bool unreachable = no_path || last_reason.find("unreachable") != std::string::npos;
      const FailCode code = never_seen    ? FailCode::object_not_found
                            : unreachable ? (no_path ? FailCode::no_path : FailCode::unreachable)
                                          : FailCode::grasp_failed;
      std::string message = last_reason.empty() ? "no grasp succeeded" : last_reason;
      if (!earlier.empty()) message += " [earlier: " + earlier + "]";
      throw Abort{code, message};
    }

    blocked_stands_.clear();  // the pick's; the receptacle's stands are another matter
    enter(Phase::lifting);
    liftAndStow();
    requireHolding("after lifting");

    const Target& place = place_targets.front();
    enter(Phase::navigating_to_receptacle);
    // Over the receptacle's centre first; a large one (a bed, a counter) may have its centre out of
    // the arm's reach from every free cell: then over the part of its top nearest the robot, then
    // over the middles of its sides.
    std::string reason;
    std::optional<Eigen::Vector3d> reached;
    for (const Eigen::Vector3d& drop_guess : dropAims(place)) {
      if (navigateToReach(drop_guess, place.box(), Phase::navigating_to_receptacle, &reason,
                          dropHeight(place.max_map.z(), kDropClearance, ik_))) {
        reached = drop_guess;
        break;
      }
      if (reason.find("unreachable") == std::string::npos) break;  // blocked on the way: no other aim helps
    }
    if (!reached) {
      const FailCode code = reason.find("no path") != std::string::npos ? FailCode::no_path : FailCode::unreachable;
      throw Abort{code, "cannot reach " + withArticle(request_.place) + ": " + reason};
    }
    requireHolding("on the way to the receptacle");
    enter(Phase::perceiving_receptacle);
    const Eigen::Vector3d drop_map = dropPointAt(place, *reached, *encoder);
    enter(Phase::dropping);
    drop(drop_map, *reached);
  }

  /// Candidates for a query (or the confirmed one), best first; aborts when none is usable.
  std::vector<Target> resolve(const std::string& text, const std::optional<ConfirmedTarget>& confirmed,
                              const perception::TextEncoder& encoder, bool is_pick) {
    std::vector<Target> targets;
    if (confirmed) {
      Target t;
      t.center_map = confirmed->center;
      t.min_map = confirmed->center - 0.5 * confirmed->extent;
      t.max_map = confirmed->center + 0.5 * confirmed->extent;
      targets.push_back(t);
      return targets;
    }
    query::QueryOptions q;
    q.k = std::max(1, options_.max_candidates);
    const query::QueryResult answer = query::runQuery(ctx_.map.voxels, encoder, text, q);
    const query::Relation relation = answer.parsed.relation;
    if (answer.status == query::QueryStatus::not_found && is_pick && answer.anchor &&
        (relation == query::Relation::on || relation == query::Relation::in)) {
      // The map has the anchor but no such object on or in it (a scan that passed it by holds a
      // few voxels of it, too few for a candidate): look there with the head camera.
      const query::Candidate& a = *answer.anchor;
      Target t;
      t.center_map = Eigen::Vector3d(a.center.x(), a.center.y(), a.max.z() + 0.05);
      t.min_map = Eigen::Vector3d(a.min.x(), a.min.y(), a.max.z() - 0.05);
      t.max_map = Eigen::Vector3d(a.max.x(), a.max.y(), a.max.z() + 0.15);
      t.look_radius = std::max(kSeenMaxDistance, 0.5 * (a.max - a.min).head<2>().cast<double>().norm() + 0.1);
      t.on_anchor = true;
      targets.push_back(t);
      return targets;
    }
    if (answer.status == query::QueryStatus::not_found)
      throw Abort{FailCode::object_not_found, "no " + text + " in the map: " + answer.reason};
    if (answer.status == query::QueryStatus::ambiguous) {
      outcome_.plan.ambiguous = is_pick ? "pick" : "place";
      for (const auto& c : answer.candidates) outcome_.plan.candidates.push_back(c.center.cast<double>());
      throw Abort{FailCode::ambiguous_query, answer.reason.empty()
                                                 ? "several objects match \"" + text + "\": confirm one"
                                                 : answer.reason};
    }
    const float first_anchor_distance = answer.candidates.empty() ? -1 : answer.candidates.front().anchor_distance;
    for (std::size_t k = 0; k < answer.candidates.size(); ++k) {
      const query::Candidate& c = answer.candidates[k];
      if (c.score < answer.threshold) continue;
      // A relation ("the mug on the table"): later candidates only as near to the anchor.
      if (first_anchor_distance >= 0 && c.anchor_distance > first_anchor_distance + kRelationSlack) continue;
      Target t;
      t.center_map = c.center.cast<double>();
      t.min_map = c.min.cast<double>();
      t.max_map = c.max.cast<double>();
      t.alike = answersAlike(answer, k);
      targets.push_back(t);
      if (!is_pick) break;  // the receptacle: the best one
    }
    if (targets.empty()) throw Abort{FailCode::object_not_found, "no " + text + " scores above the threshold"};
    return targets;
  }

  // ------------------------------------------------------------------ localisation
  void localize() {
    if (!options_.refine_localization) return;
    const double deadline = ctx_.robot.clockNow() + options_.localize_timeout_s;
    // Look around: three head pans give the ICP walls and furniture on several sides.
    std::vector<Eigen::Vector3d> points;
    Eigen::Vector3d camera_odom = Eigen::Vector3d::Zero();
    for (double pan : {0.0, 1.2, -1.2}) {
      checkTime(deadline, "localising");
      moveHead(pan, -0.45);
      const RgbdImage image = grab();
      camera_odom = image.T_world_camera.translation();
      appendPoints(image, 6, points);
    }
    const Pose2D odom = ctx_.robot.state().odom_pose;
    const Eigen::Vector2d robot_map = map_from_odom_.apply(Eigen::Vector2d(odom.x, odom.y));
    LocalizerOptions lo;
    lo.max_fitness_m = options_.icp_max_fitness_m;
    lo.multi_start_m = 0.15;  // a person's click is off by up to 0.3 m / 10 deg
    lo.multi_start_rad = 0.1;
    const LocalizationResult r = refineAlignment(ctx_.map.voxels, points, map_from_odom_, robot_map, lo);
    applyLocalization(r, odom);
    if (!r.accepted) throw Abort{FailCode::localization_failed, "could not localise against the map: " + r.message};
    (void)camera_odom;
  }

  // ------------------------------------------------------------------ navigation
  /// Drives to a base pose from which the arm reaches `point_map`; tries several placements and
  /// re-plans when the base is blocked. False (with `reason`) when no placement works.
  bool navigateToReach(const Eigen::Vector3d& point_map, const Eigen::AlignedBox3d& object, Phase phase,
                       std::string* reason, double carry_z, int* first_pose = nullptr) {
    stowForDriving();
    // Drive with the arm already over the furniture it will reach onto: raising it beside a counter
    // catches the counter's overhang.
    raiseArmTo(carry_z);
    const double deadline = ctx_.robot.clockNow() + options_.navigate_timeout_s;
    bool looked_around = false, drove_nearer = false, backed_out = false;
    may_back_out_ = true;
    std::vector<Eigen::Vector2d> blocked_at;  // where the base was stopped on this leg (map frame)
    // `first_pose`: the placement to start from (in), the one reached (out).
    for (int pose_try = first_pose ? *first_pose : 0; pose_try < std::max(1, options_.max_base_poses); ++pose_try) {
      if (pose_try > (first_pose ? *first_pose : 0)) ++outcome_.attempts;
      for (int replan = 0; replan <= options_.max_replans; ++replan) {
        checkTime(deadline, "navigating");
        if (replan > 0) ++outcome_.attempts;
        const Pose2D start = robotInMap();
        const PlanLeg leg = planTo(point_map, object, start, pose_try);
        if (!leg.ok()) {
          // Every plan refused from where the base is boxed in: out the way it came, once.
          if (!backed_out && leg.path.waypoints.size() >= 2 && leaveTightSpot(leg.path, start, false)) {
            backed_out = true;
            may_back_out_ = false;
            --replan;
            continue;
          }
          *reason = leg.reason == "goal_unreachable" || leg.reason == "start_blocked" ? "no path (" + leg.reason + ")"
                                                                                     : "unreachable (" + leg.reason + ")";
          const bool nowhere = nowhereToStand(leg.reason);
          // The scan may have left a doorway's floor unexplored (a wall then seems to close the
          // room off): look around once, fold what the head camera sees into the grid, plan again.
          if (!looked_around && (nowhere || leg.reason == "goal_unreachable")) {
            looked_around = true;
            if (lookAround(point_map)) {
              --replan;
              continue;
            }
          }
          // Still nowhere to stand: the floor round the target may be unexplored in the scan (beside
          // a bed, behind a chair). Drive as near as the grid allows, look again from there.
          if (nowhere && !drove_nearer) {
            drove_nearer = true;
            if (driveNearer(point_map, phase, deadline) && lookAround(point_map)) {
              --replan;
              continue;
            }
          }
          if (nowhere) return false;
          break;  // next placement
        }
        // Parked deep beside furniture, the path's first turn may not fit where the base stands:
        // out first, once, and plan from there.
        if (!backed_out && leaveTightSpot(leg.path, start)) {
          backed_out = true;
          may_back_out_ = false;
          --replan;
          continue;
        }
        outcome_.plan.path = leg.path.waypoints;
        outcome_.plan.base_goals.push_back(leg.placement.placement.pose);
        const robot::DriveResult drive = follow(leg.path, phase, deadline);
        if (drive.reached) {
          if (first_pose) *first_pose = pose_try;
          refineAfterLeg();
          return true;
        }
        // Blocked: look where we were going, fold what the camera sees into the grid, re-plan
        // with a wider berth. Blocked again where it was before, the plans keep leading into what
        // stops the base (a box corner against a doorway the grid shows wider): no more tries.
        was_blocked_ = true;
        *reason = "no path (blocked: " + drive.reason + ")";
        const Pose2D at = robotInMap();
        if (std::getenv("OKROBOT_TASK_DEBUG")) {  // developers: where on which path
          std::fprintf(stderr, "[task] blocked at (%.2f, %.2f, %.2f) on the path", at.x, at.y, at.yaw);
          for (const Pose2D& w : leg.path.waypoints) std::fprintf(stderr, " (%.2f, %.2f, %.2f)", w.x, w.y, w.yaw);
          std::fprintf(stderr, "\n");
        }
        const Eigen::Vector2d here(at.x, at.y);
        for (const Eigen::Vector2d& before : blocked_at)
          if ((before - here).norm() < kSameBlock) {
            *reason = "no path (blocked twice at (" + fmt(at.x) + ", " + fmt(at.y) + "): " + drive.reason + ")";
            return false;
          }
        blocked_at.push_back(here);
        // Stopped where the map showed free floor: the alignment may be what is wrong (a start
        // localisation a few degrees round puts a doorway 0.2 m aside 4 m on). Localise again
        // from here, then look ahead with that.
        refineAfterLeg();
        lookAhead();
      }
    }
    return false;
  }

  /// The plan to reach `point_map` from `start`, using the pose_try-th best placement. Placements
  /// from which the arm's line and the camera's view of `object` are clear of the map's voxels come
  /// first (in the placement score's order), then the others.
  PlanLeg planTo(const Eigen::Vector3d& point_map, const Eigen::AlignedBox3d& object, const Pose2D& start,
                 int pose_try) {
    // With the wide margin first (the base keeps its disc clear of walls despite 10 cm cells and
    // localisation error), wider still once the base was blocked; through a narrow place only
    // with the map's own inflation; through a narrower one (kNarrowInflation: a gap of four free
    // cells) last, to a stand the map's own inflation allows.
    PlanLeg leg;
    for (int level = was_blocked_ ? 2 : 1; level >= 0; --level) {
      leg = planWithMargin(point_map, object, start, pose_try, level);
      if (leg.ok()) return leg;
    }
    if (noWayOrStand(leg.reason) && ctx_.map.grid.inflation_radius > kNarrowInflation) {
      PlanLeg narrow = planWithMargin(point_map, object, start, pose_try, kNarrowLevel);
      if (narrow.ok()) return narrow;
    }
    return leg;
  }

  PlanLeg planWithMargin(const Eigen::Vector3d& point_map, const Eigen::AlignedBox3d& object, const Pose2D& start,
                         int pose_try, int level) {
    const LivePlanner& live = livePlanner(level);
    const planning::PathPlanner& planner = *live.planner;
    PlanPreviewOptions po;
    po.placement.arm_x_offset_m = armXOffset();
    if (level == kNarrowLevel) po.placement.stand_states = livePlanner(0).map->grid.inflated.data();
    PlanLeg leg = planLeg(*live.map, planner, ik_, point_map, start, po, &stop_);
    if (!leg.placement.ok()) return leg;  // no free cell, out of reach: the reason stands
    const auto ranked = planning::rankPlacements(planner.view(), point_map.head<2>(), start, po.placement, 48);
    // Ranks: clear and with arm to spare, clear, the rest (each in the placement score's order). The
    // spare: a grasp's approach and wrist orientation need more reach than the centre point does.
    // Last of all, stands where the base's footprint (box and disc, grown by the turn margin)
    // meets the furniture it parks at: the grid's inflation keeps base_link 0.2 m from an obstacle
    // cell, the disc reaches 0.22 m and the box's corners 0.37 m (with no margin, seed 3's task 11
    // parked 1 cm from a wall and hit it turning to the stand's yaw).
    std::vector<planning::BasePlacement> ranks[4];
    const ReachGeometry geometry = reachGeometry();
    const std::optional<planning::LatticePlanner> footprint =
        router_.baseBox().isEmpty() ? std::nullopt : std::optional(lattice({kTurnMargin, options_.base_radius_m, 0}));
    for (const auto& placement : ranked) {
      model::IkRequest request;
      request.position = planarPose(placement.pose).inverse() * point_map;  // same maths, map frame
      const model::IkSolution s = ik_.solve(request);
      if (!s.ok()) continue;
      const bool clear = reachView(occupancy(), placement.pose, object, geometry).clear();
      const double arm = s.joints.count("joint_arm") ? s.joints.at("joint_arm") : kArmMaxExtension;
      if (near_stand_ && arm > near_stand_->max_arm) continue;
      const bool spare = arm <= kArmSpareExtension;
      const bool touches = footprint && footprint->footprintMeets(placement.pose);
      ranks[touches ? 3 : clear ? (spare ? 0 : 1) : 2].push_back(placement);
    }
    if (near_stand_) {
      // Nearest first (clear ones before the rest), never where the base stood.
      ranks[0].insert(ranks[0].end(), ranks[1].begin(), ranks[1].end());
      ranks[1].clear();
      for (auto& rank : ranks) {
        std::erase_if(rank, [&](const planning::BasePlacement& b) {
          return (Eigen::Vector2d(b.pose.x, b.pose.y) - near_stand_->was).norm() < 0.05;
        });
        std::stable_sort(rank.begin(), rank.end(), [](const auto& a, const auto& b) {
          return a.score.distance_m < b.score.distance_m;
        });
      }
    }
    for (auto& rank : ranks)
      std::erase_if(rank, [&](const planning::BasePlacement& b) {
        return std::any_of(blocked_stands_.begin(), blocked_stands_.end(), [&](const Eigen::Vector2d& was) {
          return (Eigen::Vector2d(b.pose.x, b.pose.y) - was).norm() < kOtherStandDistance;
        });
      });
    std::vector<planning::BasePlacement> clear = ranks[0];
    for (int r = 1; r < 4; ++r) clear.insert(clear.end(), ranks[r].begin(), ranks[r].end());
    if (clear.empty()) {
      if (near_stand_) leg.reason = "target_out_of_reach";  // no stand nearer in the arm's reach
      return leg;
    }
    if (static_cast<std::size_t>(pose_try) >= clear.size()) {
      leg.reason = "target_out_of_reach";  // every placement tried
      return leg;
    }
    const planning::BasePlacement& chosen = clear[static_cast<std::size_t>(pose_try)];
    leg.placement.placement = chosen;
    leg.path = planner.plan(start, chosen.pose, &stop_);
    leg.reason = leg.path.ok() ? "ok" : planning::toString(leg.path.reason);
    if (leg.path.ok()) {
      turnSafe(planner.view(), leg.path, start.yaw, chosen.pose.yaw);
      if (!boxSafe(leg.path, start, chosen.pose)) {
        leg.path.reason = planning::PlanReason::goal_unreachable;
        leg.reason = "goal_unreachable";
      }
    }
    return leg;
  }

  /// A lattice try: the box's margin, the footprint disc's radius (0: the box alone), the cost of a
  /// step backwards (0: none), how far from the start the box alone blocks straight moves (0: the
  /// disc everywhere).
  struct Try {
    double margin, disc, reverse, box_only_near_start = 0;
  };

  /// The lattice planner for the box on the live grid, with the map's obstacle subcells.
  planning::LatticePlanner lattice(const Try& t) {
    const mapping::ObstacleGrid& grid = live_.grid();
    if (subcells_.empty())
      subcells_ = planning::obstacleSubcells(grid, ctx_.map.voxels, kSubdivision, ctx_.map.options.obstacle_min_z,
                                             ctx_.map.options.obstacle_max_z);
    planning::LatticeOptions lo;
    lo.subdivision = kSubdivision;
    lo.margin_m = t.margin;
    lo.disc_radius_m = t.disc;
    lo.reverse_cost_factor = t.reverse;
    lo.box_only_near_start_m = t.box_only_near_start;
    return planning::LatticePlanner(grid, baseFootprint(), lo, subcells_);
  }

  /// Whether the path's backwards moves, if any, all come before its first forwards one.
  static bool backsOutOnlyFirst(const planning::BasePath& path) {
    std::size_t k = 1;
    while (k < path.backwards.size() && path.backwards[k]) ++k;
    for (; k < path.backwards.size(); ++k)
      if (path.backwards[k]) return false;
    return true;
  }

  /// Drives a path's leading backwards moves (position mode: a turn to the heading it backs along,
  /// a straight move back); the leg is then planned again from there. False when it has none.
  bool backOutAlong(const planning::BasePath& path) {
    if (path.backwards.size() < 2 || !path.backwards[1]) return false;
    ctx_.robot.setMode("position");
    for (std::size_t k = 0; k + 1 < path.waypoints.size() && path.backwards[k + 1]; ++k) {
      const double turn = angleDiff(path.waypoints[k].yaw, robotInMap().yaw);
      if (std::abs(turn) > 0.02) tryBaseMove("rotate_mobile_base", turn);
      tryBaseMove("translate_mobile_base", -distance(path.waypoints[k], path.waypoints[k + 1]));
    }
    return true;
  }

  /// Where the disc path's turns or drives would still bring the base's box into an obstacle cell
  /// (a jog the inflation makes a staircase of turns in place, a corner turnSafe could not move),
  /// the lattice planner's path for the box instead, when it finds one. Else the disc path stands,
  /// unless the box or the disc would meet an obstacle on it even with no margin at all (its first
  /// turn left to backOutToTurn): false, no way for the base.
  /// Obstacles are where the map's voxels put them within each obstacle cell (5 cm subcells), and
  /// the lattice tries narrower margins (down to 1 cm over the 1 cm the box is grown) before giving
  /// up: a passage the box fits with 2.5 cm to spare each side is one it can drive, straight down
  /// its middle.
  bool boxSafe(planning::BasePath& path, const Pose2D& start, const Pose2D& goal) {
    if (router_.baseBox().isEmpty() || path.waypoints.size() < 2) return true;
    const double r = options_.base_radius_m;
    // The disc path stands where its box (with the turn margin) and its footprint disc (with none)
    // meet nothing.
    auto hit = lattice({kTurnMargin, 0, 0}).sweepHits(path.waypoints, start.yaw, kDrivenTurn);
    if (!hit) hit = lattice({0, r, 0}).sweepHits(path.waypoints, start.yaw, kDrivenTurn);
    if (!hit) hit = firstTurnHits(path.waypoints, start);
    if (!hit) return true;
    // The box with the disc, each with less margin (down to none: the disc is REFERENCE's 0.22 m,
    // the voxels' subcells already put walls up to 5 cm nearer than they are); parked where no
    // turn fits and nothing lies straight ahead, backing out first (the follower drives forwards
    // only, so a path that backs up later than at its start is not taken). Never the box alone all
    // the way: the robot is its disc too, and over seeds 1-10 such paths ran it into beds and sofas.
    std::vector<Try> tries = {{kTurnMargin, r, 0}, {0.02, r, 0}, {0.01, r, 0}, {0, r, 0}};
    if (may_back_out_) tries.push_back({0.02, r, kReverseCost});
    // Parked where the map's blur puts the disc into the furniture, so that with it the base can
    // neither turn nor drive on: the box alone for the way out, the disc again beyond (a path on
    // the box alone all the way ran the disc into a bed 4 m on, seed 2's task 9).
    tries.insert(tries.end(), {{0.02, r, 0, kBoxOnlyNearStart}, {0.01, r, 0, kBoxOnlyNearStart}});
    // Then a disc 2-3 cm under REFERENCE's 0.22 m (the simulator's is 0.21 m): the subcells put a
    // wall up to 5 cm nearer than it is, which closes seed 4's 0.5 m corridor to the full disc.
    for (const double under : {0.02, 0.03})
      tries.insert(tries.end(), {{0.01, r - under, 0}, {0, r - under, 0}, {0.01, r - under, 0, kBoxOnlyNearStart}});
    for (const Try& t : tries) {
      planning::BasePath boxed = lattice(t).plan(start, goal, &stop_);
      if (std::getenv("OKROBOT_TASK_DEBUG"))  // developers: which plan the leg drives
        std::fprintf(stderr, "[task] disc path meets an obstacle at (%.2f, %.2f); lattice (margin %.0f cm, disc %.2f m%s%s): %s (%zu waypoints, %zu expanded)\n",
                     hit->x(), hit->y(), 100 * t.margin, t.disc, t.reverse > 0 ? ", backing out" : "",
                     t.box_only_near_start > 0 ? ", box alone near the start" : "",
                     planning::toString(boxed.reason).c_str(), boxed.waypoints.size(), boxed.expanded);
      if (boxed.ok() && (t.reverse == 0 || backsOutOnlyFirst(boxed))) {
        path = std::move(boxed);
        return true;
      }
    }
    const Pose2D& a = path.waypoints[0];
    const Pose2D& b = path.waypoints[1];
    return !lattice({0, r, 0}).sweepHits(path.waypoints, std::atan2(b.y - a.y, b.x - a.x), kDrivenTurn);
  }

  /// The follower's first turn: it skips the path's first waypoint (the centre of the robot's
  /// cell, up to 7 cm from where it stands) and turns in place towards the next from `at`. When
  /// that turn's short way round meets the live grid (the box grown by the turn margin): both
  /// ways round, and whether the long way meets it too. nullopt: no turn, or the short way clear.
  struct BlockedTurn {
    double short_turn, long_turn;
    bool long_hits;
  };
  std::optional<BlockedTurn> blockedFirstTurn(const std::vector<Pose2D>& waypoints_map, const Pose2D& at) const {
    if (waypoints_map.size() < 2) return std::nullopt;
    const Eigen::Vector2d here(at.x, at.y), to(waypoints_map[1].x, waypoints_map[1].y);
    if ((to - here).norm() < 0.05) return std::nullopt;
    const double short_turn = angleDiff(std::atan2(to.y() - here.y(), to.x() - here.x()), at.yaw);
    if (std::abs(short_turn) < kDrivenTurn) return std::nullopt;
    const mapping::ObstacleGrid& grid = live_.grid();
    const Eigen::AlignedBox2d box = baseFootprint();
    if (!turnSweepHitsBy(grid, here, at.yaw, short_turn, box, kTurnMargin)) return std::nullopt;
    const double long_turn = short_turn > 0 ? short_turn - 2 * M_PI : short_turn + 2 * M_PI;
    return BlockedTurn{short_turn, long_turn, turnSweepHitsBy(grid, here, at.yaw, long_turn, box, kTurnMargin).has_value()};
  }

  /// Where the follower's first turn meets the live grid both ways round (turnTheClearWay takes
  /// the long way when only the short one does). The sweeps above turn it at the cell's centre:
  /// seed 2's base, 9 cm west of it, swung its back into a chair that the turn at the centre
  /// cleared (2-4 contacts in every run).
  std::optional<Eigen::Vector2d> firstTurnHits(const std::vector<Pose2D>& waypoints_map, const Pose2D& start) const {
    const auto turn = blockedFirstTurn(waypoints_map, start);
    if (!turn || !turn->long_hits) return std::nullopt;
    return Eigen::Vector2d(start.x, start.y);
  }

  /// The base turns in place where its heading changes by more than the controller drives
  /// through (at the start, at each corner, at the goal to its yaw), swinging the back of its
  /// footprint box (0.33 m from base_link) round, and line-of-sight smoothing puts corners as close
  /// to obstacles as the inflation allows. A corner whose turn, or whose neighbours' turns, would
  /// meet an obstacle cell moves to the nearest passable cell within 0.4 m from which they are
  /// clear (or fewer are met), keeping sight of its neighbours; the headings are re-aimed. The ends
  /// cannot move: a start turn that meets something is made 0.2-0.8 m straight ahead instead, and
  /// the goal is then entered along its own yaw (a waypoint 0.2-0.8 m before it on that line), so
  /// the base does not turn beside the furniture it parks at. Turns with no such way stay as planned.
  void turnSafe(const planning::GridView& view, planning::BasePath& path, double start_yaw, double final_yaw) const {
    constexpr int kSearch = 4;          // cells
    auto& w = path.waypoints;
    if (w.size() < 2) return;
    const mapping::ObstacleGrid& grid = live_.grid();
    const Eigen::AlignedBox2d box = baseFootprint();
    std::size_t last = w.size() - 1;
    auto xy = [&](std::size_t k) { return Eigen::Vector2d(w[k].x, w[k].y); };
    auto heading = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return std::atan2(b.y() - a.y(), b.x() - a.x()); };
    // Whether the turn at waypoint k meets something, with waypoint `moved` at `at`.
    auto turnHits = [&](std::size_t k, std::size_t moved, const Eigen::Vector2d& at) {
      auto p = [&](std::size_t n) { return n == moved ? at : xy(n); };
      const double in = k == 0 ? start_yaw : heading(p(k - 1), p(k));
      const double out = k == last ? final_yaw : heading(p(k), p(k + 1));
      if (std::abs(angleDiff(out, in)) < kDrivenTurn) return false;
      return turnSweepHits(grid, p(k), in, out, box, kTurnMargin).has_value();
    };
    auto hitsAround = [&](std::size_t k, const Eigen::Vector2d& at) {
      int n = 0;
      for (std::size_t t = k - 1; t <= k + 1; ++t) n += turnHits(t, k, at) ? 1 : 0;
      return n;
    };
    // Turns at the ends cannot move. Leave the start straight ahead before turning, and come into
    // the goal along its yaw (no turn there at all), when a waypoint on that line makes it clear.
    auto turnAt = [&](const Eigen::Vector2d& at, double from, double to) {
      return std::abs(angleDiff(to, from)) >= kDrivenTurn && turnSweepHits(grid, at, from, to, box, kTurnMargin).has_value();
    };
    auto reachable = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return view.passable(view.cellOf(b)) && planning::lineOfSight(view, view.cellOf(a), view.cellOf(b));
    };
    constexpr std::size_t none = std::numeric_limits<std::size_t>::max();  // no waypoint moved
    const Eigen::Vector2d kNowhere = Eigen::Vector2d::Zero();              // ... so no position for it
    constexpr double kLeads[] = {0.2, 0.3, 0.45, 0.6, 0.8};
    if (turnHits(last, none, kNowhere))
      for (const double lead : kLeads) {
        const Eigen::Vector2d goal = xy(last), before = xy(last - 1);
        const Eigen::Vector2d p = goal - lead * Eigen::Vector2d(std::cos(final_yaw), std::sin(final_yaw));
        const double in_before = last - 1 == 0 ? start_yaw : heading(xy(last - 2), before);
        if (!reachable(before, p) || !reachable(p, goal) || turnAt(p, heading(before, p), final_yaw) ||
            turnAt(before, in_before, heading(before, p)))
          continue;
        w.insert(w.begin() + static_cast<long>(last), Pose2D{p.x(), p.y(), final_yaw});
        ++last;
        break;
      }
    if (turnHits(0, none, kNowhere))
      for (const double lead : kLeads) {
        const Eigen::Vector2d p = xy(0) + lead * Eigen::Vector2d(std::cos(start_yaw), std::sin(start_yaw));
        if (!reachable(xy(0), p) || !reachable(p, xy(1)) ||
            turnAt(p, start_yaw, heading(p, xy(1))) ||
            (1 < last && turnAt(xy(1), heading(p, xy(1)), heading(xy(1), xy(2)))))
          continue;
        w.insert(w.begin() + 1, Pose2D{p.x(), p.y(), start_yaw});
        ++last;
        break;
      }
    for (std::size_t k = 1; k < last; ++k) {
      int best = hitsAround(k, xy(k));
      if (best == 0) continue;
      const planning::GridCell prev = view.cellOf({w[k - 1].x, w[k - 1].y}), next = view.cellOf({w[k + 1].x, w[k + 1].y});
      const planning::GridCell here = view.cellOf(xy(k));
      std::vector<planning::GridCell> nearby;
      for (int dj = -kSearch; dj <= kSearch; ++dj)
        for (int di = -kSearch; di <= kSearch; ++di)
          if (di != 0 || dj != 0) nearby.push_back({here.i + di, here.j + dj});
      std::stable_sort(nearby.begin(), nearby.end(), [&](const planning::GridCell& a, const planning::GridCell& b) {
        return std::hypot(a.i - here.i, a.j - here.j) < std::hypot(b.i - here.i, b.j - here.j);
      });
      std::optional<Eigen::Vector2d> moved;
      for (const planning::GridCell& c : nearby) {
        if (!view.passable(c) || !planning::lineOfSight(view, prev, c) || !planning::lineOfSight(view, c, next)) continue;
        const Eigen::Vector2d at = view.center(c);
        const int hits = hitsAround(k, at);
        if (hits < best) {
          best = hits;
          moved = at;
          if (hits == 0) break;
        }
      }
      if (moved) w[k].x = moved->x(), w[k].y = moved->y();
    }
    // A corner whose turn still meets something, where the inflation narrows a bending passage to
    // a jog of passable cells: cut it and up to two corners after it with one straight segment,
    // where the base's box driving along it meets no obstacle cell, its centre stays on free
    // cells, and the turns at the segment's ends meet nothing.
    auto onFree = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.025)));
      for (int s = 0; s <= n; ++s) {
        const Eigen::Vector2i c = grid.cellOf(a + (b - a) * (static_cast<double>(s) / n));
        if (!grid.inside(c.x(), c.y()) || grid.at(c.x(), c.y()) != mapping::CellState::free) return false;
      }
      return true;
    };
    for (std::size_t k = 1; k < last; ++k) {
      if (!turnHits(k, none, kNowhere)) continue;
      for (std::size_t j = k + 1; j <= std::min(last, k + 3); ++j) {
        const Eigen::Vector2d a = xy(k - 1), b = xy(j);
        if (!onFree(a, b) || driveSweepHits(grid, a, b, box, kTurnMargin)) continue;
        const double in_a = k - 1 == 0 ? start_yaw : heading(xy(k - 2), a);
        const double out_b = j == last ? final_yaw : heading(b, xy(j + 1));
        if (turnAt(a, in_a, heading(a, b)) || turnAt(b, heading(a, b), out_b)) continue;
        w.erase(w.begin() + static_cast<long>(k), w.begin() + static_cast<long>(j));
        last -= j - k;
        break;
      }
    }
    for (std::size_t k = 0; k < last; ++k) w[k].yaw = heading(xy(k), xy(k + 1));
    w.back().yaw = final_yaw;
  }

  const VoxelOccupancy& occupancy() {
    if (!occupancy_) occupancy_.emplace(ctx_.map.voxels);
    return *occupancy_;
  }

  ReachGeometry reachGeometry() const {
    model::JointValues q = currentJoints();
    q["joint_arm"] = 0.0;
    q["joint_head_pan"] = 0.0;
    q["joint_head_tilt"] = -0.6;
    ReachGeometry g;
    g.arm_x_m = armXOffset();
    g.camera_base = ctx_.model.linkPose("camera_color_optical_frame", q).translation();
    return g;
  }

  /// Drives `path` (map frame) with the robot's path follower, reporting progress. A lattice path's
  /// turns of more than kPlannedTurn are made where it plans them, the way its search checked
  /// them: the follower drives to such a corner and stops, the base turns there in position mode,
  /// and the follower goes on from it.
  robot::DriveResult follow(const planning::BasePath& path, Phase phase, double deadline) {
    const std::vector<Pose2D>& w = path.waypoints;
    if (std::getenv("OKROBOT_TASK_DEBUG")) {  // developers: where each leg starts and goes
      const Pose2D at = robotInMap();
      std::fprintf(stderr, "[task] follow from (%.2f, %.2f, %.2f):", at.x, at.y, at.yaw);
      for (const auto& p : w) std::fprintf(stderr, " (%.2f, %.2f, %.2f)", p.x, p.y, p.yaw);
      std::fprintf(stderr, "\n");
    }
    arrival_odom_.assign(1, ctx_.robot.state().odom_pose);
    const bool planned = w.size() >= 2 && path.turns.size() == w.size() && path.backwards.empty();
    auto plannedTurn = [&](std::size_t k) { return planned && std::abs(path.turns[k]) > kPlannedTurn; };
    auto heading = [&](std::size_t a, std::size_t b) { return std::atan2(w[b].y - w[a].y, w[b].x - w[a].x); };
    if (plannedTurn(0))
      turnPlannedWay(heading(0, 1), path.turns[0]);
    else
      turnTheClearWay(w);
    std::vector<double> tail_m(w.size(), 0.0);  // path length from each waypoint to the end
    for (std::size_t k = w.size(); k-- > 1;) tail_m[k - 1] = tail_m[k] + distance(w[k - 1], w[k]);
    double total = -1;
    if (w.size() < 2) return drivePiece(w, phase, deadline, path.waypoint_tolerance_m, 0.0, total);
    for (std::size_t from = 0;;) {
      std::size_t to = from + 1;
      while (to + 1 < w.size() && !plannedTurn(to)) ++to;
      std::vector<Pose2D> piece(w.begin() + static_cast<long>(from), w.begin() + static_cast<long>(to) + 1);
      // Before a planned turn (at a corner or at the goal) the follower stops facing the way it came.
      const bool turn_after = plannedTurn(to);
      if (turn_after) piece.back().yaw = heading(to - 1, to);
      const robot::DriveResult result = drivePiece(piece, phase, deadline, path.waypoint_tolerance_m, tail_m[to], total);
      if (!result.reached) return result;
      if (turn_after) {
        const Pose2D at = robotInMap();
        const double yaw = to + 1 < w.size() ? std::atan2(w[to + 1].y - at.y, w[to + 1].x - at.x) : w[to].yaw;
        turnPlannedWay(yaw, path.turns[to]);
      }
      if (to + 1 == w.size()) return result;
      from = to;
    }
  }

  /// One followPath call over `waypoints_map`, with `tail_m` of the path still after them (for the
  /// progress, whose total the first call fixes). Keeps the poses the base passes for retraceArrival.
  robot::DriveResult drivePiece(const std::vector<Pose2D>& waypoints_map, Phase phase, double deadline,
                                double waypoint_tolerance_m, double tail_m, double& total) {
    std::vector<Pose2D> waypoints_odom;
    const Transform2D odom_from_map = map_from_odom_.inverse();
    for (const auto& w : waypoints_map) waypoints_odom.push_back(odom_from_map.apply(w));
    ctx_.robot.setMode("navigation");
    robot::DriveOptions drive;
    drive.timeout_s = std::max(1.0, deadline - ctx_.robot.clockNow());
    drive.position_tolerance_m = 0.03;
    drive.yaw_tolerance_rad = 0.03;
    drive.waypoint_tolerance_m = waypoint_tolerance_m;
    const auto on_progress = [&](const robot::FollowProgress& p) {
      keepArrival(p.pose);
      const double remaining = p.remaining_m + tail_m;
      if (total < 0) total = std::max(remaining, 1e-3);
      const double share = std::clamp(1.0 - remaining / total, 0.0, 1.0);
      const double progress = phaseStart(phase) + share * (phaseEnd(phase) - phaseStart(phase));
      report(phase, progress, remaining,
             "driving to " + withArticle(phase == Phase::navigating_to_object ? request_.pick : request_.place) +
                 " (" + fmt(remaining, 1) + " m left)");
    };
    robot::DriveResult result = ctx_.robot.followPath(waypoints_odom, drive, stop_, on_progress);
    ctx_.robot.setBaseVelocity(0, 0);
    keepArrival(result.final_pose);
    return result;
  }

  /// Keeps an odom pose the base passes, each kArrivalStep or kArrivalTurn from the last kept.
  void keepArrival(const Pose2D& p) {
    if (arrival_odom_.empty() || distance(p, arrival_odom_.back()) >= kArrivalStep ||
        std::abs(angleDiff(p.yaw, arrival_odom_.back().yaw)) >= kArrivalTurn)
      arrival_odom_.push_back(p);
  }

  /// Turns in place (position mode) to `yaw` (map frame) the way round `planned` turns: a half turn
  /// the way the lattice search checked it, whichever way is shorter from where the base stands.
  void turnPlannedWay(double yaw, double planned) {
    const Pose2D at = ctx_.robot.state().odom_pose;
    const double turn = turnTheWayRound(robotInMap().yaw, yaw, planned);
    if (std::getenv("OKROBOT_TASK_DEBUG"))
      std::fprintf(stderr, "[task] the planned turn by %.2f is turned by %.2f\n", planned, turn);
    ctx_.robot.setMode("position");
    tryBaseMove("rotate_mobile_base", turn);
    // The turn's poses for retraceArrival, which undoes turns the way they were turned.
    for (double t = kArrivalTurn; t < std::abs(turn); t += kArrivalTurn)
      keepArrival({at.x, at.y, at.yaw + std::copysign(t, turn)});
    keepArrival(ctx_.robot.state().odom_pose);
  }

  /// base_link's collision box (grown 1 cm) seen from above, base frame.
  Eigen::AlignedBox2d baseFootprint() const {
    return {router_.baseBox().min().head<2>(), router_.baseBox().max().head<2>()};
  }

  /// The follower turns in place the short way round towards its first waypoint. Parked beside
  /// furniture with a wall behind, that can swing the base box's back corners into the wall where
  /// the long way round is clear: then the base first turns the long way (a position-mode base
  /// rotation), and the follower finds itself facing the waypoint already. A rotation the robot
  /// refuses leaves the turn to the follower.
  void turnTheClearWay(const std::vector<Pose2D>& waypoints_map) {
    if (router_.baseBox().isEmpty()) return;
    const Pose2D at = robotInMap();
    const auto turn = blockedFirstTurn(waypoints_map, at);
    if (!turn) return;
    if (std::getenv("OKROBOT_TASK_DEBUG"))
      std::fprintf(stderr, "[task] the turn by %.2f at (%.2f, %.2f) meets the grid; the long way (%.2f) %s\n",
                   turn->short_turn, at.x, at.y, turn->long_turn, turn->long_hits ? "too" : "is clear");
    if (turn->long_hits) return;
    ctx_.robot.setMode("position");
    tryBaseMove("rotate_mobile_base", turn->long_turn);
  }

  /// backOutForTurn towards where the path goes (its first waypoint over 0.4 m away; none on a
  /// shorter path), done in position mode. True when the base moved.
  bool backOutToTurn(const std::vector<Pose2D>& waypoints_map) {
    if (waypoints_map.size() < 2 || router_.baseBox().isEmpty()) return false;
    const Pose2D at = robotInMap();
    const Eigen::Vector2d here(at.x, at.y);
    std::optional<Eigen::Vector2d> toward;
    for (const Pose2D& w : waypoints_map)
      if ((Eigen::Vector2d(w.x, w.y) - here).norm() > 0.4) {
        toward = Eigen::Vector2d(w.x, w.y);
        break;
      }
    if (!toward) return false;  // a short leg (a stand beside this one): no heading to turn to
    const auto out = backOutForTurn(live_.grid(), at, *toward, baseFootprint(), kTurnMargin, kDrivenTurn);
    if (!out) return false;
    ctx_.robot.setMode("position");
    if (out->turn_rad != 0.0) tryBaseMove("rotate_mobile_base", out->turn_rad);
    tryBaseMove("translate_mobile_base", -out->back_m);
    return true;
  }

  /// Where `path`'s first turn may not fit where the base stands (parked deep beside furniture):
  /// backs out as the box's path does, else straight back to where the turn fits, else the way it
  /// came in. True when the base moved (the caller plans again from there).
  /// A path the box cannot take from here (boxSafe refused it) leaves only the last.
  bool leaveTightSpot(const planning::BasePath& path, const Pose2D& start, bool box_safe = true) {
    if (box_safe && (backOutAlong(path) || backOutToTurn(path.waypoints))) return true;
    return firstTurnHits(path.waypoints, start) && retraceArrival();
  }

  /// Parked so deep beside furniture that the next path's first turn meets it both ways round and
  /// no straight move back frees it, the base leaves the way it came in: it undoes its last path's
  /// moves in reverse (its turns in place turned back, its drives driven backwards), up to
  /// kRetraceMax, over floor it has just swept. Seed 2's base, parked between a chair and a shelf,
  /// swung into the chair turning out (all lattice plans blocked at the start). Only where the
  /// base still stands where that path ended (grasp moves undone); position mode. True when it moved.
  bool retraceArrival() {
    const Pose2D now = ctx_.robot.state().odom_pose;
    if (std::getenv("OKROBOT_TASK_DEBUG"))
      std::fprintf(stderr, "[task] boxed in at (%.2f, %.2f) odom; the last path kept %zu poses, ending %.2f m away\n", now.x,
                   now.y, arrival_odom_.size(), arrival_odom_.empty() ? -1.0 : distance(now, arrival_odom_.back()));
    if (arrival_odom_.size() < 2 || distance(now, arrival_odom_.back()) > 0.15) return false;
    // From where the path ended: the few centimetres to `now` (grasp moves undone) may point any
    // way, and turning to drive them is what a boxed-in base cannot do.
    const std::vector<BaseMove> moves = retraceMoves(arrival_odom_, now.yaw, kRetraceMax);
    double backed = 0;
    for (const BaseMove& m : moves) backed -= m.turn ? 0.0 : m.value;
    if (std::getenv("OKROBOT_TASK_DEBUG"))
      std::fprintf(stderr, "[task] boxed in: back the way the base came, %.2f m in %zu moves\n", backed, moves.size());
    ctx_.robot.setMode("position");
    for (const BaseMove& m : moves) tryBaseMove(m.turn ? "rotate_mobile_base" : "translate_mobile_base", m.value);
    arrival_odom_.clear();  // once
    return backed > 0;
  }

  void refineAfterLeg() {
    if (!options_.refine_localization) return;
    // The start's three looks again: one look ahead fixed position but not yaw (seed 5 task 5's
    // stand by a bed: 3 degrees off, 0.3 m in a doorway 4 m on; 1 degree with three).
    std::vector<Eigen::Vector3d> points;
    for (double pan : {0.0, 1.2, -1.2}) {
      moveHead(pan, -0.45);
      const RgbdImage image = grab();
      appendPoints(image, 6, points);
      updateLive(image);
    }
    moveHead(0.0, -0.45);
    const Pose2D odom = ctx_.robot.state().odom_pose;
    const Eigen::Vector2d robot_map = map_from_odom_.apply(Eigen::Vector2d(odom.x, odom.y));
    LocalizerOptions lo;
    lo.max_fitness_m = options_.icp_max_fitness_m;
    lo.max_correction_m = 0.25;  // after a leg only odometry drift is expected
    // ... so no coarse pass: at 0.6 m, one view of a shelf's front pairs with the wall beside it.
    lo.max_correspondence_m = {0.2, 0.1, 0.06};
    const LocalizationResult r = refineAlignment(ctx_.map.voxels, points, map_from_odom_, robot_map, lo);
    applyLocalization(r, odom);
  }

  /// Applies a refinement when it is accepted, and keeps it in the plan with where it puts the base.
  void applyLocalization(const LocalizationResult& r, const Pose2D& odom) {
    if (r.accepted) map_from_odom_ = r.map_from_odom;
    outcome_.plan.localizations.push_back(
        {r.dx, r.dy, r.dyaw, r.fitness_m, r.accepted, odom, map_from_odom_.apply(odom)});
  }

  /// Drives to the reachable free cell nearest `point_map` (when that is 0.5 m nearer than the robot
  /// is), facing the target: a doorway the scan left unexplored is then in the head camera's view.
  /// The path is made safe for the base's box and the base leaves a tight spot first, as on a leg
  /// (seed 2's base, boxed in beside a chair, drove nearer to a basket and swung into the chair).
  /// True when there.
  bool driveNearer(const Eigen::Vector3d& point_map, Phase phase, double deadline, bool left_tight_spot = false) {
    const planning::PathPlanner& planner = *livePlanner(0).planner;
    const planning::GridView& view = planner.view();
    const Pose2D start = robotInMap();
    const auto from = planning::nearestPassableCell(view, view.cellOf({start.x, start.y}), 0.5);
    if (!from) return false;
    const std::vector<std::uint8_t> reachable = planning::reachableFrom(view, *from);
    const Eigen::Vector2d target = point_map.head<2>();
    double best = (Eigen::Vector2d(start.x, start.y) - target).norm() - 0.5;
    std::optional<Eigen::Vector2d> goal;
    for (int j = 0; j < view.height; ++j)
      for (int i = 0; i < view.width; ++i) {
        if (!reachable[view.index(i, j)]) continue;
        const Eigen::Vector2d xy = view.center({i, j});
        const double d = (xy - target).norm();
        if (d < best) best = d, goal = xy;
      }
    if (!goal) return false;
    const Eigen::Vector2d v = target - *goal;
    const Pose2D goal_pose{goal->x(), goal->y(), std::atan2(v.y(), v.x())};
    planning::BasePath path = planner.plan(start, goal_pose, &stop_);
    if (!path.ok()) return false;
    turnSafe(planner.view(), path, start.yaw, goal_pose.yaw);
    const bool box_safe = boxSafe(path, start, goal_pose);
    if (!left_tight_spot && leaveTightSpot(path, start, box_safe)) return driveNearer(point_map, phase, deadline, true);
    if (!box_safe) return false;
    outcome_.plan.path = path.waypoints;
    return follow(path, phase, deadline).reached;
  }

  /// A head sweep from where the robot stands: towards `point_map`, then round the pan range, each
  /// frame folded into the live grid. True when it changed the grid (a plan may now exist).
  bool lookAround(const Eigen::Vector3d& point_map) {
    const std::uint64_t before = live_.version();
    aimHeadAt(mapToOdom(point_map));
    updateLive(grab());
    // Far (1-3 m out), then near (the floor just round the base: a doorway beside the robot).
    for (const double tilt : {-0.5, -1.0}) {
      for (const double pan : {1.4, 0.7, 0.0, -0.7, -1.4, -2.1, -2.8, -3.5}) {
        if (stop_.stopRequested()) break;
        moveHead(tilt < -0.75 ? -pan - 2.1 : pan, tilt);  // the near ring runs back the other way
        updateLive(grab());
      }
    }
    return live_.version() != before;
  }

  void lookAhead() {
    moveHead(0.0, -0.6);
    updateLive(grab());
  }

  // ------------------------------------------------------------------ perception at the object
  struct Seen {
    RgbdImage image;
    std::vector<std::uint8_t> mask;
    Eigen::Vector3d center_odom = Eigen::Vector3d::Zero();
  };

  /// Points the head at the target and finds the object in the frame. Re-centres once when the
  /// object sits at the image edge. nullopt when it is not there.
  std::optional<Seen> perceiveObject(const Target& target, const perception::TextEncoder& encoder) {
    const double deadline = ctx_.robot.clockNow() + options_.perceive_timeout_s;
    const Eigen::Vector3d target_odom = mapToOdom(target.center_map);
    if (!ctx_.head_detector) {
      // No detector for head frames: trust the map.
      aimHeadAt(target_odom);
      Seen seen;
      seen.image = grab();
      seen.center_odom = target_odom;
      seen.mask = maskAround(seen.image, target_odom, target);
      if (std::count(seen.mask.begin(), seen.mask.end(), 1) < 30) return std::nullopt;
      return seen;
    }
    const std::vector<float> text = encoder.encode(query::parseQuery(request_.pick).object);
    const float threshold = query::defaultMinSimilarity(ctx_.perception.info());
    // Look at where the map says, then around it (the object may have moved a little), then
    // where the map says once more: a detector misses an object in a frame now and then (the
    // labels backend's miss_rate; seed 5's orange mug was missed in the first three).
    // On an anchor the map holds no such object on (a scan that passed it by): its whole top,
    // aimed at in turn from one end to the other along its longer side (seed 10's apple lay 0.45 m
    // from the middle of a 1.2 m dresser, out of the views round the middle).
    struct Look {
      Eigen::Vector3d at_odom;
      double offset_m;
    };
    std::vector<Look> looks = {{target_odom, 0}, {target_odom, 0.35}, {target_odom, -0.35}, {target_odom, 0}};
    if (target.on_anchor) {
      const Eigen::Vector3d size = target.max_map - target.min_map;
      const int along = size.x() >= size.y() ? 0 : 1;
      const double reach = std::max(0.0, 0.5 * size[along] - 0.15);
      Eigen::Vector3d step = Eigen::Vector3d::Zero();
      step[along] = reach;
      looks = {{target_odom, 0}, {mapToOdom(target.center_map + step), 0}, {mapToOdom(target.center_map - step), 0},
               {target_odom, 0}};
    }
    for (const Look& look : looks) {
      checkTime(deadline, "looking for " + withArticle(request_.pick));
      aimHeadAt(look.at_odom, look.offset_m);
      const RgbdImage image = grab();
      auto best = findInstance(image, text, threshold, target_odom, Refind::any, target.look_radius);
      if (!best) continue;
      // Seen from an aim off to one side, or cut by the frame's edge: look straight at it once
      // more, so that the grasp has the whole object (a mug half out of the frame gives grasps
      // whose centres fall outside its mask).
      if (look.offset_m != 0 || look.at_odom != target_odom || touchesEdge(best->image, best->mask)) {
        aimHeadAt(best->center_odom);
        if (auto centred = findInstance(grab(), text, threshold, best->center_odom, Refind::same_object)) return centred;
      }
      return best;
    }
    return std::nullopt;
  }

  /// Whether a mask reaches the image's border.
  static bool touchesEdge(const RgbdImage& image, const std::vector<std::uint8_t>& mask) {
    const int w = image.depthWidth(), h = image.depthHeight();
    if (w <= 0 || h <= 0) return false;
    const auto at = [&](int u, int v) {
      const std::size_t k = static_cast<std::size_t>(v) * w + u;
      return k < mask.size() && mask[k];
    };
    for (int u = 0; u < w; ++u)
      if (at(u, 0) || at(u, h - 1)) return true;
    for (int v = 0; v < h; ++v)
      if (at(0, v) || at(w - 1, v)) return true;
    return false;
  }

  /// What findInstance looks for: the object the request names anywhere round the expected spot,
  /// or the one already found there, seen again (after a failed grasp, or re-centred), which must
  /// lie close to where it was but need not pass the colour test again: shading from another
  /// angle turns a white mug grey (mean sRGB 157 against 205 at first sight).
  enum class Refind { any, same_object };

  std::optional<Seen> findInstance(const RgbdImage& image, const std::vector<float>& text, float threshold,
                                   const Eigen::Vector3d& near_odom, Refind refind = Refind::any,
                                   double look_radius = kSeenMaxDistance) {
    const auto instances = ctx_.head_detector->detect(image, ++frame_key_, stop_);
    const std::string color = query::parseQuery(request_.pick).color;
    std::optional<Seen> best;
    double best_cost = std::numeric_limits<double>::infinity();
    std::ostringstream seen;
    seen.precision(2);
    for (const auto& instance : instances) {
      const float sim = perception::similarity(instance.embedding, text);
      const auto center = maskCentroid(image, instance.mask);
      seen << (seen.tellp() > 0 ? ", " : "") << instance.label << " " << sim;
      if (center) seen << " at " << (center->head<2>() - near_odom.head<2>()).norm() << " m";
      if (std::getenv("OKROBOT_TASK_DEBUG") && !color.empty())
        if (const auto rgb = query::maskMeanRgb(image, instance.mask))
          seen << " (rgb " << int((*rgb)[0]) << " " << int((*rgb)[1]) << " " << int((*rgb)[2]) << ")";
      if (sim < threshold || !center) continue;
      const double d = (center->head<2>() - near_odom.head<2>()).norm();
      if (d >= (refind == Refind::same_object ? kRefindMaxDistance : look_radius)) continue;
      auto cost = rankingCost(image, instance.mask, d, color);
      if (!cost && refind == Refind::same_object) cost = d;
      if (!cost || *cost >= best_cost) continue;
      best_cost = *cost;
      best = Seen{image, instance.mask, *center};
    }
    last_seen_ = seen.str().empty() ? "nothing" : seen.str();
    if (const char* dir = std::getenv("OKROBOT_TASK_DEBUG_DIR")) {  // developers: what the camera saw
      std::ofstream f(std::string(dir) + "/frame" + std::to_string(frame_key_) + ".ppm", std::ios::binary);
      f << "P6 " << image.rgb_width << " " << image.rgb_height << " 255\n";
      f.write(reinterpret_cast<const char*>(image.rgb.data()), static_cast<std::streamsize>(image.rgb.size()));
      std::fprintf(stderr, "frame %llu: %s | ids %zu\n", static_cast<unsigned long long>(frame_key_), last_seen_.c_str(),
                   image.instance_ids.size());
    }
    return best;
  }

  // ------------------------------------------------------------------ grasping
  bool grasp(Seen seen, const perception::TextEncoder& encoder, std::string* reason) {
    const double deadline = ctx_.robot.clockNow() + options_.grasp_timeout_s;
    for (int attempt = 1; attempt <= std::max(1, options_.max_grasp_attempts); ++attempt) {
      checkTime(deadline, "grasping");
      if (attempt > 1) {
        ++outcome_.attempts;
        report(Phase::grasping, phaseStart(Phase::grasping), -1, "grasp attempt " + std::to_string(attempt), attempt);
        // Re-centre and re-perceive: the object may have been pushed by the last try.
        retractArm();
        const std::vector<float> text = encoder.encode(query::parseQuery(request_.pick).object);
        aimHeadAt(seen.center_odom);
        // Two frames: a detector misses an object now and then (the labels backend's miss_rate).
        std::optional<Seen> again;
        for (int look = 0; look < 2 && !again; ++look)
          again = findInstance(grab(), text, query::defaultMinSimilarity(ctx_.perception.info()), seen.center_odom,
                               Refind::same_object);
        if (!again) {
          *reason = "lost sight of " + withArticle(request_.pick) + " after a failed grasp";
          return false;
        }
        seen = *again;
      }
      const Pose2D base = ctx_.robot.state().odom_pose;
      const Eigen::Isometry3d T_base_odom = planarPose(base).inverse();
      manipulation::GraspOptions go;
      go.reach = [&](const manipulation::Grasp& g) {
        const bool ok = router_.solve(g, T_base_odom).has_value();
        if (std::getenv("OKROBOT_TASK_DEBUG")) {
          const Eigen::Vector3d c = T_base_odom * g.center, a = T_base_odom.linear() * g.approach;
          std::fprintf(stderr, "[task] grasp %s at (%.3f, %.3f, %.3f) approach (%.2f, %.2f, %.2f) in the base: %s\n",
                       manipulation::graspSourceName(g.source), c.x(), c.y(), c.z(), a.x(), a.y(), a.z(),
                       ok ? "reached" : router_.lastIkFailure().c_str());
        }
        return ok;
      };
      const manipulation::GraspResult proposals = manipulation::proposeGrasp(seen.image, seen.mask, go);
      if (!proposals.found) {
        *reason = "no grasp for the " + query::parseQuery(request_.pick).object + ": " + proposals.message +
                  (proposals.reason == manipulation::GraspFailure::unreachable
                       ? " (unreachable; last IK: " + router_.lastIkFailure() + ")"
                       : "");
        if (proposals.reason == manipulation::GraspFailure::unreachable) {
          unreached_grasp_ = true;
          unreached_beyond_ = router_.lastIkBeyond();
          return false;
        }
        if (std::getenv("OKROBOT_TASK_DEBUG"))
          std::fprintf(stderr, "[task] grasp attempt %d: %s\n", attempt, proposals.message.c_str());
        cloud_blocked_ = proposals.reason == manipulation::GraspFailure::all_colliding;
        continue;
      }
      // Try the ranked grasps in order (attempt k starts at the k-th best), the first whose arm
      // motion is clear of what the map and the camera show.
      std::vector<manipulation::Grasp> ranked = proposals.ranked;
      if (ranked.empty()) ranked.push_back(proposals.best);
      const std::vector<Eigen::Vector3d> obstacles =
          graspObstacles(seen.image, seen.mask, ctx_.map.voxels, odomFromMap3(), Eigen::Vector2d(base.x, base.y));
      {
        // For the lift after the grasp, without the robot's own points as the camera saw them: from
        // the grasp pose the points the gripper then touches would be taken for the robot (the
        // board over a shelf's object, 4 cm above the wrist).
        std::vector<Eigen::Vector3d> base_points;
        base_points.reserve(obstacles.size());
        for (const auto& p : obstacles) base_points.push_back(T_base_odom * p);
        const ArmMotionCheck seen(ctx_.model, std::move(base_points), currentJoints());
        grasp_obstacles_.clear();
        for (const auto& p : seen.obstaclePoints()) grasp_obstacles_.push_back(T_base_odom.inverse() * p);
      }
      const ChosenGrasp choice =
          router_.choose(ranked, static_cast<std::size_t>(attempt - 1), obstacles, T_base_odom, currentJoints(), stop_);
      if (!choice.chosen) {
        if (choice.blocked.empty()) {
          if (std::getenv("OKROBOT_TASK_DEBUG")) std::fprintf(stderr, "[task] grasp attempt %d: no grasp chosen from %zu\n", attempt, ranked.size());
          continue;
        }
        *reason = "every grasp's arm motion is blocked (unreachable: " + choice.blocked + ")";
        unreached_grasp_ = true;
        return false;
      }
      const SolvedGrasp& chosen = *choice.chosen;
      cloud_blocked_ = false;
      recordGrasp(chosen.grasp);
      if (executeGrasp(chosen.plan)) {
        recordHold(seen.center_odom);
        return true;
      }
      *reason = "the gripper closed on nothing (" + std::to_string(attempt) + " tries)";
      if (std::getenv("OKROBOT_TASK_DEBUG")) std::fprintf(stderr, "[task] grasp attempt %d: %s\n", attempt, reason->c_str());
    }
    return false;
  }

  bool executeGrasp(const GraspPlan& plan) {
    ctx_.robot.setMode("position");
    moveJoints({{"gripper_aperture", plan.aperture}, {"joint_arm", 0.0}}, "open the gripper");
    const auto& pre = plan.waypoints.front();
    // The base first, with the arm in and the wrist tucked; then the arm's moves as routeArm
    // checked them from there (lift and wrist with the arm in, so the arm extends level at the
    // right height).
    if (std::abs(plan.base_translation) > 1e-3)
      moveJoints({{"translate_mobile_base", plan.base_translation}}, "line up the base");
    if (std::abs(plan.base_rotation) > 1e-3)
      moveJoints({{"rotate_mobile_base", plan.base_rotation}}, "turn the base");
    if (!plan.planned.empty()) {
      runTrajectory(trajectoryThrough(plan.planned, 0.15), "move to the pre-grasp round an obstacle");
    } else {
      for (const ArmMove& move : plan.to_pre) moveJoints(move.targets, move.what);
    }
    // The approach: slower near the object, as the method does.
    robot::JointTrajectory approach;
    approach.joint_names = {"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch", "joint_wrist_roll"};
    double t = 0;
    model::JointValues previous = pre;
    for (std::size_t k = 1; k < plan.waypoints.size(); ++k) {
      const auto& w = plan.waypoints[k];
      t += motionSeconds(previous, w, k == 1 ? 0.1 : 0.04);
      robot::TrajectoryPoint p;
      for (const auto& name : approach.joint_names) p.positions.push_back(w.at(name));
      p.time_from_start_s = t;
      approach.points.push_back(p);
      previous = w;
    }
    double slid = 0;
    if (plan.slide.empty()) {
      runTrajectory(approach, "approach the object");
    } else {
      // Base and arm in turns along the approach: 12 cm, then 4 cm steps.
      for (std::size_t k = 1; k < plan.waypoints.size(); ++k) {
        const double step = plan.slide[k - 1] - slid;
        if (std::abs(step) > 1e-3) moveJoints({{"translate_mobile_base", step}}, "slide the base along the approach");
        slid = plan.slide[k - 1];
        moveJoints(jointTargets(plan.waypoints[k]), "approach the object", 0.8);
      }
    }
    moveJoints({{"gripper_aperture", kGripperClosed}}, "close the gripper", 2.0);
    ctx_.robot.sleepFor(0.3, stop_);
    const double aperture = jointNow("gripper_aperture");
    if (aperture > kGripperHolding) {
      grasp_base_moves_ = {plan.base_translation, plan.base_rotation, slid};
      grasp_approach_ = {plan.waypoints, plan.slide};
      return true;
    }
    // Missed: open and back off along the approach.
    moveJoints({{"gripper_aperture", plan.aperture}}, "open the gripper");
    moveJoints(jointTargets(pre), "back off");
    if (std::abs(slid) > 1e-3) moveJoints({{"translate_mobile_base", -slid}}, "slide the base back");
    return false;
  }

  /// The wrist and the object's centre in the gripper's frame, as the fingers hold it (Held).
  void recordHold(const Eigen::Vector3d& object_center_odom) {
    const model::JointValues q = currentJoints();
    const Eigen::Isometry3d T_odom_grip =
        planarPose(ctx_.robot.state().odom_pose) * ctx_.model.linkPose("link_grasp_center", q);
    held_.hold = HeldObject{{q.at("joint_wrist_yaw"), q.at("joint_wrist_pitch"), q.at("joint_wrist_roll")},
                            T_odom_grip.inverse() * object_center_odom};
  }

  void recordGrasp(const manipulation::Grasp& g) {
    held_ = Held{g.center, 0.5 * g.width + kHeldSlack, std::nullopt};
    TaskPlan::GraspRecord record;
    record.center = mapFromOdom3(g.center);
    const Eigen::Vector2d a2 = rotateToMap(g.approach.head<2>());
    record.approach = Eigen::Vector3d(a2.x(), a2.y(), g.approach.z());
    record.width = g.width;
    record.score = g.rescored;
    record.source = manipulation::graspSourceName(g.source);
    outcome_.plan.grasp = record;
    if (std::getenv("OKROBOT_TASK_DEBUG_DIR"))  // developers: the grasp executed (odom frame)
      std::fprintf(stderr, "grasp %s at (%.3f, %.3f, %.3f) approach (%.2f, %.2f, %.2f) width %.3f\n",
                   record.source.c_str(), g.center.x(), g.center.y(), g.center.z(), g.approach.x(), g.approach.y(),
                   g.approach.z(), g.width);
  }

  void liftAndStow() {
    ctx_.robot.setMode("position");
    const double lift = jointNow("joint_lift");
    // The same check as the grasp's moves, from here: inside a shelf the board above is close, and
    // a gripper pitched up for a high grasp comes back under it.
    const Eigen::Isometry3d T_base_odom = planarPose(ctx_.robot.state().odom_pose).inverse();
    std::vector<Eigen::Vector3d> points;
    points.reserve(grasp_obstacles_.size());
    // Nor the object's own points that its mask and box left (an apple's seen only from above):
    // it comes up with the fingers closed round it, which would seem to sweep through them, and
    // with no lift the fingers then drag through the bowl's rim (seed 6).
    for (const auto& p : grasp_obstacles_)
      if ((p - held_.center_odom).norm() > held_.radius) points.push_back(T_base_odom * p);
    // The robot's own points were dropped where the camera saw them (grasp); only those inside the
    // links now (the object in the fingers) go. The near margin for the gripper, which starts
    // round the object on its support.
    ArmMotionOptions from_grasp;
    from_grasp.self_margin_m = 0;
    const ArmMotionCheck check(ctx_.model, std::move(points), currentJoints(), from_grasp);
    const auto clear = [&](const ArmMove& move) { return check.check({move}).clear; };
    // Off its support only a little (skipped when even that would touch the board above), or as
    // much more as the arm then needs to come back clear of what is round the object: fingers
    // round an apple in a bowl would drag through the bowl's rim.
    const ArmMove back{{{"joint_arm", 0.0}}, "retract the arm", true};
    std::optional<ArmMove> up;
    for (const double by : {0.03, 0.06, 0.10, 0.15}) {
      const ArmMove try_up{{{"joint_lift", std::min(1.05, lift + by)}}, "lift the object", true};
      const ArmMotionResult r = check.check({try_up, back});
      if (std::getenv("OKROBOT_TASK_DEBUG"))
        std::fprintf(stderr, "[task] lift by %.2f m then retract (%zu points): %s\n", by, check.pointCount(),
                     r.clear ? "clear" : r.why.c_str());
      if (r.clear) {
        up = try_up;
        break;
      }
    }
    // None clear (the gripper came in at a slant past a shelf's side panel, which the arm drawn
    // straight back would sweep through): back out the way the gripper came in, lifted as the
    // object is, to the pre-grasp, and in from there.
    if (!up && backOutAlongApproach(check, std::min(1.05, lift + 0.03) - lift)) {
      carryAndUndoBaseMoves(check, lift);
      return;
    }
    if (const ArmMove little{{{"joint_lift", std::min(1.05, lift + 0.03)}}, "lift the object", true};
        !up && clear(little))
      up = little;
    // Nothing clear either way (the fingers closed round an apple within millimetres of the
    // camera's points of the bowl's rim): straight up is the way the gripper came down, and the
    // arm dragged back through the rim is what met the bowl (seed 6).
    if (const ArmMove out{{{"joint_lift", std::min(1.05, lift + 0.10)}}, "lift the object", true}; !up && !clear(back)) {
      if (std::getenv("OKROBOT_TASK_DEBUG")) std::fprintf(stderr, "[task] no lift clear, nor the retract: straight up\n");
      up = out;
    }
    if (up) moveJoints(up->targets, up->what);
    moveJoints(back.targets, back.what);
    carryAndUndoBaseMoves(check, lift);
  }

  /// Backs the object out the way the gripper came in: up by `raised` (off its support), then the
  /// last grasp's approach in reverse at that height (arm moves and base slides in turns, as the
  /// approach made them) to the pre-grasp, then the arm in; each checked with `check` (from the
  /// grasp pose) first. False, with nothing moved, when any of it would hit.
  bool backOutAlongApproach(const ArmMotionCheck& check, double raised) {
    const GraspApproach& a = grasp_approach_;
    if (a.waypoints.size() < 2) return false;
    const bool slides = !a.slide.empty();
    if (slides && a.slide.size() + 1 != a.waypoints.size()) return false;
    // Base x along the approach at waypoint k (0 at the pre-grasp), relative to where it is now.
    const auto slidAt = [&](std::size_t k) { return slides && k > 0 ? a.slide[k - 1] : 0.0; };
    const double now = slidAt(a.waypoints.size() - 1);
    struct Step {
      model::JointValues arm;  // arm targets (lift raised)
      double base_to = 0;      // then the base slides to here (relative to now)
    };
    std::vector<Step> steps;
    model::JointValues q = check.start();
    q["joint_lift"] += raised;
    std::string why = check.checkSegment(check.start(), q, true);
    for (std::size_t k = a.waypoints.size() - 1; k-- > 0 && why.empty();) {
      const double at = slidAt(k + 1) - now;
      model::JointValues next = applyTargets(q, jointTargets(a.waypoints[k]));
      next["joint_lift"] += raised;
      why = check.movedBase({at, 0, 0}).checkSegment(q, next, true);
      const double to = slidAt(k) - now;
      const int n = static_cast<int>(std::ceil(std::abs(to - at) / 0.01));
      for (int i = 1; i <= n && why.empty(); ++i)
        why = check.movedBase({at + (to - at) * i / n, 0, 0}).checkSegment(next, next, true);
      steps.push_back({next, to});
      q = next;
    }
    if (why.empty()) {
      const double to = steps.empty() ? 0.0 : steps.back().base_to;
      model::JointValues in = q;
      in["joint_arm"] = 0.0;
      why = check.movedBase({to, 0, 0}).checkSegment(q, in, true);
    }
    if (std::getenv("OKROBOT_TASK_DEBUG"))
      std::fprintf(stderr, "[task] back out along the approach, then retract: %s\n", why.empty() ? "clear" : why.c_str());
    if (!why.empty()) return false;
    moveJoints({{"joint_lift", check.start().at("joint_lift") + raised}}, "lift the object");
    double base_at = 0;
    for (const Step& step : steps) {
      moveJoints(jointTargets(step.arm), "back out along the approach");
      if (std::abs(step.base_to - base_at) > 1e-3)
        moveJoints({{"translate_mobile_base", step.base_to - base_at}}, "slide the base back along the approach");
      base_at = step.base_to;
    }
    moveJoints({{"joint_arm", 0.0}}, "retract the arm");
    // The slides are undone: what carryAndUndoBaseMoves then undoes is the turn and line-up.
    grasp_base_moves_.slid += base_at;
    return true;
  }

  /// After the arm came in with the object: up to carry height where clear, and the grasp's base
  /// moves undone.
  void carryAndUndoBaseMoves(const ArmMotionCheck& check, double lift) {
    // Carry height, unless something overhead is in the way: then drive at this height.
    const double carry = std::max(kCarryLift, std::min(1.05, lift + 0.08));
    const ArmMove raise{{{"joint_lift", carry}}, "carry height", true};
    if (std::abs(carry - jointNow("joint_lift")) > 0.01 && check.check({{{{"joint_arm", 0.0}}, "retract", true}, raise}).clear)
      moveOrGoBack("joint_lift", carry, "carry height", "lower the lift again");
    // Back to where the base parked, the way it came (slides, turn, line-up undone in reverse):
    // the grasp's moves may have taken it deeper beside the furniture than the planner let it
    // park, where it cannot turn out. A move the robot refuses leaves it where it is.
    const GraspBaseMoves moved = grasp_base_moves_;
    grasp_base_moves_ = {};
    if (std::abs(moved.slid) > 1e-3) tryBaseMove("translate_mobile_base", -moved.slid);
    if (std::abs(moved.turn) > 1e-3) tryBaseMove("rotate_mobile_base", -moved.turn);
    if (std::abs(moved.line_up) > 1e-3) tryBaseMove("translate_mobile_base", -moved.line_up);
  }

  /// One relative base move in position mode. One the robot does not complete (blocked) is left
  /// where it ended: the callers' moves are optional.
  void tryBaseMove(const std::string& joint, double value) {
    const double speed = joint == "rotate_mobile_base" ? 0.5 : 0.1;
    if (std::getenv("OKROBOT_TASK_DEBUG")) {
      const Pose2D at = robotInMap();
      std::fprintf(stderr, "[task] %s by %.3f from (%.2f, %.2f, %.2f)\n", joint.c_str(), value, at.x, at.y, at.yaw);
    }
    const robot::TrajectoryResult r =
        ctx_.robot.runTrajectory(robot::JointTrajectory::to({{joint, value}}, std::abs(value) / speed + 0.3), {}, stop_);
    if (!r.succeeded() && stop_.stopRequested()) throw Abort{FailCode::canceled, "canceled while moving the base"};
  }

  void requireHolding(const std::string& when) {
    if (jointNow("gripper_aperture") <= kGripperHolding)
      throw Abort{FailCode::object_dropped, withArticle(request_.pick) + " slipped out of the gripper " + when};
  }

  // ------------------------------------------------------------------ the drop
  /// Where to aim for a drop on `place` (dropHeight over its top), in the order to try: its centre; when
  /// it is larger than the arm's spare reach, the point of its top (kept 0.1 m inside the edges)
  /// nearest the robot, then the middles of its four sides (as far inside).
  std::vector<Eigen::Vector3d> dropAims(const Target& place) const {
    const double z = dropHeight(place.max_map.z(), kDropClearance, ik_);
    std::vector<Eigen::Vector3d> aims = {{place.center_map.x(), place.center_map.y(), z}};
    const Eigen::Vector2d lo = place.min_map.head<2>(), hi = place.max_map.head<2>();
    if ((hi - lo).maxCoeff() < 2 * kArmSpareExtension) return aims;
    const Eigen::Vector2d margin = ((hi - lo) / 2).cwiseMin(Eigen::Vector2d(0.1, 0.1));
    const Eigen::Vector2d a = lo + margin, b = hi - margin;
    const Pose2D robot = robotInMap();
    const Eigen::Vector2d nearest = Eigen::Vector2d(robot.x, robot.y).cwiseMax(a).cwiseMin(b);
    const Eigen::Vector2d mid = (a + b) / 2;
    for (const Eigen::Vector2d& p : {nearest, Eigen::Vector2d(a.x(), mid.y()), Eigen::Vector2d(b.x(), mid.y()),
                                     Eigen::Vector2d(mid.x(), a.y()), Eigen::Vector2d(mid.x(), b.y())}) {
      bool seen = false;
      for (const auto& q : aims) seen = seen || (q.head<2>() - p).norm() < 0.15;
      if (!seen) aims.push_back({p.x(), p.y(), z});
    }
    return aims;
  }

  /// The drop point on `place`, seen from where the robot stands, near `aim_map` (what it drove to reach).
  Eigen::Vector3d dropPointAt(const Target& place, const Eigen::Vector3d& aim_map, const perception::TextEncoder& encoder) {
    const Eigen::Vector3d place_odom = mapToOdom(Eigen::Vector3d(aim_map.x(), aim_map.y(), place.center_map.z()));
    aimHeadAt(place_odom);
    const RgbdImage image = grab();
    receptacle_frame_ = image;
    std::vector<std::uint8_t> mask;
    if (ctx_.head_detector) {
      const query::ParsedQuery parsed = query::parseQuery(request_.place);
      const std::vector<float> text = encoder.encode(parsed.object);
      const float threshold = query::defaultMinSimilarity(ctx_.perception.info());
      const auto instances = ctx_.head_detector->detect(image, ++frame_key_, stop_);
      double best = std::numeric_limits<double>::infinity();
      for (const auto& instance : instances) {
        if (perception::similarity(instance.embedding, text) < threshold) continue;
        const auto center = maskCentroid(image, instance.mask);
        if (!center) continue;
        const double d = (center->head<2>() - place_odom.head<2>()).norm();
        if (d >= 1.0) continue;
        const auto cost = rankingCost(image, instance.mask, d, parsed.color);
        if (cost && *cost < best) {
          best = *cost;
          mask = instance.mask;
        }
      }
    }
    if (mask.empty()) mask = maskAround(image, place_odom, place);
    manipulation::DropOptions drop;
    const Pose2D base = ctx_.robot.state().odom_pose;
    // The robot frame of the method: x forward from the robot towards the receptacle.
    Eigen::Isometry3d T_world_robot = Eigen::Isometry3d::Identity();
    const double heading = std::atan2(place_odom.y() - base.y, place_odom.x() - base.x);
    T_world_robot.linear() = Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T_world_robot.translation() = Eigen::Vector3d(base.x, base.y, 0);
    drop.T_world_robot = T_world_robot;
    const manipulation::DropResult r = manipulation::dropPoint(image, mask, drop);
    if (!r.found) return aim_map;  // the map's receptacle box as the fallback: 0.2 m over its top
    return mapFromOdom3(r.point_world);
  }

  /// Drops over `drop_map`; when the arm cannot reach it (the strip the camera saw runs deeper into a
  /// large receptacle than the arm), over `aim_map`, the point the base was placed to reach.
  void drop(const Eigen::Vector3d& drop_map, const Eigen::Vector3d& aim_map) {
    const double deadline = ctx_.robot.clockNow() + options_.drop_timeout_s;
    ctx_.robot.setMode("position");
    const Pose2D base = ctx_.robot.state().odom_pose;
    const model::JointValues now = currentJoints();
    const Eigen::Vector3d drop_base = planarPose(base).inverse() * mapToOdom(drop_map);
    std::vector<model::IkSolution> ways = dropSolutions(ctx_.model, ik_, drop_base, held_.hold, now);
    outcome_.plan.drop_point = drop_map;
    if (ways.empty()) {
      const std::string first = ik_.solve({drop_base, std::nullopt}).message;
      // Over the aim, or a few centimetres nearer the robot when the arm falls just short of it
      // (0.7 cm at seed 7's sink): within a receptacle the base was placed to reach.
      const Eigen::Vector3d aim_base = planarPose(base).inverse() * mapToOdom(aim_map);
      Eigen::Vector3d towards(-aim_base.x(), -aim_base.y(), 0);
      towards = towards.norm() > 1e-6 ? towards.normalized() : Eigen::Vector3d::Zero();
      for (const double nearer : {0.0, 0.01, 0.02, 0.03, 0.05}) {
        ways = dropSolutions(ctx_.model, ik_, aim_base + nearer * towards, held_.hold, now);
        if (!ways.empty()) {
          outcome_.plan.drop_point = mapFromOdom3(planarPose(base) * (aim_base + nearer * towards));
          break;
        }
      }
      if (ways.empty()) throw Abort{FailCode::drop_failed, "the drop point is out of reach: " + first};
    }
    checkTime(deadline, "dropping");
    // The first way whose lift and reach are clear (a wrist pitched down as it picked the object
    // reaches lower into a box than a level one).
    std::optional<std::pair<model::IkSolution, double>> chosen;
    std::string first_hit;
    for (const model::IkSolution& way : ways) {
      std::string hit;
      // Its base moves first (seed 8's base turned into a wall for a drop into a box).
      if (const auto at = baseMovesHit(live_.grid(), robotInMap(), way.base_translation_m, way.base_rotation_rad,
                                       baseFootprint(), kTurnMargin)) {
        if (first_hit.empty())
          first_hit = "the base's line-up and turn would meet the obstacle at (" + fmt(at->x()) + ", " + fmt(at->y()) + ")";
        continue;
      }
      if (const std::optional<double> lift = clearDropLift(way, &hit)) {
        chosen.emplace(way, *lift);
        break;
      }
      if (first_hit.empty()) first_hit = hit;
    }
    if (!chosen)
      throw Abort{FailCode::drop_failed, "every way to reach over " + withArticle(request_.place) + " hits something: " + first_hit};
    const auto& [s, lift] = *chosen;
    // Lift first (over the rim), then base, then reach out, open, retract.
    moveJoints({{"joint_lift", lift}}, "lift over the receptacle");
    if (std::abs(s.base_translation_m) > 1e-3)
      moveJoints({{"translate_mobile_base", s.base_translation_m}}, "line up the base");
    if (std::abs(s.base_rotation_rad) > 1e-3) moveJoints({{"rotate_mobile_base", s.base_rotation_rad}}, "turn the base");
    model::JointValues reach = s.joints;
    reach["joint_lift"] = lift;
    moveJoints(jointTargets(reach), "reach over the receptacle");
    checkTime(deadline, "dropping");
    // Wider than it holds the object, not just to the usual opening: fingers that closed on a
    // large object stopped near that opening, and opening only to it does not let go.
    moveJoints({{"gripper_aperture", std::min(kGripperWidest, std::max(kGripperOpen, jointNow("gripper_aperture") + 0.2))}},
               "open the gripper");
    ctx_.robot.sleepFor(0.5, stop_);
    moveJoints({{"joint_arm", 0.0}}, "retract the arm");
    moveJoints({{"joint_wrist_yaw", kStowYaw}, {"gripper_aperture", 0.0}}, "stow the wrist");
  }

  /// The lift for the drop `s`: its own (never lower than the lift is now), or (where the arm's moves there would hit what the head
  /// camera saw of the receptacle and round it: a cupboard over a sink, a shelf above a box) up to
  /// 0.3 m higher in 5 cm steps, the same check as a grasp's moves. None clear: nullopt, and
  /// `why` names what the arm would hit.
  std::optional<double> clearDropLift(const model::IkSolution& s, std::string* why) {
    if (!receptacle_frame_) return std::max(jointNow("joint_lift"), s.joints.at("joint_lift"));
    // The frame's points in the base frame after the drop's small line-up; none within 12 cm of
    // the grasp centre (the held object hangs there, and moves with the gripper).
    const Pose2D base = ctx_.robot.state().odom_pose;
    const Eigen::Isometry3d T_base_world =
        planarPose({s.base_translation_m, 0, s.base_rotation_rad}).inverse() * planarPose(base).inverse();
    const model::JointValues start = currentJoints();
    const Eigen::Vector3d held = ctx_.model.linkPose("link_grasp_center", start).translation();
    std::vector<Eigen::Vector3d> world;
    appendPoints(*receptacle_frame_, 2, world);
    std::vector<Eigen::Vector3d> points;
    points.reserve(world.size());
    for (const auto& p : world) {
      const Eigen::Vector3d q = T_base_world * p;
      if (q.z() > 0.03 && (q - held).norm() > 0.12) points.push_back(q);
    }
    const ArmMotionCheck check(ctx_.model, std::move(points), start);
    const auto top = ctx_.model.limits("joint_lift");
    for (double raise = 0; raise <= 0.3 + 1e-9; raise += 0.05) {
      const double lift = std::max(start.at("joint_lift"), s.joints.at("joint_lift") + raise);
      if (top && lift > top->second) break;
      model::JointValues reach = s.joints;
      reach["joint_lift"] = lift;
      const ArmMotionResult r =
          check.check({{{{"joint_lift", lift}}, "lift over the receptacle"}, {jointTargets(reach), "reach over the receptacle"}});
      if (r.clear) return lift;
      if (why->empty()) *why = r.why;
    }
    return std::nullopt;
  }

  // ------------------------------------------------------------------ robot helpers
  /// Sets the lift so that the retracted gripper hangs `z` metres above the floor (0.2..1.05 m of lift).
  void raiseArmTo(double z) {
    const model::JointValues q = currentJoints();
    const double offset = ctx_.model.linkPose("link_grasp_center", q).translation().z() - q.at("joint_lift");
    const double lift = std::clamp(z - offset, 0.2, 1.05);
    // Something overhead where the robot stands now (a shelf): drive at the old height instead.
    if (std::abs(lift - q.at("joint_lift")) > 0.02)
      moveOrGoBack("joint_lift", lift, "set the lift for driving", "lower the lift again");
  }

  /// Moves one joint to `target`; when that hits something, back to where it was.
  void moveOrGoBack(const std::string& joint, double target, const std::string& what, const std::string& back) {
    const double was = jointNow(joint);
    try {
      moveJoints({{joint, target}}, what);
    } catch (const Abort& abort) {
      if (abort.message.find("hit something") == std::string::npos) throw;
      moveJoints({{joint, was}}, back);
    }
  }

  /// Arm in and the wrist turned in over the base (with what it holds): a gripper left pointing out
  /// of the arm's side sweeps walls and furniture the planners' footprint disc passes clear of.
  void stowForDriving() {
    ctx_.robot.setMode("position");
    if (jointNow("joint_arm") > 0.02) moveJoints({{"joint_arm", 0.0}}, "retract the arm");
    if (std::abs(jointNow("joint_wrist_yaw") - kStowYaw) > 0.1)
      moveOrGoBack("joint_wrist_yaw", kStowYaw, "turn the wrist in for driving", "turn the wrist back");
  }

  void retractArm() {
    ctx_.robot.setMode("position");
    moveJoints({{"joint_arm", 0.0}}, "retract the arm");
  }

  void moveHead(double pan, double tilt) {
    ctx_.robot.setMode("position");
    moveJoints({{"joint_head_pan", pan}, {"joint_head_tilt", tilt}}, "point the head");
  }

  /// Pan/tilt that put `target_odom` (shifted sideways by `offset_m` in the image) at the image centre.
  void aimHeadAt(const Eigen::Vector3d& target_odom, double offset_m = 0) {
    const Pose2D base = ctx_.robot.state().odom_pose;
    const Eigen::Vector3d t = planarPose(base).inverse() * target_odom;
    double pan = jointNow("joint_head_pan"), tilt = jointNow("joint_head_tilt");
    model::JointValues q = currentJoints();
    const auto project = [&](double p, double tl) {
      q["joint_head_pan"] = p;
      q["joint_head_tilt"] = tl;
      const Eigen::Isometry3d T_base_cam = ctx_.model.linkPose("camera_color_optical_frame", q);
      const Eigen::Vector3d c = T_base_cam.inverse() * t;
      return Eigen::Vector2d(c.x() / std::max(c.z(), 1e-3) - offset_m / std::max(c.z(), 0.3),
                             c.y() / std::max(c.z(), 1e-3));
    };
    // Coarse search over the joint ranges for the view that looks most nearly at the target (the
    // projection is meaningless while the target is behind the camera), then Newton on the pixel error.
    const auto off_axis = [&](double p, double tl) {
      q["joint_head_pan"] = p;
      q["joint_head_tilt"] = tl;
      const Eigen::Vector3d c = ctx_.model.linkPose("camera_color_optical_frame", q).inverse() * t;
      return std::acos(std::clamp(c.z() / std::max(c.norm(), 1e-9), -1.0, 1.0));
    };
    double best = 1e9;
    for (double p = -3.9; p <= 1.5; p += 0.1)
      for (double tl = -1.53; tl <= 0.79; tl += 0.1)
        if (const double a = off_axis(p, tl); a < best) best = a, pan = p, tilt = tl;
    for (int it = 0; it < 12; ++it) {
      const Eigen::Vector2d e = project(pan, tilt);
      if (e.norm() < 1e-3) break;
      const double h = 1e-4;
      Eigen::Matrix2d J;
      J.col(0) = (project(pan + h, tilt) - e) / h;
      J.col(1) = (project(pan, tilt + h) - e) / h;
      if (std::abs(J.determinant()) < 1e-9) break;
      const Eigen::Vector2d step = J.inverse() * e;
      pan = std::clamp(pan - std::clamp(step.x(), -0.3, 0.3), -3.9, 1.5);
      tilt = std::clamp(tilt - std::clamp(step.y(), -0.3, 0.3), -1.53, 0.79);
    }
    moveHead(pan, tilt);
  }

  RgbdImage grab() {
    ctx_.robot.sleepFor(0.15, stop_);  // let the head settle
    return robot::toRgbdImage(ctx_.robot.cameraFrame(5.0));
  }

  void moveJoints(const std::vector<std::pair<std::string, double>>& targets, const std::string& what,
                  double min_seconds = 0.5) {
    const model::JointValues now = currentJoints();
    double seconds = min_seconds;
    for (const auto& [name, value] : targets) {
      const auto it = now.find(name);
      const double from = it == now.end() ? 0.0 : it->second;
      double speed = 0.8;  // rad/s
      if (name == "joint_lift" || name == "joint_arm") speed = 0.15;
      if (name == "translate_mobile_base") speed = 0.1;
      if (name == "rotate_mobile_base") speed = 0.5;
      if (name == "gripper_aperture") speed = 0.6;
      const double distance = name == "translate_mobile_base" || name == "rotate_mobile_base"
                                  ? std::abs(value)
                                  : std::abs(value - from);
      seconds = std::max(seconds, distance / speed + 0.3);
    }
    runTrajectory(robot::JointTrajectory::to(targets, seconds), what);
  }

  void runTrajectory(const robot::JointTrajectory& trajectory, const std::string& what) {
    const robot::TrajectoryResult r = ctx_.robot.runTrajectory(trajectory, {}, stop_);
    if (r.succeeded()) return;
    if (stop_.stopRequested()) throw Abort{FailCode::canceled, "canceled while trying to " + what};
    const robot::RobotState state = ctx_.robot.state();
    if (!state.connected) throw Abort{FailCode::robot_link_lost, "the robot link dropped while trying to " + what};
    if (state.runstopped) throw Abort{FailCode::runstopped, "the robot was run-stopped while trying to " + what};
    const std::string why = r.error_string.empty() ? robot::goalStatusName(r.status) : r.error_string;
    if (why.find("collision") != std::string::npos)
      throw Abort{phase_ == Phase::dropping ? FailCode::drop_failed : FailCode::grasp_failed,
                  "the arm hit something while trying to " + what + ": " + why};
    throw Abort{phase_ == Phase::dropping ? FailCode::drop_failed : FailCode::grasp_failed,
                "the robot refused to " + what + ": " + why};
  }

  /// A trajectory through joint-space waypoints (the first is where the arm is), each leg timed
  /// for the lift and arm at `speed` m/s and the wrist at 0.8 rad/s.
  static robot::JointTrajectory trajectoryThrough(const std::vector<model::JointValues>& waypoints, double speed) {
    robot::JointTrajectory trajectory;
    trajectory.joint_names = {"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch", "joint_wrist_roll"};
    double t = 0;
    for (std::size_t k = 1; k < waypoints.size(); ++k) {
      double leg = motionSeconds(waypoints[k - 1], waypoints[k], speed);
      for (const char* wrist : {"joint_wrist_yaw", "joint_wrist_pitch", "joint_wrist_roll"})
        leg = std::max(leg, std::abs(waypoints[k].at(wrist) - waypoints[k - 1].at(wrist)) / 0.8);
      t += leg;
      robot::TrajectoryPoint p;
      for (const auto& name : trajectory.joint_names) p.positions.push_back(waypoints[k].at(name));
      p.time_from_start_s = t;
      trajectory.points.push_back(p);
    }
    return trajectory;
  }

  static double motionSeconds(const model::JointValues& from, const model::JointValues& to, double speed) {
    double d = 0;
    for (const auto& [name, value] : to) {
      const auto it = from.find(name);
      if (it != from.end() && (name == "joint_lift" || name == "joint_arm")) d = std::max(d, std::abs(value - it->second));
    }
    return std::max(0.3, d / speed);
  }

  double jointNow(const std::string& name) const {
    const robot::RobotState state = ctx_.robot.state();
    if (name == "joint_arm") {
      if (const auto v = state.joint("wrist_extension")) return *v;
      double sum = 0;
      bool any = false;
      for (const char* seg : {"joint_arm_l0", "joint_arm_l1", "joint_arm_l2", "joint_arm_l3"})
        if (const auto v = state.joint(seg)) sum += *v, any = true;
      return any ? sum : 0.0;
    }
    return state.joint(name).value_or(0.0);
  }

  model::JointValues currentJoints() const {
    model::JointValues q;
    for (const char* name : {"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch", "joint_wrist_roll",
                             "joint_head_pan", "joint_head_tilt", "gripper_aperture"})
      q[name] = jointNow(name);
    return q;
  }

  double armXOffset() const {
    // x of the grasp centre in base_link with the arm out and the wrist straight: where the arm's line lies.
    model::JointValues q = currentJoints();
    q["joint_arm"] = 0.3;
    q["joint_wrist_yaw"] = 0;
    q["joint_wrist_pitch"] = 0;
    q["joint_wrist_roll"] = 0;
    return ctx_.model.linkPose("link_grasp_center", q).translation().x();
  }

  // ------------------------------------------------------------------ frames and points
  Pose2D robotInMap() const { return map_from_odom_.apply(ctx_.robot.state().odom_pose); }

  /// odom <- map as a 3-D transform (a turn about z and a shift; heights are the same in both).
  Eigen::Isometry3d odomFromMap3() const {
    const Transform2D t = map_from_odom_.inverse();
    return planarPose({t.x, t.y, t.yaw});
  }

  Eigen::Vector3d mapToOdom(const Eigen::Vector3d& p) const {
    const Eigen::Vector2d q = map_from_odom_.inverse().apply(Eigen::Vector2d(p.x(), p.y()));
    return {q.x(), q.y(), p.z()};
  }

  Eigen::Vector3d mapFromOdom3(const Eigen::Vector3d& p) const {
    const Eigen::Vector2d q = map_from_odom_.apply(Eigen::Vector2d(p.x(), p.y()));
    return {q.x(), q.y(), p.z()};
  }

  Eigen::Vector2d rotateToMap(const Eigen::Vector2d& v) const {
    const double c = std::cos(map_from_odom_.yaw), s = std::sin(map_from_odom_.yaw);
    return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
  }

  static void appendPoints(const RgbdImage& image, int step, std::vector<Eigen::Vector3d>& out) {
    for (int v = 0; v < image.depthHeight(); v += step)
      for (int u = 0; u < image.depthWidth(); u += step) {
        const float z = image.depth[static_cast<std::size_t>(v) * image.depthWidth() + u];
        if (!(z > 0.1f) || z > 4.0f) continue;
        out.push_back(image.T_world_camera * image.intrinsics.unproject(u, v, z));
      }
  }

  /// The rank of an instance of the object word `distance` metres from where it is expected, seen
  /// in `image`: that distance, less kColorMetres times how well its measured colour fits `color`
  /// (a full match without a colour word or RGB: nothing to tell instances apart by). nullopt when
  /// the colour fits less than kMinColorMatch: not it.
  static std::optional<double> rankingCost(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                                           double distance, const std::string& color) {
    double match = 1;
    if (!color.empty())
      if (const auto rgb = query::maskMeanRgb(image, mask))
        match = query::colorMatch(color, query::srgbToLab((*rgb)[0], (*rgb)[1], (*rgb)[2])).value_or(0.0);
    if (match < kMinColorMatch) return std::nullopt;
    return distance - kColorMetres * match;
  }

  static std::optional<Eigen::Vector3d> maskCentroid(const RgbdImage& image, const std::vector<std::uint8_t>& mask) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (int v = 0; v < image.depthHeight(); ++v)
      for (int u = 0; u < image.depthWidth(); ++u) {
        const std::size_t k = static_cast<std::size_t>(v) * image.depthWidth() + u;
        if (k >= mask.size() || !mask[k]) continue;
        const float z = image.depth[k];
        if (!(z > 0.1f) || z > 4.0f) continue;
        sum += image.T_world_camera * image.intrinsics.unproject(u, v, z);
        ++n;
      }
    if (n < 20) return std::nullopt;
    return sum / n;
  }

  /// Without a detector: the pixels whose points fall inside the target's map box (grown 3 cm).
  std::vector<std::uint8_t> maskAround(const RgbdImage& image, const Eigen::Vector3d&, const Target& target) const {
    std::vector<std::uint8_t> mask(image.depthPixels(), 0);
    const Eigen::Vector3d lo = target.min_map - Eigen::Vector3d::Constant(0.03);
    const Eigen::Vector3d hi = target.max_map + Eigen::Vector3d::Constant(0.03);
    for (int v = 0; v < image.depthHeight(); ++v)
      for (int u = 0; u < image.depthWidth(); ++u) {
        const std::size_t k = static_cast<std::size_t>(v) * image.depthWidth() + u;
        const float z = image.depth[k];
        if (!(z > 0.1f) || z > 4.0f) continue;
        const Eigen::Vector3d p = mapFromOdom3(image.T_world_camera * image.intrinsics.unproject(u, v, z));
        if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) mask[k] = 1;
      }
    return mask;
  }

  void updateLive(const RgbdImage& image) {
    if (!options_.update_map) return;
    std::vector<Eigen::Vector3d> points_odom;
    appendPoints(image, 4, points_odom);
    const Pose2D base = ctx_.robot.state().odom_pose;
    std::vector<Eigen::Vector3d> points_map;
    points_map.reserve(points_odom.size());
    for (const auto& p : points_odom) {
      if (std::hypot(p.x() - base.x, p.y() - base.y) < kSelfRadius) continue;  // the robot itself, what it carries
      points_map.push_back(mapFromOdom3(p));
    }
    const Eigen::Vector3d base_map = mapFromOdom3(Eigen::Vector3d(base.x, base.y, 0));
    live_.update(points_map, mapFromOdom3(image.T_world_camera.translation()), {base_map.head<2>(), kSelfRadius});
  }

  // ------------------------------------------------------------------ planning helpers
  /// The map with the live grid, inflated by the map's own radius (level 0), kWideInflation (1),
  /// kWiderInflation (2) or kNarrowInflation (kNarrowLevel), and its planner; rebuilt when the
  /// live grid changed.
  struct LivePlanner {
    std::shared_ptr<mapping::MapResult> map;
    std::unique_ptr<planning::PathPlanner> planner;
    std::uint64_t version = ~0ull;
  };

  const LivePlanner& livePlanner(int level) {
    LivePlanner& lp = live_planners_[level];
    if (lp.planner && lp.version == live_.version()) return lp;
    lp.map = std::make_shared<mapping::MapResult>();
    lp.map->grid = live_.grid();
    if (level == kNarrowLevel) {
      lp.map->grid = narrowGrid(lp.map->grid);
    } else if (const double inflation = level == 2 ? kWiderInflation : kWideInflation;
               level > 0 && lp.map->grid.inflation_radius < inflation) {
      lp.map->grid.inflated = mapping::inflateObstacles(lp.map->grid, inflation);
      lp.map->grid.largest_free_region_cells =
          mapping::largestFreeRegion(lp.map->grid.inflated, lp.map->grid.width, lp.map->grid.height);
    }
    lp.map->floor = ctx_.map.floor;
    lp.map->T_scan_map = ctx_.map.T_scan_map;
    lp.map->options = ctx_.map.options;
    lp.map->perception = ctx_.map.perception;
    lp.planner = std::make_unique<planning::PathPlanner>(lp.map->grid);
    lp.version = live_.version();
    return lp;
  }

  static LiveGridOptions liveOptions(const mapping::MapResult& map) {
    LiveGridOptions o;
    o.obstacle_min_z = map.options.obstacle_min_z;
    o.obstacle_max_z = map.options.obstacle_max_z;
    return o;
  }

  // ------------------------------------------------------------------ reporting
  void enter(Phase phase, int attempt = 1) {
    closePhase();
    phase_ = phase;
    phase_started_ = ctx_.robot.clockNow();
    TaskUpdate u;
    u.phase = phase;
    u.progress = phaseStart(phase);
    u.attempt = attempt;
    u.message = phaseName(phase);
    u.phase_changed = true;
    if (on_update_) on_update_(u);
    if (stop_.stopRequested()) throw Abort{FailCode::canceled, std::string("canceled before ") + phaseName(phase)};
  }

  void closePhase() {
    if (phase_started_ < 0) return;
    const double now = ctx_.robot.clockNow();
    if (!outcome_.timings.empty() && outcome_.timings.back().phase == phase_)
      outcome_.timings.back().seconds += now - phase_started_;
    else
      outcome_.timings.push_back({phase_, now - phase_started_});
    phase_started_ = now;
  }

  void report(Phase phase, double progress, double remaining, const std::string& message, int attempt = 1) {
    if (!on_update_) return;
    TaskUpdate u;
    u.phase = phase;
    u.progress = progress;
    u.distance_remaining_m = remaining;
    u.attempt = attempt;
    u.message = message;
    on_update_(u);
  }

  void checkTime(double deadline, const std::string& what) const {
    if (stop_.stopRequested()) throw Abort{FailCode::canceled, "canceled while " + what};
    if (ctx_.robot.clockNow() > deadline) throw Abort{FailCode::timeout, "timed out while " + what};
  }

  void fail(FailCode code, const std::string& message) {
    closePhase();
    outcome_.succeeded = false;
    outcome_.code = code;
    outcome_.message = message;
    outcome_.phase = phase_;
  }

  static FailCode codeFor(Code code) {
    switch (code) {
      case Code::canceled: return FailCode::canceled;
      case Code::timeout: return FailCode::timeout;
      case Code::robot_link_lost:
      case Code::unavailable: return FailCode::robot_link_lost;
      default: return FailCode::interrupted;
    }
  }

  void safeStop() {
    try {
      ctx_.robot.setBaseVelocity(0, 0);
      ctx_.robot.stop();
    } catch (const std::exception&) {
      // the link is gone: the driver stops the base on its own after 0.5 s without cmd_vel
    }
  }

  const TaskContext& ctx_;
  const PickDropRequest& request_;
  const TaskOptions& options_;
  const std::function<void(const TaskUpdate&)>& on_update_;
  const StopToken& stop_;
  model::StretchIk ik_;
  GraspRouter router_;
  Transform2D map_from_odom_;
  LiveGrid live_;
  /// By level: the map's own inflation, kWideInflation (planned with first), kWiderInflation,
  /// kNarrowInflation (kNarrowLevel).
  LivePlanner live_planners_[4];
  /// The head camera's frame of the receptacle (dropPointAt), for the drop's arm check.
  std::optional<RgbdImage> receptacle_frame_;
  bool was_blocked_ = false;  ///< the base was blocked on a leg of this job
  /// Set when a grasp was beyond the arm from where the base stood (`was`, map frame): the next
  /// placement for the object is the nearest other one.
  struct NearStand {
    Eigen::Vector2d was;
    double max_arm = kArmMaxExtension;  ///< the arm's extension to the target from the stand, at most
  };
  std::optional<NearStand> near_stand_;
  /// Stands (map x, y) from which every grasp's arm motion was blocked, for this target.
  std::vector<Eigen::Vector2d> blocked_stands_;
  /// The base's moves of the grasp that held, undone after the lift.
  struct GraspBaseMoves {
    double line_up = 0;  ///< metres along x, before the arm moved
    double turn = 0;     ///< radians
    double slid = 0;     ///< metres along x, along the approach
  };
  GraspBaseMoves grasp_base_moves_;
  /// The last grasp's approach (GraspPlan's waypoints, pre-grasp first, and slides), for the way
  /// back out (liftAndStow).
  struct GraspApproach {
    std::vector<model::JointValues> waypoints;
    std::vector<double> slide;
  };
  GraspApproach grasp_approach_;
  /// Where the base went on its last path (odom poses, one each 5 cm or 0.15 rad), for
  /// retraceArrival.
  std::vector<Pose2D> arrival_odom_;
  std::optional<VoxelOccupancy> occupancy_;
  std::vector<std::uint8_t> subcells_;  ///< boxSafe: the voxels' obstacle subcells of the map, built once
  bool never_seen_ = false;  ///< the last candidate's perception found nothing (object_not_found)
  bool may_back_out_ = true;            ///< boxSafe may plan a path that backs out first (once per leg)
  std::vector<Eigen::Vector3d> grasp_obstacles_;  ///< odom points round the object at the last grasp (graspObstacles)
  /// Where the last grasp held the object (odom) and how far round its centre the object reaches.
  struct Held {
    Eigen::Vector3d center_odom = Eigen::Vector3d::Zero();
    double radius = 0;
    std::optional<HeldObject> hold;  ///< once the fingers closed on it (dropSolutions)
  };
  Held held_;
  bool unreached_grasp_ = false;
  /// ... and how far beyond the arm's reach its IK found the grasp (0: not too far).
  double unreached_beyond_ = 0;  ///< the last grasp() failed for reach or blocked motions, not a miss
  /// The last grasp() ended with every proposal meeting the cloud round the object: another
  /// stand's view may give one that does not.
  bool cloud_blocked_ = false;
  std::string last_seen_;  ///< what the last detection saw (label, similarity, distance), for messages
  Phase phase_ = Phase::localizing;
  double phase_started_ = -1;
  std::uint64_t frame_key_ = 0;
  TaskOutcome outcome_;
};

}  // namespace

TaskOutcome runPickDrop(const TaskContext& context, const PickDropRequest& request, const TaskOptions& options,
                        const std::function<void(const TaskUpdate&)>& on_update, const StopToken& stop) {
  if (request.pick.empty()) throw Error(Code::invalid_argument, "say what to pick up", "pick");
  if (request.place.empty()) throw Error(Code::invalid_argument, "say where to drop it", "place");
  Job job(context, request, options, on_update, stop);
  return job.run();
}

}  // namespace okrobot::task
