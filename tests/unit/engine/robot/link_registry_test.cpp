#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "engine/core/config.h"
#include "engine/core/error.h"
#include "engine/robot/robot_link.h"

namespace okrobot::robot {
namespace {

TEST(LinkRegistry, ListsNoneAndDdsWithTheirKeys) {
  const auto& registry = linkRegistry();
  EXPECT_EQ(registry.configKey(), "robot.link");
  EXPECT_EQ(registry.names(), (std::vector<std::string>{"none", "dds"}));
  ASSERT_NE(registry.find("dds"), nullptr);
  EXPECT_EQ(registry.find("dds")->config_keys, (std::vector<std::string>{"robot.dds_domain", "robot.link_timeout_s"}));
  EXPECT_EQ(registry.find("ros1"), nullptr);
  // Every key a plugin says it reads is a real config key.
  const auto keys = configKeys();
  for (const auto& plugin : registry.plugins())
    for (const auto& key : plugin.config_keys)
      EXPECT_NE(std::find(keys.begin(), keys.end(), key), keys.end()) << plugin.name << " reads unknown " << key;
}

TEST(LinkRegistry, NoneLinkIsDisconnectedAndRefusesCommands) {
  RobotLinkOptions options;
  options.link = "none";
  const auto link = makeRobotLink(options);
  EXPECT_FALSE(link->state().connected);
  try {
    link->home();
    FAIL() << "expected unavailable";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::unavailable);
  }
}

TEST(LinkRegistry, UnknownLinkFailsStartUpListingTheValidOnes) {
  RobotLinkOptions options;
  options.link = "ros1";
  try {
    makeRobotLink(options);
    FAIL() << "expected invalid_config";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "robot.link");
    EXPECT_NE(std::string(e.what()).find("none, dds"), std::string::npos) << e.what();
  }
  // The config check the server runs at start-up reads the same registry.
  try {
    parseConfig("robot:\n  link: ros1\n", {}, {linkRegistry().choice()});
    FAIL() << "expected invalid_config";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "robot.link");
    EXPECT_NE(std::string(e.what()).find("none, dds"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace okrobot
