#include "pugs/filters/material_propagation.h"

#include <pcl/common/point_tests.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pugs/core/error.h"
#include "pugs/filters/material_fields.h"

namespace pugs::filters {
namespace {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

bool UsableFeature(const GaussianPoint& p) {
  bool any = false;
  for (const float v : p.feat) {
    if (!std::isfinite(v)) return false;
    if (v != 0.f) any = true;
  }
  return any;
}

}  // namespace

const char* PropagationMethodName(PropagationMethod method) {
  switch (method) {
    case PropagationMethod::kSoftmax: return "softmax";
    case PropagationMethod::kArgmax: return "argmax";
    case PropagationMethod::kKnn: return "knn";
    case PropagationMethod::kLocal: return "local";
  }
  return "?";
}

bool ParsePropagationMethod(const std::string& name, PropagationMethod* method) {
  for (const auto m : {PropagationMethod::kSoftmax, PropagationMethod::kArgmax, PropagationMethod::kKnn,
                       PropagationMethod::kLocal}) {
    if (name == PropagationMethodName(m)) {
      *method = m;
      return true;
    }
  }
  return false;
}

std::vector<double> Softmax(const std::vector<double>& logits, double temperature) {
  if (!(temperature > 0.0) || !std::isfinite(temperature))
    throw std::invalid_argument("Softmax: temperature must be finite and > 0");
  std::vector<double> p(logits.size());
  if (logits.empty()) return p;
  double top = -std::numeric_limits<double>::infinity();
  for (const double l : logits) {
    if (std::isnan(l)) throw std::invalid_argument("Softmax: NaN logit");
    top = std::max(top, l);
  }
  if (std::isinf(top)) {
    // +inf logits share the mass; all -inf: uniform (no information).
    std::size_t count = 0;
    for (const double l : logits) count += (l == top);
    for (std::size_t i = 0; i < p.size(); ++i) p[i] = logits[i] == top ? 1.0 / count : 0.0;
    return p;
  }
  double sum = 0;
  for (std::size_t i = 0; i < p.size(); ++i) sum += (p[i] = std::exp((logits[i] - top) / temperature));
  for (double& v : p) v /= sum;
  return p;
}

void MaterialPropagation::applyFilter(GaussianCloud& output) {
  CheckOptions(options_);
  stats_ = {};
  target_indices_.clear();
  if (!sources_) throw OptionError("MaterialPropagation: no sources set (setSources)");
  CheckMaterialCandidates(materials_, "materials");
  const int k = static_cast<int>(materials_.size());
  const bool by_feature = options_.method != PropagationMethod::kKnn;

  output = *input_;
  std::vector<bool> is_target(output.size(), false);
  for (const auto i : *indices_) {
    const GaussianPoint& p = (*input_)[i];
    if (pcl::isXYZFinite(p) && std::isfinite(p.opacity) && ActivatedOpacity(p) > options_.opacity_threshold &&
        !is_target[i]) {
      is_target[i] = true;
      target_indices_.push_back(i);
    }
  }
  for (std::size_t i = 0; i < output.size(); ++i)
    if (!is_target[i]) ClearMaterialFields(output[i]);
  stats_.targets = target_indices_.size();
  stats_.non_targets = output.size() - stats_.targets;
  if (target_indices_.empty()) {
    throw DataError("MaterialPropagation: no Gaussian has opacity above " +
                    std::to_string(options_.opacity_threshold) + " (no targets)");
  }

  // Labelled sources, their probabilities, and (feature methods) the ones with a feature.
  pcl::IndicesPtr labelled(new pcl::Indices);
  std::vector<std::vector<double>> probabilities(sources_->size());
  for (std::size_t s = 0; s < sources_->size(); ++s) {
    const GaussianPoint& p = (*sources_)[s];
    if (!pcl::isXYZFinite(p) || !HasMaterialProbabilities(p, k)) {
      ++stats_.sources_unlabelled;
      continue;
    }
    for (int i = k; i < kMaxMaterials; ++i) {
      if (p.mat_prob[i] != 0.f)
        throw DataError("MaterialPropagation: source " + std::to_string(s) + " has a probability for candidate " +
                        std::to_string(i) + " but there are only " + std::to_string(k) +
                        " materials (sources and materials.json do not match)");
    }
    double sum = 0;
    for (int i = 0; i < k; ++i) sum += p.mat_prob[i];
    probabilities[s].resize(k);
    for (int i = 0; i < k; ++i) probabilities[s][i] = p.mat_prob[i] / sum;
    labelled->push_back(static_cast<int>(s));
  }
  if (labelled->empty()) {
    throw DataError("MaterialPropagation: none of the " + std::to_string(sources_->size()) +
                    " sources has material probabilities (run pugs_clip on them first)");
  }
  pcl::Indices featured;
  if (by_feature) {
    for (const auto s : *labelled) {
      if (UsableFeature((*sources_)[s])) {
        featured.push_back(s);
      } else {
        ++stats_.sources_bad_feature;
      }
    }
    if (featured.empty()) {
      throw DataError("MaterialPropagation: no labelled source has a region feature (feat all zero or not "
                      "finite); run pugs_region_features first or use the knn method");
    }
  }

  pcl::KdTreeFLANN<GaussianPoint> tree;
  tree.setInputCloud(sources_, labelled);
  auto nearest_mean = [&](const GaussianPoint& query, int neighbours, std::vector<double>& out) {
    const int n = std::min<int>(neighbours, static_cast<int>(labelled->size()));
    pcl::Indices found(n);
    std::vector<float> sq(n);
    const int got = tree.nearestKSearch(query, n, found, sq);
    out.assign(k, 0.0);
    for (int j = 0; j < got; ++j)
      for (int i = 0; i < k; ++i) out[i] += probabilities[found[j]][i] / got;
  };

  std::vector<std::size_t> feature_targets;
  if (by_feature) {
    std::size_t with_feature = 0;
    for (const auto t : target_indices_) with_feature += UsableFeature((*input_)[t]);
    if (with_feature == 0) {
      throw DataError("MaterialPropagation: no target Gaussian has a region feature (feat all zero or not finite); "
                      "run pugs_region_features first or use the knn method");
    }
  }
  std::vector<double> p;
  for (const auto t : target_indices_) {
    if (by_feature && UsableFeature((*input_)[t])) {
      feature_targets.push_back(t);
      continue;
    }
    if (by_feature) ++stats_.knn_fallback_targets;
    nearest_mean((*input_)[t], by_feature ? 1 : options_.knn_k, p);
    SetMaterialProbabilities(output[t], p, materials_);
  }
  stats_.sources_used = by_feature ? featured.size() : labelled->size();
  if (feature_targets.empty()) return;

  // Feature methods: logits = F_t F_s^T in blocks of targets, in parallel over blocks.
  const std::size_t m = featured.size();
  RowMatrixXf source_features(m, kFeatureDim);
  Eigen::MatrixXd source_probabilities(m, k);
  for (std::size_t j = 0; j < m; ++j) {
    const GaussianPoint& s = (*sources_)[featured[j]];
    for (int d = 0; d < kFeatureDim; ++d) source_features(j, d) = s.feat[d];
    for (int i = 0; i < k; ++i) source_probabilities(j, i) = probabilities[featured[j]][i];
  }
  const double inv_t = 1.0 / options_.temperature;
  if (options_.method == PropagationMethod::kLocal) {
    // Softmax over the nearest featured sources in xyz only.
    pcl::IndicesPtr featured_ptr(new pcl::Indices(featured));
    pcl::KdTreeFLANN<GaussianPoint> local_tree;
    local_tree.setInputCloud(sources_, featured_ptr);
    std::vector<int> row_of_source(sources_->size(), -1);
    for (std::size_t j = 0; j < m; ++j) row_of_source[featured[j]] = static_cast<int>(j);
    const int n = std::min<int>(options_.local_k, static_cast<int>(m));
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, feature_targets.size()),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        pcl::Indices found(n);
                        std::vector<float> sq(n);
                        std::vector<double> logits, px(k);
                        for (std::size_t r = range.begin(); r != range.end(); ++r) {
                          const GaussianPoint& target = (*input_)[feature_targets[r]];
                          const int got = local_tree.nearestKSearch(target, n, found, sq);
                          logits.resize(got);
                          for (int j = 0; j < got; ++j) {
                            const GaussianPoint& source = (*sources_)[found[j]];
                            double dot = 0;
                            for (int d = 0; d < kFeatureDim; ++d) dot += double(target.feat[d]) * source.feat[d];
                            logits[j] = dot;
                          }
                          const std::vector<double> w = Softmax(logits, options_.temperature);
                          std::fill(px.begin(), px.end(), 0.0);
                          for (int j = 0; j < got; ++j)
                            for (int i = 0; i < k; ++i) px[i] += w[j] * source_probabilities(row_of_source[found[j]], i);
                          SetMaterialProbabilities(output[feature_targets[r]], px, materials_);
                        }
                      });
    return;
  }
  constexpr std::size_t kBlock = 256;
  const std::size_t blocks = (feature_targets.size() + kBlock - 1) / kBlock;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks), [&](const tbb::blocked_range<std::size_t>& range) {
    RowMatrixXf target_features;
    Eigen::MatrixXf logits;
    Eigen::VectorXd weights(m);
    std::vector<double> px(k);
    for (std::size_t b = range.begin(); b != range.end(); ++b) {
      const std::size_t begin = b * kBlock, end = std::min(feature_targets.size(), begin + kBlock);
      target_features.resize(end - begin, kFeatureDim);
      for (std::size_t r = begin; r < end; ++r)
        for (int d = 0; d < kFeatureDim; ++d) target_features(r - begin, d) = (*input_)[feature_targets[r]].feat[d];
      logits.noalias() = target_features * source_features.transpose();
      for (std::size_t r = begin; r < end; ++r) {
        const auto row = logits.row(r - begin);
        Eigen::Index best = 0;
        const float top = row.maxCoeff(&best);  // first maximum on ties
        if (options_.method == PropagationMethod::kArgmax) {
          for (int i = 0; i < k; ++i) px[i] = source_probabilities(best, i);
        } else {
          for (std::size_t j = 0; j < m; ++j)
            weights[j] = std::exp((static_cast<double>(row[j]) - top) * inv_t);
          weights /= weights.sum();
          const Eigen::VectorXd mixed = source_probabilities.transpose() * weights;
          for (int i = 0; i < k; ++i) px[i] = mixed[i];
        }
        SetMaterialProbabilities(output[feature_targets[r]], px, materials_);
      }
    }
  });
}

}  // namespace pugs::filters
