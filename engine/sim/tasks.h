#pragma once
/// Pick-and-place tasks for a synthetic home with the queries a person would type, and the
/// ground truth to score them: which objects a query may mean, and where the robot can stand.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/sim/scene.h"

namespace okrobot::sim {

/// How a query names its object.
enum class QueryKind : std::uint8_t {
  plain,      ///< the label alone, and the label is unique: "banana"
  color,      ///< colour + label: "the red mug"
  on,         ///< "the mug on the coffee table"
  near,       ///< "the apple near the bowl"
  ambiguous,  ///< the label alone though several objects carry it: "mug" (any of them is right)
};

/// One query and every object it can rightly mean.
struct TaskQuery {
  std::string text;                    ///< what a person types
  QueryKind kind = QueryKind::plain;
  std::vector<std::uint16_t> matches;  ///< ids of all objects the text fits (>= 1)
};

/// A pick-and-place task that the Stretch can physically do in this scene.
struct Task {
  std::uint16_t pick_id = kNoInstance;   ///< the intended object
  std::uint16_t place_id = kNoInstance;  ///< the intended receptacle / surface
  TaskQuery pick;
  TaskQuery place;
  Eigen::Vector2d pick_stand_xy = Eigen::Vector2d::Zero();   ///< a free floor spot within reach of the object
  Eigen::Vector2d place_stand_xy = Eigen::Vector2d::Zero();  ///< same for the receptacle
};

/// What the robot can do (Stretch numbers, see REFERENCE.md section 4).
struct TaskOptions {
  std::uint64_t seed = 1;
  int max_tasks = 30;
  double robot_radius = 0.22;  ///< base footprint radius
  double min_reach = 0.15;     ///< horizontal distance from the base centre to the target, min ...
  double max_reach = 0.85;     ///< ... and max (arm 0.52 m + base offset + gripper)
  double max_height = 1.1;     ///< highest reachable support / drop height (lift range)
  double max_grip = 0.11;      ///< widest graspable dimension across the jaws
};

/// Reachability facts of one object, as the feasibility check saw them.
struct Reachability {
  bool reachable = false;                              ///< a free, connected spot within reach exists
  Eigen::Vector2d stand_xy = Eigen::Vector2d::Zero();  ///< the nearest such spot (if reachable)
};

/// Can the robot reach object `id` from free floor connected to the home's main free area?
Reachability reachability(const Scene& scene, std::uint16_t id, const TaskOptions& options = {});

/// Feasible tasks of `scene`, a mix of query kinds (ambiguous, colour, on, near included when the
/// scene allows). Deterministic per (scene, options). Thread-safe.
std::vector<Task> generateTasks(const Scene& scene, const TaskOptions& options = {});

/// Stable name of a query kind ("plain", "color", "on", "near", "ambiguous").
const char* queryKindName(QueryKind kind);

/// The task list as JSON text (format "okrobot-synth-tasks/1").
std::string tasksToJson(const Scene& scene, const std::vector<Task>& tasks);

}  // namespace okrobot::sim
