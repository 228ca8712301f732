// NearestPoints against a brute-force scan of the same points (written here, in double).
#include "engine/mapping/nearest_points.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace okrobot::mapping {
namespace {

// The index and distance of the nearest point within max_distance by looking at every one; -1 for none.
std::pair<long, double> bruteForce(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3f& q, double max_distance) {
  long best = -1;
  double best_d = max_distance;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const double d = (points[k].cast<double>() - q.cast<double>()).norm();
    if (d < best_d || (best < 0 && d <= best_d)) best = static_cast<long>(k), best_d = d;
  }
  return {best, best_d};
}

TEST(NearestPoints, FindsWhatABruteForceScanFindsOnWallsOfVoxelsAndOnRandomClouds) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  // A room's walls and a table as 5 cm voxel centres (many equal coordinates), then a random cloud.
  std::vector<Eigen::Vector3f> room;
  for (int i = 0; i < 120; ++i)
    for (int k = 0; k < 30; ++k) {
      const float a = -3.0f + 0.05f * i, z = 0.05f * k;
      room.emplace_back(a, -3.0f, z);
      room.emplace_back(a, 3.0f, z);
      room.emplace_back(-3.0f, a, z);
    }
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 16; ++j) room.emplace_back(0.5f + 0.05f * i, 0.2f + 0.05f * j, 0.75f);
  std::vector<Eigen::Vector3f> cloud;
  for (int n = 0; n < 5000; ++n) cloud.emplace_back(u(rng), u(rng), 0.4f * u(rng));
  for (const auto* points : {&room, &cloud}) {
    const NearestPoints tree(*points);
    ASSERT_EQ(tree.size(), points->size());
    int found = 0;
    for (int n = 0; n < 2000; ++n) {
      const Eigen::Vector3f q(u(rng), u(rng), 0.5f * u(rng));
      for (const double limit : {0.06, 0.3, 1e9}) {
        const auto [want, want_d] = bruteForce(*points, q, limit);
        const auto got = tree.nearest(q, static_cast<float>(limit));
        ASSERT_EQ(got.has_value(), want >= 0) << q.transpose() << " within " << limit;
        if (!got) continue;
        ++found;
        // Ties may pick another point at the same distance: compare distances, and the point's own.
        EXPECT_NEAR(std::sqrt(got->squared_distance), want_d, 1e-5);
        EXPECT_NEAR(((*points)[got->index] - q).norm(), want_d, 1e-5);
      }
    }
    EXPECT_GT(found, 2000);  // every unlimited query finds one, and some nearer ones do too
  }
}

TEST(NearestPoints, EmptyAndTinySetsAndANegativeLimit) {
  const NearestPoints none(std::vector<Eigen::Vector3f>{});
  EXPECT_FALSE(none.nearest(Eigen::Vector3f::Zero()));
  const NearestPoints one(std::vector<Eigen::Vector3f>{Eigen::Vector3f(1, 0, 0)});
  ASSERT_TRUE(one.nearest(Eigen::Vector3f::Zero()));
  EXPECT_EQ(one.nearest(Eigen::Vector3f::Zero())->index, 0u);
  EXPECT_FLOAT_EQ(one.nearest(Eigen::Vector3f::Zero())->squared_distance, 1.0f);
  EXPECT_TRUE(one.nearest(Eigen::Vector3f::Zero(), 1.0f)) << "the limit is inclusive";
  EXPECT_FALSE(one.nearest(Eigen::Vector3f::Zero(), 0.99f));
  EXPECT_FALSE(one.nearest(Eigen::Vector3f::Zero(), -1.0f));
}

}  // namespace
}  // namespace okrobot::mapping
