/// \file feature_smoothing.h
/// \brief k-nearest-neighbour feature smoothing of the reference code (SAGA): during training
/// each Gaussian renders the re-normalised mean of the L2-normalised features of a random
/// subset of its k nearest Gaussians ("dropout"); the saved feature is the plain mean over all
/// k (norm <= 1). Forward and exact backward.
#pragma once

#include <cstdint>
#include <vector>

#include "pugs/core/gaussian_point.h"

namespace pugs::region {

/// \brief Indices of the k nearest Gaussians of each Gaussian by centre (itself first),
/// k * N entries, row i = neighbours of i. Uses PCL's kd-tree; k is clamped to N.
std::vector<int> NearestNeighbours(const GaussianCloud& cloud, int k);

/// \brief Smoothing over fixed neighbour lists, with the state Backward needs.
template <typename T>
class NeighbourSmoothing {
 public:
  /// \param neighbours k * N indices (row i = neighbours of i), as NearestNeighbours gives.
  NeighbourSmoothing(std::vector<int> neighbours, int k, int dim);

  /// \brief out_i = mean_{j in S_i} f_j / |f_j|, re-normalised when `renormalise`. S_i is a
  /// random subset of `subset` of the k neighbours drawn with `seed` (subset >= k: all of them).
  void Forward(const std::vector<T>& features, int subset, bool renormalise, std::uint64_t seed, std::vector<T>* out);
  /// \brief d loss / d features from d loss / d out of the last Forward.
  void Backward(const std::vector<T>& d_out, std::vector<T>* d_features) const;

  int k() const { return k_; }

 private:
  std::vector<int> neighbours_;
  int k_, dim_;
  // State of the last Forward.
  std::vector<int> chosen_;  // N * subset
  int subset_ = 0;
  bool renormalise_ = false;
  std::vector<T> unit_, norms_, mean_, mean_norms_;
};

}  // namespace pugs::region
