#include "engine/core/config.h"

#include <gtest/gtest.h>

#include <fstream>

#include "engine/core/error.h"

namespace okrobot {
namespace {

Error configError(const std::string& yaml, const std::vector<std::string>& overrides = {},
                  const std::vector<PluginChoice>& choices = {}) {
  try {
    parseConfig(yaml, overrides, choices);
  } catch (const Error& e) {
    return e;
  }
  ADD_FAILURE() << "expected an invalid_config error for: " << yaml;
  return Error(Code::internal, "none");
}

TEST(Config, DefaultsWhenEmpty) {
  const Config c = parseConfig("", {});
  EXPECT_EQ(c.server.listen, "127.0.0.1:8080");
  EXPECT_EQ(c.server.max_connections, 256);
  EXPECT_TRUE(c.auth.tokens.empty());
  EXPECT_EQ(c.robot.link, "none");
  EXPECT_EQ(c.uploads.max_bytes, 8ull << 30);
  EXPECT_EQ(c.storePath(), "./data/okrobot.db");
}

TEST(Config, ShippedFileParsesAndMatchesBuiltInDefaults) {
  const Config file = loadConfig(std::string(OKROBOT_SOURCE_DIR) + "/config/okrobot.yaml", {});
  const Config builtin = parseConfig("", {});
  EXPECT_EQ(file.server.listen, builtin.server.listen);
  EXPECT_EQ(file.server.max_body_bytes, builtin.server.max_body_bytes);
  EXPECT_EQ(file.events.client_queue, builtin.events.client_queue);
  EXPECT_EQ(file.uploads.max_bytes, builtin.uploads.max_bytes);
  EXPECT_EQ(file.robot.link_timeout_s, builtin.robot.link_timeout_s);
  // Every known key is documented in the shipped file.
  std::ifstream in(std::string(OKROBOT_SOURCE_DIR) + "/config/okrobot.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const auto& key : configKeys()) {
    const auto leaf = key.substr(key.find('.') + 1);
    EXPECT_NE(text.find("  " + leaf + ":"), std::string::npos) << key << " is not documented";
  }
}

TEST(Config, OverridesApplyInOrder) {
  const Config c = parseConfig("server:\n  max_connections: 10\n",
                               {"server.max_connections=20", "auth.tokens=[abc, def]", "log.level=debug"});
  EXPECT_EQ(c.server.max_connections, 20);
  EXPECT_EQ(c.auth.tokens, (std::vector<std::string>{"abc", "def"}));
  EXPECT_EQ(c.log.level, "debug");
}

TEST(Config, UnknownKeysNameTheKey) {
  auto e = configError("server:\n  listn: 1.2.3.4:1\n");
  EXPECT_EQ(e.code(), Code::invalid_config);
  EXPECT_EQ(e.field(), "server.listn");
  EXPECT_NE(std::string(e.what()).find("server.listen"), std::string::npos) << "lists the known keys";
  EXPECT_EQ(configError("", {"bogus.key=1"}).field(), "bogus.key");
  EXPECT_EQ(configError("nothing: 1\n").field(), "nothing");
}

TEST(Config, OutOfRangeAndWrongTypes) {
  EXPECT_EQ(configError("server:\n  max_connections: 0\n").field(), "server.max_connections");
  EXPECT_EQ(configError("server:\n  max_connections: 1.5\n").field(), "server.max_connections");
  EXPECT_EQ(configError("robot:\n  dds_domain: 300\n").field(), "robot.dds_domain");
  const std::vector<PluginChoice> links = {{"robot.link", {"dds", "none"}}};
  EXPECT_EQ(configError("robot:\n  link: ros1\n", {}, links).field(), "robot.link");
  EXPECT_EQ(configError("log:\n  format: xml\n").field(), "log.format");
  EXPECT_EQ(configError("auth:\n  tokens: abc\n").field(), "auth.tokens");
  EXPECT_EQ(configError("auth:\n  allow_open: maybe\n").field(), "auth.allow_open");
  EXPECT_EQ(configError("server:\n  listen: nonsense\n").field(), "server.listen");
  EXPECT_EQ(configError("server:\n  listen: 1.2.3.4:99999\n").field(), "server.listen");
  EXPECT_EQ(configError("", {"server.max_connections"}).code(), Code::invalid_config);
}

TEST(Config, NonLoopbackNeedsTokensOrAllowOpen) {
  EXPECT_EQ(configError("", {"server.listen=0.0.0.0:8080"}).field(), "auth.tokens");
  EXPECT_NO_THROW(parseConfig("", {"server.listen=0.0.0.0:8080", "auth.tokens=[secret]"}));
  EXPECT_NO_THROW(parseConfig("", {"server.listen=0.0.0.0:8080", "auth.allow_open=true"}));
  EXPECT_NO_THROW(parseConfig("", {"server.listen=[::1]:0"}));
}

TEST(Config, HostPort) {
  EXPECT_EQ(parseHostPort("127.0.0.1:0", "k"), (std::pair<std::string, std::uint16_t>{"127.0.0.1", 0}));
  EXPECT_EQ(parseHostPort("[::1]:8080", "k"), (std::pair<std::string, std::uint16_t>{"::1", 8080}));
  EXPECT_THROW(parseHostPort(":80", "k"), Error);
  EXPECT_THROW(parseHostPort("host:", "k"), Error);
}

}  // namespace
}  // namespace okrobot

namespace okrobot {
namespace {

TEST(ConfigPlugins, UnknownPluginNameListsTheRegisteredOnes) {
  const std::vector<PluginChoice> links = {{"robot.link", {"dds", "none"}}};
  EXPECT_EQ(parseConfig("robot:\n  link: dds\n", {}, links).robot.link, "dds");
  try {
    parseConfig("", {"robot.link=ros1"}, links);
    FAIL() << "expected invalid_config";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "robot.link");
    EXPECT_NE(std::string(e.what()).find("'ros1' is not one of: dds, none"), std::string::npos) << e.what();
  }
  // The list comes from the caller's registry, not from the config code.
  const std::vector<PluginChoice> more = {{"robot.link", {"dds", "none", "ros1"}}};
  EXPECT_EQ(parseConfig("", {"robot.link=ros1"}, more).robot.link, "ros1");
  EXPECT_THROW(parseConfig("", {}, {{"no.such_key", {"a"}}}), Error);
}

TEST(ConfigPlugins, QueueLimitIsValidated) {
  EXPECT_EQ(parseConfig("", {}).engine.queue_limit, 256);
  EXPECT_EQ(parseConfig("engine:\n  queue_limit: 8\n", {}).engine.queue_limit, 8);
  EXPECT_EQ(configError("engine:\n  queue_limit: 0\n").field(), "engine.queue_limit");
}

}  // namespace
}  // namespace okrobot
