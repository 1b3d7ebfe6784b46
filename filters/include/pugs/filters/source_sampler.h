/// \file source_sampler.h
/// \brief SourceSampler: the source points of material recognition, one real Gaussian per
/// occupied voxel, at a voxel size relative to the object's robust diagonal.
///
/// Like the reference (`PUGS:clip_feature_fusion.py`): voxel-downsample the centres, then snap
/// each voxel centroid to the nearest input point (KdTreeFLANN), so every output point is a
/// real Gaussian with all its fields (opacity, scale, SH, region feature) intact; unlike
/// pcl::VoxelGrid with downsample_all_data, which zeroes every field it does not average.
/// Differences from the reference, both options: the diagonal is the percentile box of
/// robust_bounds.h (reference: the full box, which floaters inflate), and two centroids that
/// snap to the same Gaussian give one source point (the reference keeps duplicates).
///
/// \code
///   pugs::filters::SourceSampler<pugs::GaussianPoint> sampler;
///   sampler.setInputCloud(cloud);
///   sampler.setRelativeVoxelSize(0.02);
///   pugs::GaussianCloud sources;
///   sampler.filter(sources);                      // real Gaussians, input order of voxels
///   const pcl::Indices& picked = sampler.getSampledIndices();  // their input indices
/// \endcode
#pragma once

#include <pcl/filters/filter.h>

#include <string>

#include "pugs/core/options.h"
#include "pugs/filters/robust_bounds.h"

namespace pugs::filters {

struct SourceSamplerOptions {
  /// Voxel edge as a fraction of the robust diagonal (reference: 0.02 of the full diagonal).
  double relative_voxel_size = 0.02;
  /// Absolute voxel edge in metres; > 0 overrides relative_voxel_size.
  double voxel_size = 0.0;
  /// Lower quantile of the robust box (0.01 = 1st-99th percentile; 0 = the full box).
  double bounds_fraction = 0.01;
  /// Keep one output point per Gaussian when several centroids snap to it.
  bool unique = true;

  bool Check() const {
    PUGS_CHECK_OPTION_GT(relative_voxel_size, 0.0);
    PUGS_CHECK_OPTION_GE(voxel_size, 0.0);
    PUGS_CHECK_OPTION_GE(bounds_fraction, 0.0);
    PUGS_CHECK_OPTION_LT(bounds_fraction, 0.5);
    return true;
  }
};

/// \brief Voxel downsampling that keeps real points: the input point nearest each voxel's
/// centroid. Throws pugs::OptionError for invalid options (Check()), and pugs::DataError when
/// the input has no finite point, its diagonal is zero with a relative voxel size, or the
/// grid would overflow 32-bit voxel coordinates (never a silent pass-through).
template <typename PointT>
class SourceSampler : public pcl::Filter<PointT> {
 public:
  using PointCloud = typename pcl::Filter<PointT>::PointCloud;

  SourceSampler() { this->filter_name_ = "SourceSampler"; }

  void setOptions(const SourceSamplerOptions& options) { options_ = options; }
  const SourceSamplerOptions& getOptions() const { return options_; }
  /// \brief Voxel edge as a fraction of the robust diagonal.
  void setRelativeVoxelSize(double fraction) { options_.relative_voxel_size = fraction; }
  /// \brief Absolute voxel edge in metres (0 = use the relative size).
  void setVoxelSize(double metres) { options_.voxel_size = metres; }
  void setBoundsFraction(double lower_fraction) { options_.bounds_fraction = lower_fraction; }
  void setUnique(bool unique) { options_.unique = unique; }

  /// \brief Input indices of the output points, in output order (after filter()).
  const pcl::Indices& getSampledIndices() const { return sampled_indices_; }
  /// \brief Voxel edge used by the last filter() call, metres.
  double getUsedVoxelSize() const { return used_voxel_size_; }
  /// \brief Robust box of the last filter() call.
  const RobustBounds& getBounds() const { return bounds_; }
  /// \brief Occupied voxels in the last filter() call (>= output size when unique).
  std::size_t getOccupiedVoxels() const { return occupied_voxels_; }

 protected:
  using pcl::Filter<PointT>::input_;
  using pcl::Filter<PointT>::indices_;
  void applyFilter(PointCloud& output) override;

 private:
  SourceSamplerOptions options_;
  pcl::Indices sampled_indices_;
  double used_voxel_size_ = 0.0;
  RobustBounds bounds_;
  std::size_t occupied_voxels_ = 0;
};

}  // namespace pugs::filters
