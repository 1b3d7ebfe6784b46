// Template definitions of SourceSampler (instantiated for GaussianPoint in src/filters.cpp).
#pragma once

#include <pcl/common/point_tests.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <vector>

#include "pugs/core/error.h"
#include "pugs/filters/source_sampler.h"

namespace pugs::filters {

template <typename PointT>
void SourceSampler<PointT>::applyFilter(PointCloud& output) {
  CheckOptions(options_);
  sampled_indices_.clear();
  occupied_voxels_ = 0;
  output.clear();

  pcl::IndicesPtr finite(new pcl::Indices);
  finite->reserve(indices_->size());
  Eigen::Array3d lo = Eigen::Array3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Array3d hi = -lo;
  for (const auto i : *indices_) {
    const PointT& p = (*input_)[i];
    if (!pcl::isXYZFinite(p)) continue;
    finite->push_back(i);
    const Eigen::Array3d q(p.x, p.y, p.z);
    lo = lo.min(q);
    hi = hi.max(q);
  }
  if (finite->empty()) throw DataError("SourceSampler: the input has no point with a finite position");
  bounds_ = ComputeRobustBounds(*input_, finite.get(), options_.bounds_fraction);
  used_voxel_size_ = options_.voxel_size > 0.0 ? options_.voxel_size
                                               : options_.relative_voxel_size * bounds_.Diagonal();
  if (!(used_voxel_size_ > 0.0) || !std::isfinite(used_voxel_size_)) {
    std::ostringstream msg;
    msg << "SourceSampler: voxel size " << used_voxel_size_ << " m (robust diagonal " << bounds_.Diagonal()
        << " m): the points coincide; set an absolute voxel size";
    throw DataError(msg.str());
  }
  const Eigen::Array3d extent = (hi - lo) / used_voxel_size_;
  if ((extent >= static_cast<double>(std::numeric_limits<std::int32_t>::max() - 1)).any()) {
    std::ostringstream msg;
    msg << "SourceSampler: voxel size " << used_voxel_size_ << " m is too small for an extent of "
        << (hi - lo).maxCoeff() << " m (voxel coordinates would overflow)";
    throw DataError(msg.str());
  }

  // Voxel key: three 32-bit voxel coordinates; voxels are numbered in first-seen order.
  struct Key {
    std::int32_t x, y, z;
    bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
  };
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = static_cast<std::uint32_t>(k.x);
      h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(k.y);
      h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(k.z);
      return static_cast<std::size_t>(h ^ (h >> 29));
    }
  };
  std::unordered_map<Key, std::size_t, KeyHash> voxel_of_key;
  std::vector<Eigen::Vector3d> sums;
  std::vector<std::size_t> counts;
  for (const auto i : *finite) {
    const PointT& p = (*input_)[i];
    const Key key{static_cast<std::int32_t>(std::floor((p.x - lo[0]) / used_voxel_size_)),
                  static_cast<std::int32_t>(std::floor((p.y - lo[1]) / used_voxel_size_)),
                  static_cast<std::int32_t>(std::floor((p.z - lo[2]) / used_voxel_size_))};
    const auto [it, inserted] = voxel_of_key.emplace(key, sums.size());
    if (inserted) {
      sums.emplace_back(Eigen::Vector3d::Zero());
      counts.push_back(0);
    }
    sums[it->second] += Eigen::Vector3d(p.x, p.y, p.z);
    ++counts[it->second];
  }
  occupied_voxels_ = sums.size();

  pcl::KdTreeFLANN<PointT> tree;
  tree.setInputCloud(input_, finite);
  std::vector<bool> taken(input_->size(), false);
  pcl::Indices nearest(1);
  std::vector<float> sq_dist(1);
  sampled_indices_.reserve(sums.size());
  for (std::size_t v = 0; v < sums.size(); ++v) {
    const Eigen::Vector3d c = sums[v] / static_cast<double>(counts[v]);
    PointT query;
    query.x = static_cast<float>(c.x());
    query.y = static_cast<float>(c.y());
    query.z = static_cast<float>(c.z());
    if (tree.nearestKSearch(query, 1, nearest, sq_dist) != 1)
      throw DataError("SourceSampler: nearest-neighbour search failed");
    const auto i = nearest[0];
    if (options_.unique && taken[i]) continue;
    taken[i] = true;
    sampled_indices_.push_back(i);
  }
  output.reserve(sampled_indices_.size());
  for (const auto i : sampled_indices_) output.push_back((*input_)[i]);
  output.width = static_cast<std::uint32_t>(output.size());
  output.height = 1;
  output.is_dense = true;
}

}  // namespace pugs::filters
