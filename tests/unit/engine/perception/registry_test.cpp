// The perception backends by name: what perception.backend accepts, and the none backend.
#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/perception/perception.h"

namespace okrobot::perception {
namespace {

TEST(BackendRegistry, ListsLabelsTorchNoneInOrder) {
  EXPECT_EQ(backendRegistry().names(), (std::vector<std::string>{"labels", "torch", "none"}));
  EXPECT_EQ(backendRegistry().configKey(), "perception.backend");
  const auto* torch = backendRegistry().find("torch");
  ASSERT_NE(torch, nullptr);
  EXPECT_NE(std::find(torch->config_keys.begin(), torch->config_keys.end(), "perception.model_dir"),
            torch->config_keys.end());
}

TEST(BackendRegistry, UnknownNameFailsListingTheValidOnes) {
  PerceptionConfig config;
  config.backend = "owl";
  try {
    makeBackend(config);
    FAIL() << "expected invalid_config";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "perception.backend");
    const std::string what = e.what();
    EXPECT_NE(what.find("'owl'"), std::string::npos) << what;
    EXPECT_NE(what.find("labels, torch, none"), std::string::npos) << what;
  }
}

TEST(NoneBackend, IsGeometryOnly) {
  PerceptionConfig config;
  config.backend = "none";
  const auto backend = makeBackend(config);
  const BackendInfo info = backend->info();
  EXPECT_EQ(info.backend, "none");
  EXPECT_FALSE(info.semantic);
  EXPECT_EQ(info.embedding_dim, 0);
  EXPECT_EQ(backend->textEncoder(), nullptr);
  EXPECT_EQ(backend->makeDetector({}), nullptr) << "no detector, and no error on a real scan";
}

TEST(LabelsBackend, InfoAndOutOfRangeKnob) {
  PerceptionConfig config;  // backend labels by default
  const auto backend = makeBackend(config);
  EXPECT_EQ(backend->info().backend, "labels");
  EXPECT_EQ(backend->info().model_id, "lexical-ngram-v1");
  EXPECT_EQ(backend->info().embedding_dim, 256);
  EXPECT_TRUE(backend->info().semantic);
  ASSERT_NE(backend->textEncoder(), nullptr);
  EXPECT_EQ(backend->textEncoder()->info().model_id, backend->info().model_id);
  config.miss_rate = 1.5;
  try {
    makeBackend(config);
    FAIL() << "expected invalid_config";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "perception.miss_rate");
  }
}

TEST(Similarity, DotProductAndSizeMismatch) {
  EXPECT_FLOAT_EQ(similarity({0.6f, 0.8f}, {0.8f, 0.6f}), 0.96f);
  EXPECT_FLOAT_EQ(similarity({1.0f, 0.0f}, {0.0f, 1.0f}), 0.0f);
  EXPECT_FLOAT_EQ(similarity({1.0f}, {1.0f, 0.0f}), 0.0f);
}

}  // namespace
}  // namespace okrobot::perception
