// The jobs.* keys and the webhooks list: defaults, the shipped file, bad values naming the key.
#include <gtest/gtest.h>

#include "engine/core/config.h"
#include "engine/core/error.h"

namespace okrobot {
namespace {

std::string errorField(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  try {
    parseConfig(yaml, overrides);
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config) << e.what();
    return e.field();
  }
  ADD_FAILURE() << "accepted: " << yaml;
  return "";
}

TEST(JobsConfig, ShippedFileMatchesTheBuiltInDefaults) {
  const Config file = loadConfig(std::string(OKROBOT_SOURCE_DIR) + "/config/okrobot.yaml", {});
  const JobsConfig builtin;
  EXPECT_EQ(file.jobs.min_battery_fraction, builtin.min_battery_fraction);
  EXPECT_EQ(file.jobs.max_grasp_attempts, builtin.max_grasp_attempts);
  EXPECT_EQ(file.jobs.navigate_timeout_s, builtin.navigate_timeout_s);
  EXPECT_EQ(file.jobs.queue_limit, builtin.queue_limit);
  EXPECT_EQ(file.jobs.idempotency_ttl_h, builtin.idempotency_ttl_h);
  EXPECT_EQ(file.jobs.webhook_max_attempts, builtin.webhook_max_attempts);
  EXPECT_EQ(file.jobs.update_map, builtin.update_map);
  EXPECT_TRUE(file.webhooks.empty());
}

TEST(JobsConfig, KeysAndOverridesApply) {
  const Config c = parseConfig("jobs:\n  max_grasp_attempts: 5\n  refine_localization: false\n",
                               {"jobs.idempotency_ttl_h=1", "jobs.min_battery_fraction=0.3"});
  EXPECT_EQ(c.jobs.max_grasp_attempts, 5);
  EXPECT_FALSE(c.jobs.refine_localization);
  EXPECT_EQ(c.jobs.idempotency_ttl_h, 1);
  EXPECT_EQ(c.jobs.min_battery_fraction, 0.3);
}

TEST(JobsConfig, BadValuesFailNamingTheKey) {
  EXPECT_EQ(errorField("jobs:\n  min_battery_fraction: 1.5\n"), "jobs.min_battery_fraction");
  EXPECT_EQ(errorField("jobs:\n  max_grasp_attempts: 0\n"), "jobs.max_grasp_attempts");
  EXPECT_EQ(errorField("jobs:\n  max_replans: 2.5\n"), "jobs.max_replans");
  EXPECT_EQ(errorField("jobs:\n  navigate_timeout_s: -1\n"), "jobs.navigate_timeout_s");
  EXPECT_EQ(errorField("jobs:\n  warp_drive: true\n"), "jobs.warp_drive");
  EXPECT_EQ(errorField("", {"jobs.queue_limit=0"}), "jobs.queue_limit");
}

TEST(JobsConfig, WebhooksAreCheckedOnce) {
  const Config c = parseConfig(
      "webhooks:\n  - url: http://127.0.0.1:8123/api/webhook/x\n    secret: 0123456789\n    events: [succeeded, failed]\n"
      "  - {url: 'http://ha.lan/hook', secret: abcdefgh, events: ['*']}\n",
      {});
  ASSERT_EQ(c.webhooks.size(), 2u);
  EXPECT_EQ(c.webhooks[0].url, "http://127.0.0.1:8123/api/webhook/x");
  EXPECT_EQ(c.webhooks[0].events, (std::vector<std::string>{"succeeded", "failed"}));
  EXPECT_EQ(c.webhooks[1].events, (std::vector<std::string>{"*"}));
  const Config o = parseConfig("", {"webhooks=[{url: 'http://h/x', secret: 12345678, events: [queued]}]"});
  ASSERT_EQ(o.webhooks.size(), 1u);
  EXPECT_EQ(o.webhooks[0].secret, "12345678");

  EXPECT_EQ(errorField("webhooks:\n  - {url: 'https://h/x', secret: 12345678, events: ['*']}\n"), "webhooks[0].url");
  EXPECT_EQ(errorField("webhooks:\n  - {url: 'h/x', secret: 12345678, events: ['*']}\n"), "webhooks[0].url");
  EXPECT_EQ(errorField("webhooks:\n  - {url: 'http://h/x', secret: short, events: ['*']}\n"), "webhooks[0].secret");
  EXPECT_EQ(errorField("webhooks:\n  - {url: 'http://h/x', secret: 12345678, events: [exploded]}\n"),
            "webhooks[0].events");
  EXPECT_EQ(errorField("webhooks:\n  - {url: 'http://h/x', secret: 12345678}\n"), "webhooks[0].events");
  EXPECT_EQ(errorField("webhooks:\n  - {url: 'http://h/x', secret: 12345678, events: ['*'], colour: red}\n"),
            "webhooks[0].colour");
  EXPECT_EQ(errorField("webhooks: {url: 'http://h/x'}\n"), "webhooks");
}

}  // namespace
}  // namespace okrobot
