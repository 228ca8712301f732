#include "engine/core/stop_token.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "engine/core/error.h"

namespace okrobot {
namespace {

using namespace std::chrono_literals;

Code thrownCode(const StopToken& t) {
  try {
    t.throwIfStopped();
  } catch (const Error& e) {
    return e.code();
  }
  return Code::internal;  // "did not throw"
}

TEST(StopToken, CopiesShareTheFlag) {
  StopToken a;
  StopToken b = a;
  EXPECT_FALSE(a.stopRequested());
  EXPECT_EQ(a.reason(), StopReason::none);
  EXPECT_NO_THROW(a.throwIfStopped());
  b.requestStop();
  EXPECT_TRUE(a.stopRequested());
  EXPECT_EQ(a.reason(), StopReason::requested);
  EXPECT_EQ(thrownCode(a), Code::canceled);
  EXPECT_FALSE(a.secondsLeft().has_value());
}

TEST(StopToken, DeadlineStopsAfterItsTime) {
  const StopToken parent;
  const StopToken t = StopToken::withDeadline(parent, 0.05);
  EXPECT_FALSE(t.stopRequested());
  ASSERT_TRUE(t.secondsLeft().has_value());
  EXPECT_GT(*t.secondsLeft(), 0.0);
  EXPECT_LE(*t.secondsLeft(), 0.05);
  std::this_thread::sleep_for(80ms);
  EXPECT_TRUE(t.stopRequested());
  EXPECT_EQ(t.reason(), StopReason::deadline);
  EXPECT_EQ(thrownCode(t), Code::timeout);
  EXPECT_LT(*t.secondsLeft(), 0.0);
  EXPECT_FALSE(parent.stopRequested()) << "a child's deadline must not stop its parent";
}

TEST(StopToken, DeadlineTokenStopsWhenParentIsCanceled) {
  const StopToken parent;
  const StopToken t = StopToken::withDeadline(parent, 3600);
  EXPECT_FALSE(t.stopRequested());
  parent.requestStop();
  EXPECT_TRUE(t.stopRequested());
  EXPECT_EQ(t.reason(), StopReason::requested);
  EXPECT_EQ(thrownCode(t), Code::canceled);
}

TEST(StopToken, StoppingAChildLeavesTheParentRunning) {
  const StopToken parent;
  const StopToken child = StopToken::withDeadline(parent, 3600);
  child.requestStop();
  EXPECT_TRUE(child.stopRequested());
  EXPECT_FALSE(parent.stopRequested());
}

TEST(StopToken, ZeroOrNegativeDeadlineIsExpired) {
  EXPECT_TRUE(StopToken::withDeadline(0).stopRequested());
  EXPECT_TRUE(StopToken::withDeadline(-1).stopRequested());
  EXPECT_FALSE(StopToken::withDeadline(10).stopRequested());
}

TEST(StopToken, AnyOfStopsWithEitherAndReportsNearestDeadline) {
  const StopToken a;
  const StopToken b = StopToken::withDeadline(3600);
  const StopToken both = StopToken::anyOf(a, b);
  EXPECT_FALSE(both.stopRequested());
  ASSERT_TRUE(both.secondsLeft().has_value());
  EXPECT_GT(*both.secondsLeft(), 3500);
  const StopToken tighter = StopToken::withDeadline(both, 1);
  EXPECT_LE(*tighter.secondsLeft(), 1.0);
  a.requestStop();
  EXPECT_TRUE(both.stopRequested());
  EXPECT_TRUE(tighter.stopRequested());
  EXPECT_FALSE(b.stopRequested());
}

TEST(StopToken, RequestedStopWinsOverPassedDeadline) {
  const StopToken t = StopToken::withDeadline(0);
  EXPECT_EQ(t.reason(), StopReason::deadline);
  t.requestStop();
  EXPECT_EQ(t.reason(), StopReason::requested);
}

}  // namespace
}  // namespace okrobot
