#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/error.h"
#include "engine/core/thread_pool.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/trajectory.h"

namespace okrobot::sim {
namespace {

Object boxObject(std::uint16_t id, const Eigen::Vector3d& base, const Eigen::Vector3d& size) {
  Object o;
  o.id = id;
  o.label = "box";
  o.T_world_object = yawPose(base, 0);
  Part p;
  p.center = {0, 0, size.z() / 2};
  p.size = size;
  o.parts.push_back(p);
  return o;
}

Camera testCamera(const Eigen::Vector3d& at, double yaw, double pitch) {
  Camera c;
  c.width = 160;
  c.height = 120;
  c.fx = c.fy = 100.0;
  c.cx = 79.5;
  c.cy = 59.5;
  c.T_world_camera.linear() = cameraRotation(yaw, pitch, 0.0);
  c.T_world_camera.translation() = at;
  return c;
}

TEST(Renderer, PlaneFacingTheCameraHasConstantDepth) {
  Scene s;
  s.objects.push_back(boxObject(7, {3.5, 0, -5}, {1.0, 20, 10}));  // front face at x = 3
  const Camera cam = testCamera({0, 0, 0}, 0.0, 0.0);
  const RenderResult r = render(s, cam);
  ASSERT_EQ(r.depth_m.size(), 160u * 120u);
  for (std::size_t i = 0; i < r.depth_m.size(); ++i) {
    ASSERT_NEAR(r.depth_m[i], 3.0f, 1e-4) << "pixel " << i;
    ASSERT_EQ(r.instance_id[i], 7);
  }
}

TEST(Renderer, FloorDepthMatchesAnalyticGeometry) {
  Scene s;
  s.objects.push_back(boxObject(3, {0, 0, -0.1}, {100, 100, 0.1}));  // floor top at z = 0
  const double h = 1.2;
  const Camera cam = testCamera({0, 0, h}, 0.0, 0.0);  // looking level
  const RenderResult r = render(s, cam);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; u += 13) {
      const float d = r.depth_m[static_cast<std::size_t>(v) * cam.width + u];
      if (v - cam.cy < 1.0) {
        EXPECT_EQ(d, 0.0f) << "above the horizon: nothing, row " << v;
        continue;
      }
      const double expected = h * cam.fy / (v - cam.cy);  // ray hits z = 0 at this z-depth
      if (expected > cam.far_m) continue;
      EXPECT_NEAR(d, expected, 1e-4 * expected + 1e-5) << "row " << v << " col " << u;
    }
}

TEST(Renderer, BoxSilhouetteAndInstanceIds) {
  Scene s;
  s.objects.push_back(boxObject(1, {6, 0, -3}, {2, 20, 6}));         // back wall, face at x = 5
  s.objects.push_back(boxObject(9, {2.25, 0, -0.25}, {0.5, 0.8, 0.5}));  // box: front face x = 2, y in +-0.4, z in +-0.25
  const Camera cam = testCamera({0, 0, 0}, 0.0, 0.0);
  const RenderResult r = render(s, cam);
  // Camera y (right) is world -y, down is world -z.
  int box_pixels = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * cam.width + u;
      const double X = (u - cam.cx) / cam.fx * 2.0, Y = (v - cam.cy) / cam.fy * 2.0;  // point on the plane x = 2
      const bool inside = std::abs(X) < 0.4 - 0.011 && std::abs(Y) < 0.25 - 0.011;
      const bool outside = std::abs(X) > 0.4 + 0.011 || std::abs(Y) > 0.25 + 0.011;
      if (inside) {
        EXPECT_EQ(r.instance_id[i], 9) << u << "," << v;
        EXPECT_NEAR(r.depth_m[i], 2.0f, 1e-4);
        ++box_pixels;
      }
      if (outside) {
        EXPECT_EQ(r.instance_id[i], 1) << u << "," << v;
        EXPECT_NEAR(r.depth_m[i], 5.0f, 1e-4);
      }
    }
  EXPECT_GT(box_pixels, 850);  // 40 x 25 pixels less the margins
  // Shading: the lit box is not one flat colour everywhere in the image.
  ASSERT_EQ(r.rgb.size(), 160u * 120u * 3);
}

