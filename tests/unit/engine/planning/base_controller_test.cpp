#include "engine/planning/base_controller.h"

#include <gtest/gtest.h>

#include <cmath>

namespace okrobot::planning {
namespace {

/// Integrate a unicycle at `dt` seconds per step until the controller is done (or `max_steps`).
struct Outcome {
  Pose2D pose;
  int steps = 0;
  bool done = false;
  double max_abs_v = 0;
  double max_abs_w = 0;
  bool phase_went_back = false;
};

Outcome simulate(const Pose2D& start, const Pose2D& goal, const BaseControllerOptions& options,
                 double dt = 0.02, int max_steps = 20000) {
  BaseController controller(goal, options);
  Outcome out;
  out.pose = start;
  BasePhase last = BasePhase::position;
  for (; out.steps < max_steps; ++out.steps) {
    const BaseCommand cmd = controller.step(out.pose);
    if (static_cast<int>(cmd.phase) < static_cast<int>(last)) out.phase_went_back = true;
    last = cmd.phase;
    if (cmd.done) {
      EXPECT_EQ(cmd.linear_mps, 0.0);
      EXPECT_EQ(cmd.angular_radps, 0.0);
      out.done = true;
      break;
    }
    out.max_abs_v = std::max(out.max_abs_v, std::abs(cmd.linear_mps));
    out.max_abs_w = std::max(out.max_abs_w, std::abs(cmd.angular_radps));
    // Midpoint integration of a differential-drive base.
    const double mid_yaw = out.pose.yaw + 0.5 * cmd.angular_radps * dt;
    out.pose.x += cmd.linear_mps * std::cos(mid_yaw) * dt;
    out.pose.y += cmd.linear_mps * std::sin(mid_yaw) * dt;
    out.pose.yaw = wrapAngle(out.pose.yaw + cmd.angular_radps * dt);
  }
  return out;
}

TEST(BaseController, ReachesGoalsInEveryDirectionWithinTolerance) {
  const BaseControllerOptions options;
  for (double bearing = -M_PI; bearing < M_PI; bearing += M_PI / 6) {
    for (double range : {0.03, 0.5, 2.0}) {
      const Pose2D start{0.2, -0.1, 0.3};
      const Pose2D goal{start.x + range * std::cos(bearing), start.y + range * std::sin(bearing), -bearing};
      const Outcome out = simulate(start, goal, options);
      ASSERT_TRUE(out.done) << "bearing " << bearing << " range " << range;
      EXPECT_LE(distance(out.pose, goal), 0.006) << "bearing " << bearing << " range " << range;
      EXPECT_LE(std::abs(angleDiff(goal.yaw, out.pose.yaw)), options.yaw_tolerance_rad + 1e-9);
      EXPECT_LE(out.max_abs_v, options.max_linear_mps + 1e-12);
      EXPECT_LE(out.max_abs_w, options.max_angular_radps + 1e-12);
      EXPECT_FALSE(out.phase_went_back);
    }
  }
}

TEST(BaseController, WithoutFinalYawKeepsTheArrivalHeading) {
  BaseControllerOptions options;
  options.final_yaw = false;
  const Pose2D goal{1.0, 0.0, 2.0};  // yaw ignored
  const Outcome out = simulate({0, 0, 0}, goal, options);
  ASSERT_TRUE(out.done);
  EXPECT_LE(distance(out.pose, goal), 0.006);
  EXPECT_NEAR(out.pose.yaw, 0.0, 0.05) << "no final turn";
}

TEST(BaseController, TurnsInPlaceBeforeDrivingToAGoalBehind) {
  BaseController controller({-1.0, 0.0, 0.0}, BaseControllerOptions{});
  const BaseCommand first = controller.step({0, 0, 0});
  EXPECT_EQ(first.phase, BasePhase::position);
  EXPECT_EQ(first.linear_mps, 0.0) << "heading error too large to drive";
  EXPECT_NE(first.angular_radps, 0.0);
  EXPECT_NEAR(first.distance_m, 1.0, 1e-12);
}

TEST(BaseController, AlreadyThereIsDoneAtOnceAndStaysDone) {
  BaseController controller({1.0, 2.0, 0.5}, BaseControllerOptions{});
  const BaseCommand c = controller.step({1.0, 2.0, 0.5});
  EXPECT_TRUE(c.done);
  EXPECT_EQ(toString(c.phase), "done");
  EXPECT_TRUE(controller.step({5.0, 5.0, 0.0}).done) << "done never goes back";
}

TEST(BaseController, GainsChangeTheMotion) {
  BaseControllerOptions slow;
  slow.max_linear_mps = 0.1;
  const Outcome fast_out = simulate({0, 0, 0}, {2, 0, 0}, BaseControllerOptions{});
  const Outcome slow_out = simulate({0, 0, 0}, {2, 0, 0}, slow);
  ASSERT_TRUE(fast_out.done && slow_out.done);
  EXPECT_GT(slow_out.steps, fast_out.steps * 2);
  EXPECT_LE(slow_out.max_abs_v, 0.1 + 1e-12);
}

}  // namespace
}  // namespace okrobot::planning
