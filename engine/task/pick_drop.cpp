// The pick-and-drop state machine. (Being written: until it lands runPickDrop answers
// not_implemented.)
#include "engine/task/pick_drop.h"

#include "engine/core/error.h"
#include "engine/robot/robot_link.h"

namespace okrobot::task {

std::optional<GateFailure> checkGates(const robot::RobotState& state, const TaskOptions& options) {
  if (!state.connected)
    return GateFailure{FailCode::robot_link_lost, "the robot is not connected (no joint_states)"};
  if (state.runstopped) return GateFailure{FailCode::runstopped, "the robot is run-stopped: release the run-stop"};
  if (!state.homed) return GateFailure{FailCode::not_homed, "the robot is not homed: home it first"};
  if (state.battery_percentage >= 0 && state.battery_percentage < options.min_battery_fraction)
    return GateFailure{FailCode::low_battery, "battery at " + std::to_string(static_cast<int>(state.battery_percentage * 100)) +
                                                  "% is below the " +
                                                  std::to_string(static_cast<int>(options.min_battery_fraction * 100)) +
                                                  "% a job needs"};
  return std::nullopt;
}

TaskOutcome runPickDrop(const TaskContext&, const PickDropRequest&, const TaskOptions&,
                        const std::function<void(const TaskUpdate&)>&, const StopToken&) {
  throw Error(Code::not_implemented, "the pick-and-drop state machine is not written yet");
}

}  // namespace okrobot::task