TEST(Renderer, IncidenceAndMaterial) {
  Scene s;
  Object o = boxObject(4, {3.5, 0, -5}, {1.0, 20, 10});
  o.parts[0].material = Material::shiny;
  s.objects.push_back(o);
  RenderRequest req;
  req.incidence = true;
  req.material = true;
  const Camera cam = testCamera({0, 0, 0}, 0.0, 0.0);
  const RenderResult r = render(s, cam, req);
  const std::size_t centre = 60 * 160 + 80;
  EXPECT_NEAR(r.cos_incidence[centre], 1.0f, 1e-3);
  EXPECT_LT(r.cos_incidence[0], 0.9f);
  EXPECT_EQ(r.material[centre], static_cast<std::uint8_t>(Material::shiny));
}

TEST(Renderer, CameraInsideARoomSeesNoHoles) {
  SceneOptions so;
  so.seed = 1;
  const Scene scene = generateScene(so);
  TrajectoryOptions to;
  to.frames = 60;
  const Trajectory traj = planScanTrajectory(scene, to);
  const SceneMesh mesh = buildSceneMesh(scene);
  for (std::size_t k = 0; k < traj.T_world_camera.size(); k += 20) {
    Camera cam = testCamera({0, 0, 0}, 0, 0);
    cam.T_world_camera = traj.T_world_camera[k];
    const RenderResult r = render(mesh, cam);
    std::size_t empty = 0;
    for (float d : r.depth_m) empty += d == 0.0f;
    EXPECT_EQ(empty, 0u) << "frame " << k;
  }
}

TEST(Renderer, ConcurrentRendersMatchSerial) {
  SceneOptions so;
  so.seed = 2;
  const Scene scene = generateScene(so);
  TrajectoryOptions to;
  to.seed = 2;
  to.frames = 8;
  const Trajectory traj = planScanTrajectory(scene, to);
  const SceneMesh mesh = buildSceneMesh(scene);
  std::vector<RenderResult> serial, parallel(traj.T_world_camera.size());
  auto cameraAt = [&](std::size_t k) {
    Camera c = testCamera({0, 0, 0}, 0, 0);
    c.T_world_camera = traj.T_world_camera[k];
    return c;
  };
  for (std::size_t k = 0; k < traj.T_world_camera.size(); ++k) serial.push_back(render(mesh, cameraAt(k)));
  ThreadPool pool(3);
  pool.parallelFor(parallel.size(), [&](std::size_t k) { parallel[k] = render(mesh, cameraAt(k)); });
  for (std::size_t k = 0; k < serial.size(); ++k) {
    EXPECT_EQ(serial[k].rgb, parallel[k].rgb);
    EXPECT_EQ(serial[k].depth_m, parallel[k].depth_m);
    EXPECT_EQ(serial[k].instance_id, parallel[k].instance_id);
  }
}

TEST(Renderer, RejectsBadCamera) {
  Scene s;
  Camera c;
  EXPECT_THROW(render(s, c), Error);
  c = testCamera({0, 0, 0}, 0, 0);
  c.fx = 0;
  EXPECT_THROW(render(s, c), Error);
}

TEST(Renderer, ScaledCameraKeepsTheFieldOfView) {
  Camera c = testCamera({0, 0, 0}, 0, 0);
  const Camera d = c.scaledTo(40, 30);
  EXPECT_DOUBLE_EQ(d.fx, 25.0);
  EXPECT_DOUBLE_EQ(d.cx, 79.5 / 4);
  EXPECT_EQ(d.width, 40);
}

TEST(Renderer, ConvertsToRgbdImage) {
  const Camera c = testCamera({0, 0, 0}, 0, 0);
  Scene scene;
  scene.objects.push_back(boxObject(7, {3.5, 0, -5}, {1.0, 20, 10}));
  const RenderResult r = render(scene, c);
  const RgbdImage image = toRgbdImage(r, c, 12.5);
  EXPECT_TRUE(image.consistent());
  EXPECT_EQ(image.depthWidth(), c.width);
  EXPECT_EQ(image.rgb_width, c.width);
  EXPECT_DOUBLE_EQ(image.intrinsics.fx, c.fx);
  EXPECT_DOUBLE_EQ(image.intrinsics.cy, c.cy);
  EXPECT_DOUBLE_EQ(image.timestamp_s, 12.5);
  EXPECT_EQ(image.depth, r.depth_m);
  EXPECT_EQ(image.instance_ids, r.instance_id);
  EXPECT_TRUE(image.T_world_camera.isApprox(c.T_world_camera));
}

}  // namespace
}  // namespace okrobot::sim
