// Template definitions of VisibilityFilter (instantiated for GaussianPoint in src/filters.cpp).
#pragma once

#include <pcl/common/point_tests.h>

#include <cmath>
#include <limits>
#include <vector>

#include "pugs/core/error.h"
#include "pugs/filters/robust_bounds.h"
#include "pugs/filters/visibility_filter.h"

namespace pugs::filters {
namespace internal {
/// \brief Mask value at (x, y) in [0, 1] (CV_32FC1 as is, CV_8UC1 / 255).
bool MaskAllows(const cv::Mat& mask, int x, int y, double threshold);
}  // namespace internal

template <typename PointT>
void VisibilityFilter<PointT>::applyFilter(pcl::Indices& indices) {
  CheckOptions(options_);
  if (!has_camera_) throw OptionError("VisibilityFilter: no camera set (setCamera)");
  const std::string camera_problem = camera_.Validate();
  if (!camera_problem.empty()) throw OptionError("VisibilityFilter: bad camera: " + camera_problem);
  if (!camera_.IsPinhole()) throw OptionError("VisibilityFilter: the camera must be pinhole (undistort first)");
  const int width = camera_.width, height = camera_.height;
  if (!mask_.empty()) {
    if (mask_.cols != width || mask_.rows != height)
      throw DataError("VisibilityFilter: mask is " + std::to_string(mask_.cols) + "x" + std::to_string(mask_.rows) +
                      ", camera is " + std::to_string(width) + "x" + std::to_string(height));
    if (mask_.type() != CV_32FC1 && mask_.type() != CV_8UC1)
      throw DataError("VisibilityFilter: mask must be CV_32FC1 or CV_8UC1");
  }
  if (options_.occlusion == OcclusionTest::kRenderedDepth) {
    if (depth_.depth.empty()) throw DataError("VisibilityFilter: rendered-depth test without a depth map (setDepthMap)");
    if (depth_.width != width || depth_.height != height ||
        depth_.depth.size() != static_cast<std::size_t>(width) * height)
      throw DataError("VisibilityFilter: depth map is " + std::to_string(depth_.width) + "x" +
                      std::to_string(depth_.height) + ", camera is " + std::to_string(width) + "x" +
                      std::to_string(height));
  }
  used_tolerance_ = options_.tolerance > 0.0
                        ? options_.tolerance
                        : options_.relative_tolerance *
                              ComputeRobustBounds(*input_, indices_.get(), options_.bounds_fraction).Diagonal();

  if (!point_tolerances_.empty() && point_tolerances_.size() != input_->size())
    throw DataError("VisibilityFilter: " + std::to_string(point_tolerances_.size()) +
                    " point tolerances for " + std::to_string(input_->size()) + " points");
  const Eigen::Matrix3d R = cam_from_world_.linear();
  const Eigen::Vector3d t = cam_from_world_.translation();
  const double fx = camera_.fx(), fy = camera_.fy(), cx = camera_.cx(), cy = camera_.cy();
  const bool zbuffer = options_.occlusion == OcclusionTest::kZBuffer;

  // Projection of every input index: camera point, continuous pixel coordinates.
  struct Projected {
    double z = 0, u = 0, v = 0, distance = 0;
    bool front = false;
  };
  std::vector<Projected> projected(indices_->size());
  for (std::size_t k = 0; k < indices_->size(); ++k) {
    const PointT& p = (*input_)[(*indices_)[k]];
    if (!pcl::isXYZFinite(p)) continue;
    const Eigen::Vector3d c = R * Eigen::Vector3d(p.x, p.y, p.z) + t;
    Projected& q = projected[k];
    q.z = c.z();
    q.distance = c.norm();
    q.front = c.z() > 1e-9;
    if (q.front) {
      q.u = fx * c.x() / c.z() + cx;
      q.v = fy * c.y() / c.z() + cy;
    }
  }
  // Reference z-buffer: nearest Euclidean distance per truncated pixel, empty = 0.
  std::vector<double> buffer;
  if (zbuffer) {
    buffer.assign(static_cast<std::size_t>(width) * height, std::numeric_limits<double>::infinity());
    for (const Projected& q : projected) {
      if (!q.front) continue;
      const double tx = std::trunc(q.u), ty = std::trunc(q.v);
      if (tx < 0 || ty < 0 || tx >= width || ty >= height) continue;
      double& cell = buffer[static_cast<std::size_t>(ty) * width + static_cast<std::size_t>(tx)];
      cell = std::min(cell, q.distance);
    }
    for (double& cell : buffer)
      if (std::isinf(cell)) cell = 0.0;
  }

  indices.clear();
  indices.reserve(indices_->size());
  if (extract_removed_indices_) removed_indices_->clear();
  for (std::size_t k = 0; k < indices_->size(); ++k) {
    const Projected& q = projected[k];
    bool visible = q.front;
    if (visible) {
      // numpy's round (half to even) = nearbyint in the default rounding mode.
      const double fx_pix = zbuffer ? std::nearbyint(q.u) : std::floor(q.u);
      const double fy_pix = zbuffer ? std::nearbyint(q.v) : std::floor(q.v);
      visible = fx_pix >= 0 && fy_pix >= 0 && fx_pix < width && fy_pix < height;
      if (visible) {
        const int x = static_cast<int>(fx_pix), y = static_cast<int>(fy_pix);
        const double tolerance =
            used_tolerance_ + (point_tolerances_.empty() ? 0.0 : point_tolerances_[(*indices_)[k]]);
        if (!mask_.empty()) visible = internal::MaskAllows(mask_, x, y, options_.mask_threshold);
        if (visible && options_.occlusion == OcclusionTest::kRenderedDepth) {
          const float d = depth_.At(x, y);
          visible = std::isnan(d) || q.z <= static_cast<double>(d) + tolerance;
        } else if (visible && zbuffer) {
          visible = q.distance <= buffer[static_cast<std::size_t>(y) * width + x] + tolerance;
        }
      }
    }
    const auto index = (*indices_)[k];
    if (visible != negative_) {
      indices.push_back(index);
    } else if (extract_removed_indices_) {
      removed_indices_->push_back(index);
    }
  }
}

}  // namespace pugs::filters
