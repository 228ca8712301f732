#include "engine/planning/arm_planner.h"

#include <chrono>
#include <cmath>
#include <limits>

#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include "engine/core/error.h"

namespace okrobot::planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

model::JointValues toJoints(const ob::State* state) {
  const auto* s = state->as<ob::RealVectorStateSpace::StateType>();
  model::JointValues q;
  const auto& names = armPlanJoints();
  for (std::size_t k = 0; k < names.size(); ++k) q[names[k]] = s->values[k];
  return q;
}

double valueOr0(const model::JointValues& q, const std::string& name) {
  const auto it = q.find(name);
  return it == q.end() ? 0.0 : it->second;
}

// Only the joints this planner moves (other names in a request are ignored).
model::JointValues armOnly(const model::JointValues& q) {
  model::JointValues out;
  for (const auto& name : armPlanJoints()) out[name] = valueOr0(q, name);
  return out;
}

enum class Which { rrt_connect, prm };

class OmplArmPlanner final : public ArmPlanner {
 public:
  OmplArmPlanner(Which which, std::string name, const model::StretchModel& model, const ArmCollisionChecker& checker)
      : which_(which), name_(std::move(name)), model_(model), checker_(checker) {}

  std::string name() const override { return name_; }

  ArmPlan plan(const ArmPlanRequest& request, const StopToken& stop) const override {
    if (!(request.time_budget_s > 0) || !std::isfinite(request.time_budget_s))
      throw Error(Code::invalid_argument, "arm plan: time_budget_s must be > 0", "time_budget_s");
    if (!(request.check_step > 0) || !std::isfinite(request.check_step))
      throw Error(Code::invalid_argument, "arm plan: check_step must be > 0", "check_step");
    const auto t0 = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    ArmPlan out;
    out.planner = name_;
    const model::JointValues start = armOnly(request.start), goal = armOnly(request.goal);
    if (std::string why = checker_.whyInvalid(start); !why.empty()) {
      out.status = ArmPlanStatus::start_invalid;
      out.message = why;
      out.planning_s = elapsed();
      return out;
    }
    if (std::string why = checker_.whyInvalid(goal); !why.empty()) {
      out.status = ArmPlanStatus::goal_invalid;
      out.message = why;
      out.planning_s = elapsed();
      return out;
    }

    const auto& names = armPlanJoints();
    auto space = std::make_shared<ob::RealVectorStateSpace>(static_cast<unsigned>(names.size()));
    ob::RealVectorBounds bounds(static_cast<unsigned>(names.size()));
    for (std::size_t k = 0; k < names.size(); ++k) {
      const auto lim = *model_.limits(names[k]);
      bounds.setLow(static_cast<unsigned>(k), lim.first);
      bounds.setHigh(static_cast<unsigned>(k), lim.second);
    }
    space->setBounds(bounds);
    og::SimpleSetup ss(space);
    ss.setStateValidityChecker([this](const ob::State* s) { return checker_.valid(toJoints(s)); });
    // OMPL's resolution is a fraction of the space's largest extent (about 8.9 here: the wrist's
    // ranges dominate); convert the requested joint-space step.
    ss.getSpaceInformation()->setStateValidityCheckingResolution(
        std::min(1.0, request.check_step / space->getMaximumExtent()));
    ob::ScopedState<> from(space), to(space);
    for (std::size_t k = 0; k < names.size(); ++k) {
      from[k] = start.at(names[k]);
      to[k] = goal.at(names[k]);
    }
    ss.setStartAndGoalStates(from, to);
    // Any solution will do (PRM would otherwise keep improving until the budget is spent).
    auto objective = std::make_shared<ob::PathLengthOptimizationObjective>(ss.getSpaceInformation());
    objective->setCostThreshold(ob::Cost(std::numeric_limits<double>::infinity()));
    ss.setOptimizationObjective(objective);
    if (which_ == Which::prm)
      ss.setPlanner(std::make_shared<og::PRM>(ss.getSpaceInformation()));
    else
      ss.setPlanner(std::make_shared<og::RRTConnect>(ss.getSpaceInformation()));

    // Stop at the budget, or when the token says so (its own deadline included).
    const ob::PlannerTerminationCondition ptc = ob::plannerOrTerminationCondition(
        ob::timedPlannerTerminationCondition(request.time_budget_s),
        ob::PlannerTerminationCondition([&stop] { return stop.stopRequested(); }));
    const ob::PlannerStatus status = ss.solve(ptc);
    if (stop.reason() == StopReason::requested) {
      out.status = ArmPlanStatus::canceled;
      out.message = "canceled";
      out.planning_s = elapsed();
      return out;
    }
    if (status != ob::PlannerStatus::EXACT_SOLUTION) {
      out.status = ArmPlanStatus::no_plan;
      out.message = std::string("OMPL: ") + status.asString() + " within " + std::to_string(request.time_budget_s) + " s";
      out.planning_s = elapsed();
      return out;
    }
    if (request.simplify) {
      const double left = request.time_budget_s - elapsed();
      if (left > 0) ss.simplifySolution(left);
    }
    for (const ob::State* s : ss.getSolutionPath().getStates()) out.waypoints.push_back(toJoints(s));
    out.status = ArmPlanStatus::ok;
    out.planning_s = elapsed();
    return out;
  }

 private:
  Which which_;
  std::string name_;
  const model::StretchModel& model_;
  const ArmCollisionChecker& checker_;
};

}  // namespace

const std::vector<std::string>& armPlanJoints() {
  static const std::vector<std::string> names{"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch",
                                              "joint_wrist_roll"};
  return names;
}

std::string toString(ArmPlanStatus status) {
  switch (status) {
    case ArmPlanStatus::ok: return "ok";
    case ArmPlanStatus::start_invalid: return "start_invalid";
    case ArmPlanStatus::goal_invalid: return "goal_invalid";
    case ArmPlanStatus::no_plan: return "no_plan";
    case ArmPlanStatus::canceled: return "canceled";
  }
  return "unknown";
}

const Registry<ArmPlanner, const model::StretchModel&, const ArmCollisionChecker&>& armPlannerRegistry() {
  using R = Registry<ArmPlanner, const model::StretchModel&, const ArmCollisionChecker&>;
  static const R registry = [] {
    ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
    R r("planning.arm");
    r.add({"rrtconnect", "OMPL RRTConnect in joint space (bidirectional trees; fast single queries)", {},
           [](const model::StretchModel& m, const ArmCollisionChecker& c) -> std::unique_ptr<ArmPlanner> {
             return std::make_unique<OmplArmPlanner>(Which::rrt_connect, "rrtconnect", m, c);
           }});
    r.add({"prm", "OMPL PRM in joint space (a roadmap grown per call)", {},
           [](const model::StretchModel& m, const ArmCollisionChecker& c) -> std::unique_ptr<ArmPlanner> {
             return std::make_unique<OmplArmPlanner>(Which::prm, "prm", m, c);
           }});
    return r;
  }();
  return registry;
}

}  // namespace okrobot::planning
