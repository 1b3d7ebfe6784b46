#include "pugs/region/segmentation.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include "pugs/core/error.h"
#include "pugs/core/options.h"
#include "pugs/filters/robust_bounds.h"
#include "pugs/region/feature_smoothing.h"

namespace pugs::region {

bool SegmentOptions::Check() const {
  PUGS_CHECK_OPTION_GE(clusters, 0);
  PUGS_CHECK_OPTION_GE(min_clusters, 2);
  PUGS_CHECK_OPTION_GE(max_clusters, min_clusters);
  PUGS_CHECK_OPTION(fit_min_opacity >= 0 && fit_min_opacity < 1, "fit_min_opacity must be in [0, 1)");
  PUGS_CHECK_OPTION_GE(silhouette_samples, 10);
  PUGS_CHECK_OPTION_GE(restarts, 1);
  PUGS_CHECK_OPTION_GE(max_iterations, 1);
  PUGS_CHECK_OPTION_GE(vote_neighbours, 0);
  PUGS_CHECK_OPTION_GE(merge_colour, 0.0);
  PUGS_CHECK_OPTION_GE(merge_chromaticity, 0.0);
  PUGS_CHECK_OPTION(merge_min_saturation >= 0 && merge_min_saturation <= 1,
                    "merge_min_saturation must be in [0, 1]");
  PUGS_CHECK_OPTION_GE(position_weight, 0.0);
  return true;
}

namespace {

double SquaredDistance(const float* a, const float* b, int dim) {
  double s = 0;
  for (int d = 0; d < dim; ++d) {
    const double t = double(a[d]) - double(b[d]);
    s += t * t;
  }
  return s;
}

int Nearest(const float* p, const std::vector<float>& centroids, int dim, int k, double* dist = nullptr) {
  int best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (int c = 0; c < k; ++c) {
    const double d = SquaredDistance(p, &centroids[static_cast<std::size_t>(c) * dim], dim);
    if (d < best_d) best_d = d, best = c;
  }
  if (dist) *dist = best_d;
  return best;
}

// Centroid-linkage merging of clusters: the closest pair by `distance` (infinite: never) is
// merged while closer than `threshold`; a merged cluster's value is the count-weighted mean of
// the values, which the caller computes per Gaussian and averages per cluster (`value`).
void MergeClosestClusters(
    const GaussianCloud& cloud, const std::vector<std::size_t>& fit, int k,
    const std::function<Eigen::Vector3d(const GaussianPoint&)>& value_of, double threshold,
    const std::function<double(const Eigen::Vector3d&, const Eigen::Vector3d&)>& distance,
    std::vector<int>& labels) {
  std::vector<Eigen::Vector3d> value(k, Eigen::Vector3d::Zero());
  std::vector<double> weight(k, 0.0);
  for (std::size_t i : fit) {
    value[labels[i]] += value_of(cloud[i]);
    weight[labels[i]] += 1;
  }
  for (int c = 0; c < k; ++c)
    if (weight[c] > 0) value[c] /= weight[c];
  std::vector<int> group(k);
  std::iota(group.begin(), group.end(), 0);
  while (true) {
    int best_a = -1, best_b = -1;
    double best = threshold;
    for (int a = 0; a < k; ++a)
      for (int b = a + 1; b < k; ++b) {
        if (group[a] != a || group[b] != b || weight[a] == 0 || weight[b] == 0) continue;
        const double d = distance(value[a], value[b]);
        if (d < best) best = d, best_a = a, best_b = b;
      }
    if (best_a < 0) break;
    value[best_a] =
        (weight[best_a] * value[best_a] + weight[best_b] * value[best_b]) / (weight[best_a] + weight[best_b]);
    weight[best_a] += weight[best_b];
    weight[best_b] = 0;
    for (int c = 0; c < k; ++c)
      if (group[c] == best_b) group[c] = best_a;
  }
  for (int& l : labels) l = group[l];
}

}  // namespace

std::vector<int> KMeans(const std::vector<float>& points, int dim, int k, int restarts, int max_iterations,
                        std::uint64_t seed, std::vector<float>* centroids_out, double* inertia_out) {
  const std::size_t n = points.size() / dim;
  if (k < 1 || static_cast<std::size_t>(k) > n) throw OptionError("k-means: " + std::to_string(k) + " clusters for " + std::to_string(n) + " points");
  std::mt19937_64 rng(seed);
  std::vector<int> best_labels;
  std::vector<float> best_centroids;
  double best_inertia = std::numeric_limits<double>::infinity();
  std::vector<double> d2(n);
  for (int r = 0; r < restarts; ++r) {
    // k-means++ seeding.
    std::vector<float> centroids(static_cast<std::size_t>(k) * dim);
    std::uniform_int_distribution<std::size_t> first(0, n - 1);
    std::size_t pick = first(rng);
    std::copy_n(&points[pick * dim], dim, &centroids[0]);
    for (std::size_t i = 0; i < n; ++i) d2[i] = SquaredDistance(&points[i * dim], &centroids[0], dim);
    for (int c = 1; c < k; ++c) {
      const double total = std::accumulate(d2.begin(), d2.end(), 0.0);
      std::size_t chosen = 0;
      if (total > 0) {
        double target = std::uniform_real_distribution<double>(0.0, total)(rng);
        for (chosen = 0; chosen + 1 < n; ++chosen) {
          target -= d2[chosen];
          if (target <= 0) break;
        }
      } else {
        chosen = first(rng);
      }
      std::copy_n(&points[chosen * dim], dim, &centroids[static_cast<std::size_t>(c) * dim]);
      for (std::size_t i = 0; i < n; ++i)
        d2[i] = std::min(d2[i], SquaredDistance(&points[i * dim], &centroids[static_cast<std::size_t>(c) * dim], dim));
    }
    // Lloyd iterations.
    std::vector<int> labels(n, -1);
    double inertia = 0;
    for (int it = 0; it < max_iterations; ++it) {
      bool changed = false;
      inertia = 0;
      for (std::size_t i = 0; i < n; ++i) {
        double d;
        const int c = Nearest(&points[i * dim], centroids, dim, k, &d);
        inertia += d;
        if (c != labels[i]) labels[i] = c, changed = true;
      }
      if (!changed) break;
      std::vector<double> sum(static_cast<std::size_t>(k) * dim, 0.0);
      std::vector<int> count(k, 0);
      for (std::size_t i = 0; i < n; ++i) {
        ++count[labels[i]];
        for (int d = 0; d < dim; ++d) sum[static_cast<std::size_t>(labels[i]) * dim + d] += points[i * dim + d];
      }
      for (int c = 0; c < k; ++c) {
        if (count[c] == 0) {  // empty cluster: restart it at the point farthest from its centroid
          std::size_t far = 0;
          double far_d = -1;
          for (std::size_t i = 0; i < n; ++i) {
            const double d = SquaredDistance(&points[i * dim], &centroids[static_cast<std::size_t>(labels[i]) * dim], dim);
            if (d > far_d) far_d = d, far = i;
          }
          std::copy_n(&points[far * dim], dim, &centroids[static_cast<std::size_t>(c) * dim]);
          continue;
        }
        for (int d = 0; d < dim; ++d)
          centroids[static_cast<std::size_t>(c) * dim + d] = static_cast<float>(sum[static_cast<std::size_t>(c) * dim + d] / count[c]);
      }
    }
    if (inertia < best_inertia) {
      best_inertia = inertia;
      best_labels = labels;
      best_centroids = centroids;
    }
  }
  if (centroids_out) *centroids_out = best_centroids;
  if (inertia_out) *inertia_out = best_inertia;
  return best_labels;
}

Eigen::Vector3d SrgbToLinear(const Eigen::Vector3d& rgb) {
  auto linear = [](double c) {
    c = std::clamp(c, 0.0, 1.0);
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
  };
  return {linear(rgb[0]), linear(rgb[1]), linear(rgb[2])};
}

Eigen::Vector3d SrgbToLab(const Eigen::Vector3d& rgb) {
  const Eigen::Vector3d l = SrgbToLinear(rgb);
  Eigen::Matrix3d m;
  m << 0.4124564, 0.3575761, 0.1804375, 0.2126729, 0.7151522, 0.0721750, 0.0193339, 0.1191920, 0.9503041;
  const Eigen::Vector3d xyz = m * l;
  const Eigen::Vector3d white(0.95047, 1.0, 1.08883);
  auto f = [](double t) { return t > 216.0 / 24389.0 ? std::cbrt(t) : (24389.0 / 27.0 * t + 16.0) / 116.0; };
  const double fx = f(xyz[0] / white[0]), fy = f(xyz[1] / white[1]), fz = f(xyz[2] / white[2]);
  return {116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)};
}

