// DdsLink's robot clock against a fake rt/clock publisher (the robot side, written here): it
// follows a clock running 5x real time, sleepFor counts robot seconds, and when the clock stops
// it falls back to real time without going backwards. No simulator is needed.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "api/dds/rosgraph_msgs.h"
#include "engine/core/error.h"
#include "engine/robot/dds_link.h"
#include "engine/robot/dds_wire.h"
#include "engine/robot/stretch_names.h"
#include "tests/unit/engine/robot/dds_test_env.h"

namespace okrobot::robot {
namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Publishes rt/clock at 200 Hz: `origin` + rate * (wall time since start).
class FakeClock {
 public:
  FakeClock(int domain, double origin, double rate)
      : pp_(domain), writer_(pp_, rosgraph_msgs_msg_dds__Clock__desc, names::kClock, dds::QosSpec{false, false, 1}) {
    thread_ = std::thread([this, origin, rate] {
      const auto t0 = Clock::now();
      while (running_) {
        rosgraph_msgs_msg_dds__Clock_ c{};
        dds::toRosTime(origin + rate * since(t0), c.clock.sec, c.clock.nanosec);
        writer_.write(c);
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    });
  }
  ~FakeClock() { stop(); }
  void stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  std::uint32_t matched() const { return writer_.matched(); }

 private:
  dds::Participant pp_;
  dds::Writer<rosgraph_msgs_msg_dds__Clock_> writer_;
  std::atomic<bool> running_{true};
  std::thread thread_;
};

TEST(DdsLinkClock, SteadyWithoutAClock) {
  testing::useLoopbackDds();
  RobotLinkOptions o;
  o.link = "dds";
  o.domain = testing::uniqueDomain(61);
  o.urdf_path = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";
  DdsLink link(o);
  const double a = link.clockNow();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_NEAR(link.clockNow() - a, 0.25, 0.1);  // a 200 ms sleep, on a busy machine
  EXPECT_DOUBLE_EQ(link.clockRate(), 1.0);
}

TEST(DdsLinkClock, FollowsAFastClockThenFallsBackToRealTime) {
  testing::useLoopbackDds();
  const int domain = testing::uniqueDomain(62);
  RobotLinkOptions o;
  o.link = "dds";
  o.domain = domain;
  o.urdf_path = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";
  DdsLink link(o);
  const double origin = 1.7e9;
  FakeClock clock(domain, origin, 5.0);
  const auto start = Clock::now();
  ASSERT_TRUE([&] {
    while (since(start) < 10) {
      if (link.clockNow() > origin) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }()) << "rt/clock never reached the link";
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // a rate window or two
  const double a = link.clockNow();
  const auto t0 = Clock::now();
  double prev = a;
  bool monotonic = true;
  while (since(t0) < 1.0) {
    const double t = link.clockNow();
    monotonic &= t >= prev;
    prev = t;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const double rate = (link.clockNow() - a) / since(t0);
  EXPECT_TRUE(monotonic);
  EXPECT_NEAR(rate, 5.0, 0.5);
  EXPECT_NEAR(link.clockRate(), 5.0, 0.5);
  // The link's value is the publisher's now (within a few ms of wall time at 5x).
  EXPECT_NEAR(link.clockNow() - origin, 5.0 * since(start), 0.2);
  // sleepFor: robot seconds.
  const auto t1 = Clock::now();
  link.sleepFor(1.0, StopToken{});
  EXPECT_GT(since(t1), 0.15);
  EXPECT_LT(since(t1), 0.4);  // 0.2 s at 5x; 1 s would mean wall time
  StopToken stop;
  stop.requestStop();
  EXPECT_THROW(link.sleepFor(1.0, stop), Error);
  // The clock stops: after a second the link runs at real time from where the clock was.
  clock.stop();
  const double at_stop = link.clockNow();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const double later = link.clockNow();
  EXPECT_GE(later, at_stop);
  EXPECT_LT(later - at_stop, 2.5);  // extrapolating at 5x would be 7.5
  EXPECT_DOUBLE_EQ(link.clockRate(), 1.0);
  const double b = link.clockNow();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_NEAR(link.clockNow() - b, 0.25, 0.1);
}

}  // namespace
}  // namespace okrobot::robot
