#pragma once
/// What the in-process simulator tests share: Cyclone DDS on loopback and a domain per test
/// process (dds_test_env.h), the URDF, polling with a deadline, and a DdsLink connected to a
/// SimStretch on that domain.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>

#include "engine/robot/dds_link.h"
#include "engine/robot/robot_link.h"
#include "tests/unit/engine/robot/dds_test_env.h"

namespace okrobot::sim::testing {

using robot::testing::uniqueDomain;
using robot::testing::useLoopbackDds;

inline std::string urdf() { return std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf"; }

/// Polls `pred` every 10 ms until it holds or `seconds` pass; its last value.
template <class Pred>
bool waitFor(Pred pred, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return pred();
}

/// A DdsLink on `domain`, waited for (15 s) until it sees the simulator.
inline std::unique_ptr<robot::DdsLink> connect(int domain) {
  robot::RobotLinkOptions o;
  o.link = "dds";
  o.domain = domain;
  o.urdf_path = urdf();
  auto link = std::make_unique<robot::DdsLink>(o);
  EXPECT_TRUE(waitFor([&] { return link->state().connected; }, 15));
  return link;
}

}  // namespace okrobot::sim::testing