double MeanSilhouette(const std::vector<float>& points, int dim, const std::vector<int>& labels) {
  const std::size_t n = labels.size();
  const int k = n ? *std::max_element(labels.begin(), labels.end()) + 1 : 0;
  std::vector<int> count(k, 0);
  for (int l : labels) ++count[l];
  double total = 0;
  std::vector<double> sum(k);
  for (std::size_t i = 0; i < n; ++i) {
    std::fill(sum.begin(), sum.end(), 0.0);
    for (std::size_t j = 0; j < n; ++j)
      if (j != i) sum[labels[j]] += std::sqrt(SquaredDistance(&points[i * dim], &points[j * dim], dim));
    const int own = labels[i];
    if (count[own] <= 1) continue;  // silhouette 0 for singletons
    const double a = sum[own] / (count[own] - 1);
    double b = std::numeric_limits<double>::infinity();
    for (int c = 0; c < k; ++c)
      if (c != own && count[c] > 0) b = std::min(b, sum[c] / count[c]);
    if (!std::isfinite(b)) continue;
    const double m = std::max(a, b);
    total += m > 0 ? (b - a) / m : 0.0;
  }
  return n ? total / static_cast<double>(n) : 0.0;
}

Segmentation SegmentGaussians(const GaussianCloud& cloud, const SegmentOptions& options) {
  CheckOptions(options);
  const std::size_t n = cloud.size();
  if (n == 0) throw DataError("the Gaussian cloud is empty");
  // Fit on the opaque Gaussians (transparent ones carry little of the images' signal).
  std::vector<std::size_t> fit;
  for (std::size_t i = 0; i < n; ++i)
    if (ActivatedOpacity(cloud[i]) >= options.fit_min_opacity) fit.push_back(i);
  if (fit.size() < 2) {
    fit.resize(n);
    std::iota(fit.begin(), fit.end(), std::size_t{0});
  }
  const bool with_position = !options.position_only && options.position_weight > 0;
  const int dim = options.position_only ? 3 : kFeatureDim + (with_position ? 3 : 0);
  // Centres scaled so that the fitted Gaussians' robust diagonal is position_weight long.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double position_scale = 0;
  if (with_position) {
    const pcl::Indices fit_indices(fit.begin(), fit.end());
    const filters::RobustBounds bounds = filters::ComputeRobustBounds(cloud, &fit_indices);
    origin = bounds.min;
    if (bounds.Diagonal() > 0) position_scale = options.position_weight / bounds.Diagonal();
  }
  std::vector<float> space(n * dim);
  std::size_t nonzero = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (options.position_only) {
      space[i * 3] = cloud[i].x, space[i * 3 + 1] = cloud[i].y, space[i * 3 + 2] = cloud[i].z;
      continue;
    }
    double s = 0;
    for (int d = 0; d < kFeatureDim; ++d) s += double(cloud[i].feat[d]) * cloud[i].feat[d];
    const double norm = std::sqrt(s);
    if (norm > 0) ++nonzero;
    for (int d = 0; d < kFeatureDim; ++d) space[i * dim + d] = norm > 0 ? static_cast<float>(cloud[i].feat[d] / norm) : 0.f;
    if (with_position)
      for (int d = 0; d < 3; ++d)
        space[i * dim + kFeatureDim + d] =
            static_cast<float>(position_scale * (double(cloud[i].getVector3fMap()[d]) - origin[d]));
  }
  if (!options.position_only && nonzero == 0)
    throw DataError(
        "no Gaussian has a region feature (feat all zero or not finite): run pugs_region_features first");
  std::vector<float> fit_points(fit.size() * dim);
  for (std::size_t r = 0; r < fit.size(); ++r) std::copy_n(&space[fit[r] * dim], dim, &fit_points[r * dim]);
  // Silhouette sample (fixed by the seed).
  std::vector<std::size_t> sample(fit.size());
  std::iota(sample.begin(), sample.end(), std::size_t{0});
  std::mt19937_64 rng(options.seed);
  std::shuffle(sample.begin(), sample.end(), rng);
  if (sample.size() > static_cast<std::size_t>(options.silhouette_samples)) sample.resize(options.silhouette_samples);
  std::vector<float> sample_points(sample.size() * dim);
  for (std::size_t r = 0; r < sample.size(); ++r) std::copy_n(&fit_points[sample[r] * dim], dim, &sample_points[r * dim]);

  Segmentation result;
  result.fitted = static_cast<int>(fit.size());
  std::vector<float> centroids;
  auto run = [&](int k, std::vector<float>* c) {
    return KMeans(fit_points, dim, k, options.restarts, options.max_iterations, options.seed + k, c);
  };
  int k = options.clusters;
  if (k > 0) {
    if (static_cast<std::size_t>(k) > fit.size())
      throw OptionError("--clusters " + std::to_string(k) + " but only " + std::to_string(fit.size()) + " Gaussians to fit");
    run(k, &centroids);
  } else {
    double best = -2;
    const int hi = static_cast<int>(std::min<std::size_t>(options.max_clusters, fit.size()));
    for (int kk = options.min_clusters; kk <= hi; ++kk) {
      std::vector<float> c;
      const std::vector<int> labels = run(kk, &c);
      std::vector<int> sample_labels(sample.size());
      for (std::size_t r = 0; r < sample.size(); ++r) sample_labels[r] = labels[sample[r]];
      const double s = MeanSilhouette(sample_points, dim, sample_labels);
      result.silhouette.emplace_back(kk, s);
      if (s > best) best = s, k = kk, centroids = c;
    }
    if (k <= 0) k = 1, run(1, &centroids);
  }
  // Label every Gaussian by its nearest centroid.
  std::vector<int> labels(n);
  for (std::size_t i = 0; i < n; ++i) labels[i] = Nearest(&space[i * dim], centroids, dim, k);
  result.regions = k;
  auto base_colour = [](const GaussianPoint& p) -> Eigen::Vector3d { return DcColour(p).cast<double>(); };
  if (options.merge_chromaticity > 0 && k > 1) {
    // Mean of the Gaussians' chromaticities: shading scales a linear colour and keeps its
    // chromaticity. (The chromaticity of the mean colour would let a cluster that mixes a
    // dark part into a bright one pass for the bright one.)
    auto chromaticity = [&](const GaussianPoint& p) -> Eigen::Vector3d {
      const Eigen::Vector3d linear = SrgbToLinear(base_colour(p));
      const double sum = linear.sum();
      return sum > 0 ? Eigen::Vector3d(linear / sum) : Eigen::Vector3d::Constant(1.0 / 3.0);
    };
    const double min_saturation = options.merge_min_saturation;
    auto saturation = [](const Eigen::Vector3d& c) { return 1 - 3 * c.minCoeff(); };
    MergeClosestClusters(
        cloud, fit, k, chromaticity, options.merge_chromaticity,
        [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
          if (saturation(a) < min_saturation || saturation(b) < min_saturation)
            return std::numeric_limits<double>::infinity();
          return (a - b).norm();
        },
        labels);
  }
  if (options.merge_colour > 0 && k > 1)
    MergeClosestClusters(
        cloud, fit, k, [&](const GaussianPoint& p) { return SrgbToLab(base_colour(p)); },
        options.merge_colour,
        [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return (a - b).norm(); }, labels);
  if (options.vote_neighbours > 1) {
    const int kn = static_cast<int>(std::min<std::size_t>(options.vote_neighbours, n));
    const std::vector<int> nb = NearestNeighbours(cloud, kn);
    std::vector<int> voted(n), votes(k);
    for (std::size_t i = 0; i < n; ++i) {
      std::fill(votes.begin(), votes.end(), 0);
      for (int j = 0; j < kn; ++j) ++votes[labels[nb[i * kn + j]]];
      int best = labels[i];
      for (int c = 0; c < k; ++c)
        if (votes[c] > votes[best]) best = c;
      voted[i] = best;
    }
    labels = voted;
  }
  // Renumber by size, largest first (ties by old label).
  std::vector<int> count(k, 0);
  for (int l : labels) ++count[l];
  std::vector<int> order(k);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return count[a] > count[b]; });
  std::vector<int> rename(k);
  for (int r = 0; r < k; ++r) rename[order[r]] = r;
  result.labels.resize(n);
  for (std::size_t i = 0; i < n; ++i) result.labels[i] = rename[labels[i]];
  result.counts.assign(k, 0);
  for (int l : result.labels) ++result.counts[l];
  // Parts emptied by the vote are dropped from the count.
  while (!result.counts.empty() && result.counts.back() == 0) result.counts.pop_back();
  result.clusters = static_cast<int>(result.counts.size());
  return result;
}

}  // namespace pugs::region
