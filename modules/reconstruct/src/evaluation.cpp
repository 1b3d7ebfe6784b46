#include "pugs/reconstruct/evaluation.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace pugs::reconstruct {

double Psnr(const float* x, const float* y, size_t n) {
  double se = 0;
  for (size_t i = 0; i < n; ++i) se += std::pow(double(std::clamp(x[i], 0.f, 1.f)) - y[i], 2);
  const double mse = std::max(se / std::max<size_t>(n, 1), 1e-20);
  return 10.0 * std::log10(1.0 / mse);
}

GeometryErrors CompareGeometry(const raster::RenderImages& render, const std::vector<float>& gt_depth,
                               const std::vector<float>& gt_normal) {
  GeometryErrors e;
  const size_t plane = size_t(render.width) * render.height;
  if (gt_depth.size() != plane || gt_normal.size() != 3 * plane || render.alpha.size() != plane) return e;
  double depth_sum = 0, angle_sum = 0;
  for (size_t i = 0; i < plane; ++i) {
    if (gt_depth[i] <= 0) continue;
    ++e.gt_pixels;
    const float a = render.alpha[i];
    if (a <= 0.5f) continue;
    depth_sum += std::abs(render.depth[i] / a - gt_depth[i]);
    double n[3], g[3], nn = 0, gn = 0, dot = 0;
    for (int c = 0; c < 3; ++c) {
      n[c] = render.normal[c * plane + i];
      g[c] = gt_normal[c * plane + i];
      nn += n[c] * n[c];
      gn += g[c] * g[c];
      dot += n[c] * g[c];
    }
    const double cosine = nn > 0 && gn > 0 ? dot / std::sqrt(nn * gn) : 0.0;
    angle_sum += std::acos(std::clamp(cosine, -1.0, 1.0)) * 180.0 / M_PI;
    ++e.pixels;
  }
  if (e.pixels > 0) {
    e.depth_abs_m = depth_sum / e.pixels;
    e.normal_deg = angle_sum / e.pixels;
  }
  return e;
}

ChamferResult ChamferToMesh(const std::vector<float>& xyz, const io::TriangleMesh& mesh, size_t samples,
                            uint64_t seed) {
  ChamferResult r;
  r.num_points = xyz.size() / 3;
  if (r.num_points == 0 || mesh.triangles.empty()) return r;
  std::vector<double> cumulative;
  double total = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    total += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
    cumulative.push_back(total);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  pcl::PointCloud<pcl::PointXYZ>::Ptr surface(new pcl::PointCloud<pcl::PointXYZ>), points(new pcl::PointCloud<pcl::PointXYZ>);
  for (size_t s = 0; s < samples; ++s) {
    const size_t k = std::min<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), unit(rng) * total) - cumulative.begin(),
                                      mesh.triangles.size() - 1);
    const Eigen::Vector3i& t = mesh.triangles[k];
    double u = unit(rng), v = unit(rng);
    if (u + v > 1) u = 1 - u, v = 1 - v;
    const Eigen::Vector3d p = mesh.vertices[t[0]] + u * (mesh.vertices[t[1]] - mesh.vertices[t[0]]) + v * (mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    surface->push_back({float(p.x()), float(p.y()), float(p.z())});
  }
  for (size_t i = 0; i < r.num_points; ++i) points->push_back({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
  auto mean_nearest = [](const pcl::PointCloud<pcl::PointXYZ>::Ptr& from, const pcl::PointCloud<pcl::PointXYZ>::Ptr& to) {
    pcl::KdTreeFLANN<pcl::PointXYZ> tree;
    tree.setInputCloud(to);
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    double sum = 0;
    for (const auto& p : from->points) {
      tree.nearestKSearch(p, 1, idx, d2);
      sum += std::sqrt(double(d2[0]));
    }
    return sum / from->size();
  };
  r.points_to_mesh = mean_nearest(points, surface);
  r.mesh_to_points = mean_nearest(surface, points);
  r.chamfer = 0.5 * (r.points_to_mesh + r.mesh_to_points);
  return r;
}

}  // namespace pugs::reconstruct
