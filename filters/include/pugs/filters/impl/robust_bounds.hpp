// Template definition of ComputeRobustBounds (small enough to stay inline).
#pragma once

#include <pcl/common/point_tests.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace pugs::filters {

template <typename PointT>
RobustBounds ComputeRobustBounds(const pcl::PointCloud<PointT>& cloud, const pcl::Indices* indices,
                                 double lower_fraction) {
  if (!(lower_fraction >= 0.0 && lower_fraction < 0.5))
    throw std::invalid_argument("ComputeRobustBounds: lower_fraction must be in [0, 0.5)");
  std::vector<float> axis[3];
  const std::size_t n = indices ? indices->size() : cloud.size();
  for (auto& a : axis) a.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const PointT& p = cloud[indices ? static_cast<std::size_t>((*indices)[k]) : k];
    if (!pcl::isXYZFinite(p)) continue;
    axis[0].push_back(p.x);
    axis[1].push_back(p.y);
    axis[2].push_back(p.z);
  }
  RobustBounds bounds;
  bounds.points = axis[0].size();
  if (bounds.points == 0) return bounds;
  const double last = static_cast<double>(bounds.points - 1);
  const auto lo = static_cast<std::size_t>(std::floor(lower_fraction * last));
  const auto hi = static_cast<std::size_t>(std::ceil((1.0 - lower_fraction) * last));
  for (int d = 0; d < 3; ++d) {
    auto& a = axis[d];
    std::nth_element(a.begin(), a.begin() + lo, a.end());
    bounds.min[d] = a[lo];
    std::nth_element(a.begin(), a.begin() + hi, a.end());
    bounds.max[d] = a[hi];
  }
  return bounds;
}

}  // namespace pugs::filters
