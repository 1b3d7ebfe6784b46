/// \file robust_bounds.h
/// \brief The object's size measured so that floaters do not inflate it: the per-axis
/// percentile bounding box of the point centres and its diagonal.
///
/// The reference code scales every length (source voxel, occlusion tolerance) by the full
/// bounding-box diagonal of all Gaussian centres (`bounding_box_size` in
/// `PUGS:utils/enhance_utils.py`), so one stray Gaussian far away changes every threshold.
/// With `lower_fraction` = 0.01 the box spans the 1st to the 99th percentile on each axis;
/// `lower_fraction` = 0 gives the reference's full box.
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/types.h>

#include <Eigen/Core>

namespace pugs::filters {

struct RobustBounds {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  std::size_t points = 0;  ///< Finite points the box was measured on.
  double Diagonal() const { return (max - min).norm(); }
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

/// \brief Per-axis [q, 1-q] quantile box of the finite points of `cloud` (restricted to
/// `indices` when non-null), q = `lower_fraction` in [0, 0.5). Quantiles are order statistics
/// (element floor(q (n-1)) and ceil((1-q)(n-1)) of the sorted coordinates), so q = 0 is the
/// exact min/max. An empty or all-non-finite input gives points = 0 and a zero box.
template <typename PointT>
RobustBounds ComputeRobustBounds(const pcl::PointCloud<PointT>& cloud, const pcl::Indices* indices = nullptr,
                                 double lower_fraction = 0.01);

}  // namespace pugs::filters

#include "pugs/filters/impl/robust_bounds.hpp"
