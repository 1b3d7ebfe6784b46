// The only TU with PCL templates in pugs::capture (PointXYZ: precompiled in libpcl_segmentation).
#include <pcl/ModelCoefficients.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include "pugs/capture/object.h"

namespace pugs::capture {

bool FitPlaneNear(const std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>& points, double threshold,
                  const Eigen::Vector3d& near, double max_distance, int attempts, Plane* plane) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const Eigen::Vector3d& p : points) cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  const std::size_t min_inliers = std::max<std::size_t>(10, points.size() * 3 / 100);
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(threshold);
  seg.setMaxIterations(2000);
  seg.setProbability(0.999);
  for (int attempt = 0; attempt < attempts && cloud->size() >= min_inliers; ++attempt) {
    pcl::ModelCoefficients coefficients;
    pcl::PointIndices inliers;
    seg.setInputCloud(cloud);
    seg.segment(inliers, coefficients);
    if (inliers.indices.size() < min_inliers || coefficients.values.size() != 4) return false;
    Eigen::Vector3d n(coefficients.values[0], coefficients.values[1], coefficients.values[2]);
    const double norm = n.norm();
    plane->normal = n / norm;
    plane->offset = coefficients.values[3] / norm;
    plane->inliers = static_cast<int>(inliers.indices.size());
    if (std::abs(plane->SignedDistance(near)) <= max_distance) return true;
    // A plane away from the target (a wall, the floor): drop its points and look again.
    pcl::PointCloud<pcl::PointXYZ>::Ptr rest(new pcl::PointCloud<pcl::PointXYZ>);
    std::vector<bool> is_inlier(cloud->size(), false);
    for (int i : inliers.indices) is_inlier[i] = true;
    for (std::size_t i = 0; i < cloud->size(); ++i)
      if (!is_inlier[i]) rest->push_back((*cloud)[i]);
    cloud = rest;
  }
  return false;
}

}  // namespace pugs::capture
