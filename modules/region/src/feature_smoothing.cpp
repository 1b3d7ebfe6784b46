#include "pugs/region/feature_smoothing.h"

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>

namespace pugs::region {

std::vector<int> NearestNeighbours(const GaussianCloud& cloud, int k) {
  const int n = static_cast<int>(cloud.size());
  k = std::max(1, std::min(k, n));
  std::vector<int> out(static_cast<std::size_t>(n) * k);
  if (n == 0) return out;
  GaussianCloud::Ptr points(new GaussianCloud(cloud));
  pcl::KdTreeFLANN<GaussianPoint> tree;
  tree.setInputCloud(points);
  std::vector<int> index(k);
  std::vector<float> dist(k);
  for (int i = 0; i < n; ++i) {
    const int found = tree.nearestKSearch(cloud[i], k, index, dist);
    // The query point itself first (duplicates of its position may come before it).
    int self = -1;
    for (int j = 0; j < found; ++j)
      if (index[j] == i) self = j;
    if (self > 0) std::swap(index[0], index[self]);
    if (self < 0 && found > 0) index[found - 1] = i, std::swap(index[0], index[found - 1]);
    for (int j = 0; j < k; ++j) out[static_cast<std::size_t>(i) * k + j] = j < found ? index[j] : i;
  }
  return out;
}

namespace {
constexpr double kEps = 1e-12;
}

template <typename T>
NeighbourSmoothing<T>::NeighbourSmoothing(std::vector<int> neighbours, int k, int dim)
    : neighbours_(std::move(neighbours)), k_(k), dim_(dim) {
  if (k <= 0 || dim <= 0 || neighbours_.size() % static_cast<std::size_t>(k) != 0)
    throw std::invalid_argument("NeighbourSmoothing: neighbour list is not N x k");
}

template <typename T>
void NeighbourSmoothing<T>::Forward(const std::vector<T>& features, int subset, bool renormalise, std::uint64_t seed,
                                    std::vector<T>* out) {
  const std::size_t n = neighbours_.size() / k_;
  if (features.size() != n * dim_) throw std::invalid_argument("NeighbourSmoothing: feature array size");
  subset_ = std::max(1, std::min(subset, k_));
  renormalise_ = renormalise;
  const int D = dim_;
  unit_.resize(features.size());
  norms_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    T s = 0;
    for (int d = 0; d < D; ++d) s += features[i * D + d] * features[i * D + d];
    const T norm = std::max(std::sqrt(s), T(kEps));
    norms_[i] = norm;
    for (int d = 0; d < D; ++d) unit_[i * D + d] = features[i * D + d] / norm;
  }
  chosen_.resize(n * subset_);
  std::mt19937_64 rng(seed);
  std::vector<int> slots(k_);
  for (std::size_t i = 0; i < n; ++i) {
    const int* nb = &neighbours_[i * k_];
    if (subset_ == k_) {
      std::copy(nb, nb + k_, &chosen_[i * subset_]);
      continue;
    }
    std::iota(slots.begin(), slots.end(), 0);
    for (int j = 0; j < subset_; ++j) {  // partial Fisher-Yates
      std::uniform_int_distribution<int> pick(j, k_ - 1);
      std::swap(slots[j], slots[pick(rng)]);
      chosen_[i * subset_ + j] = nb[slots[j]];
    }
  }
  mean_.assign(features.size(), T(0));
  mean_norms_.assign(n, T(1));
  out->resize(features.size());
  const T inv = T(1) / T(subset_);
  for (std::size_t i = 0; i < n; ++i) {
    T* m = &mean_[i * D];
    for (int j = 0; j < subset_; ++j) {
      const T* u = &unit_[static_cast<std::size_t>(chosen_[i * subset_ + j]) * D];
      for (int d = 0; d < D; ++d) m[d] += u[d] * inv;
    }
    T scale = 1;
    if (renormalise_) {
      T s = 0;
      for (int d = 0; d < D; ++d) s += m[d] * m[d];
      mean_norms_[i] = std::max(std::sqrt(s), T(kEps));
      scale = T(1) / mean_norms_[i];
    }
    for (int d = 0; d < D; ++d) (*out)[i * D + d] = m[d] * scale;
  }
}

template <typename T>
void NeighbourSmoothing<T>::Backward(const std::vector<T>& d_out, std::vector<T>* d_features) const {
  const std::size_t n = neighbours_.size() / k_;
  const int D = dim_;
  if (d_out.size() != n * D || mean_.size() != n * D)
    throw std::invalid_argument("NeighbourSmoothing: Backward without a matching Forward");
  std::vector<T> d_unit(n * D, T(0));
  std::vector<T> dm(D);
  const T inv = T(1) / T(subset_);
  for (std::size_t i = 0; i < n; ++i) {
    const T* g = &d_out[i * D];
    if (renormalise_) {
      const T* m = &mean_[i * D];
      const T mn = mean_norms_[i];
      T dot = 0;
      for (int d = 0; d < D; ++d) dot += g[d] * m[d];
      dot /= mn * mn;
      for (int d = 0; d < D; ++d) dm[d] = (g[d] - dot * m[d]) / mn;
    } else {
      for (int d = 0; d < D; ++d) dm[d] = g[d];
    }
    for (int j = 0; j < subset_; ++j) {
      T* du = &d_unit[static_cast<std::size_t>(chosen_[i * subset_ + j]) * D];
      for (int d = 0; d < D; ++d) du[d] += dm[d] * inv;
    }
  }
  d_features->resize(n * D);
  for (std::size_t i = 0; i < n; ++i) {
    const T* u = &unit_[i * D];
    const T* du = &d_unit[i * D];
    T dot = 0;
    for (int d = 0; d < D; ++d) dot += du[d] * u[d];
    for (int d = 0; d < D; ++d) (*d_features)[i * D + d] = (du[d] - dot * u[d]) / norms_[i];
  }
}

template class NeighbourSmoothing<float>;
template class NeighbourSmoothing<double>;

}  // namespace pugs::region
