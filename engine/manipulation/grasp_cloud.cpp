#include "engine/manipulation/grasp_cloud.h"

#include <cmath>
#include <string>

#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include "engine/core/error.h"

namespace okrobot::manipulation {

std::vector<Eigen::Vector3d> estimateNormals(const std::vector<Eigen::Vector3d>& points,
                                             const Eigen::Vector3d& viewpoint, int neighbours) {
  std::vector<Eigen::Vector3d> normals(points.size(), Eigen::Vector3d::Zero());
  if (points.size() < 3) return normals;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->reserve(points.size());
  for (const auto& p : points) cloud->push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> estimation;
  estimation.setInputCloud(cloud);
  estimation.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  estimation.setKSearch(std::max(3, std::min<int>(neighbours, int(points.size()))));
  // NormalEstimation turns every normal toward the viewpoint itself.
  estimation.setViewPoint(float(viewpoint.x()), float(viewpoint.y()), float(viewpoint.z()));
  pcl::PointCloud<pcl::Normal> out;
  estimation.compute(out);
  for (std::size_t i = 0; i < out.size() && i < normals.size(); ++i) {
    const Eigen::Vector3d n(out[i].normal_x, out[i].normal_y, out[i].normal_z);
    if (n.allFinite() && n.norm() > 0.5) normals[i] = n.normalized();
  }
  return normals;
}

GraspCloud buildGraspCloud(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                           const GraspCloudOptions& options) {
  const std::size_t n = image.depthPixels();
  if (image.depth.size() != n || n == 0) {
    throw Error(Code::invalid_argument, "depth has " + std::to_string(image.depth.size()) +
                                            " pixels, intrinsics say " + std::to_string(n), "depth");
  }
  if (mask.size() != n) {
    throw Error(Code::invalid_argument, "mask has " + std::to_string(mask.size()) +
                                            " pixels, the depth image " + std::to_string(n), "mask");
  }
  GraspCloud cloud;
  cloud.camera_position = image.T_world_camera.translation();
  const int w = image.depthWidth(), h = image.depthHeight();
  std::vector<Eigen::Vector3d> object;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  auto valid = [&](float z) { return std::isfinite(z) && z >= options.min_depth && z <= options.max_depth; };
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = std::size_t(v) * w + u;
      if (!mask[i] || !valid(image.depth[i])) continue;
      object.push_back(image.T_world_camera * image.intrinsics.unproject(u, v, image.depth[i]));
      sum += object.back();
    }
  }
  if (object.empty()) return cloud;
  const Eigen::Vector3d centroid = sum / double(object.size());
  const double r2 = options.surroundings_radius * options.surroundings_radius;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = std::size_t(v) * w + u;
      if (!valid(image.depth[i])) continue;
      const Eigen::Vector3d p = image.T_world_camera * image.intrinsics.unproject(u, v, image.depth[i]);
      if ((p - centroid).squaredNorm() <= r2) cloud.scene_points.push_back(p);
    }
  }
  const auto normals = estimateNormals(object, cloud.camera_position, options.normal_neighbours);
  for (std::size_t i = 0; i < object.size(); ++i) {
    if (normals[i].squaredNorm() == 0) continue;
    cloud.object_points.push_back(object[i]);
    cloud.object_normals.push_back(normals[i]);
  }
  return cloud;
}

}  // namespace okrobot::manipulation
