#include "pugs/region/contrastive_loss.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "pugs/core/options.h"
#include "pugs/core/parallel.h"

namespace pugs::region {

void SampledMasks::Resize(int pixels, int masks) {
  num_pixels = pixels;
  num_masks = masks;
  membership.assign(static_cast<std::size_t>(pixels) * words_per_pixel(), 0);
  scale.assign(masks, 0.f);
  area.assign(masks, 0.f);
}

bool ContrastiveLossOptions::Check() const {
  PUGS_CHECK_OPTION_GE(norm_weight, 0.0);
  PUGS_CHECK_OPTION_GE(max_pair_weight, 1.0);
  PUGS_CHECK_OPTION(hard_positive_cos >= -1 && hard_positive_cos <= 1, "hard_positive_cos must be in [-1, 1]");
  PUGS_CHECK_OPTION(hard_negative_cos >= -1 && hard_negative_cos <= 1, "hard_negative_cos must be in [-1, 1]");
  return true;
}

namespace {

template <typename T>
using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

constexpr double kNormEps = 1e-12;

// Pair labels as a P x P byte matrix (1 = same region) from per-pixel kept-mask bitsets.
std::vector<std::uint8_t> PairLabels(const std::vector<std::uint64_t>& kept, int pixels, int words) {
  std::vector<std::uint8_t> label(static_cast<std::size_t>(pixels) * pixels, 0);
  for (int a = 0; a < pixels; ++a) {
    const std::uint64_t* ka = &kept[static_cast<std::size_t>(a) * words];
    for (int b = a + 1; b < pixels; ++b) {
      const std::uint64_t* kb = &kept[static_cast<std::size_t>(b) * words];
      std::uint64_t any = 0;
      for (int w = 0; w < words; ++w) any |= ka[w] & kb[w];
      label[static_cast<std::size_t>(a) * pixels + b] = any != 0;
    }
  }
  return label;
}

// SAGA labels at scale s: per pixel, of the masks with scale >= s only the smallest one
// containing it is kept; every mask with scale < s is kept.
std::vector<std::uint64_t> KeptMasks(const SampledMasks& masks, double s) {
  const int words = masks.words_per_pixel();
  std::vector<std::uint64_t> kept(masks.membership.size(), 0);
  for (int p = 0; p < masks.num_pixels; ++p) {
    int smallest = -1;
    for (int m = 0; m < masks.num_masks; ++m) {
      if (!masks.Contains(p, m)) continue;
      if (masks.scale[m] < s) {
        kept[static_cast<std::size_t>(p) * words + m / 64] |= std::uint64_t{1} << (m % 64);
      } else if (smallest < 0 || masks.scale[m] < masks.scale[smallest]) {
        smallest = m;
      }
    }
    if (smallest >= 0) kept[static_cast<std::size_t>(p) * words + smallest / 64] |= std::uint64_t{1} << (smallest % 64);
  }
  return kept;
}

template <typename T>
void CheckInputs(const RowMatrix<T>& features, const SampledMasks& masks) {
  if (features.rows() != masks.num_pixels)
    throw std::invalid_argument("ContrastiveLoss: " + std::to_string(features.rows()) + " feature rows for " +
                                std::to_string(masks.num_pixels) + " pixels");
  if (masks.membership.size() != static_cast<std::size_t>(masks.num_pixels) * masks.words_per_pixel() ||
      masks.scale.size() != static_cast<std::size_t>(masks.num_masks) ||
      masks.area.size() != static_cast<std::size_t>(masks.num_masks))
    throw std::invalid_argument("ContrastiveLoss: inconsistent SampledMasks arrays");
}

// Norm term and its gradient, added into result.
template <typename T>
void AddNormTerm(const RowMatrix<T>& features, const ContrastiveLossOptions& options, bool squared,
                 ContrastiveLossResult<T>* result) {
  const int P = static_cast<int>(features.rows());
  if (P == 0 || options.norm_weight == 0) return;
  Vector<T> norms = features.rowwise().norm();
  const T mean_norm = norms.mean();
  T value, d_mean;  // d value / d mean_norm
  if (squared) {
    value = T(options.norm_weight) * (1 - mean_norm) * (1 - mean_norm);
    d_mean = -2 * T(options.norm_weight) * (1 - mean_norm);
  } else {
    value = T(options.norm_weight) * (1 - mean_norm);
    d_mean = -T(options.norm_weight);
  }
  result->norm_loss = value;
  result->loss += value;
  for (int p = 0; p < P; ++p) {
    const T n = std::max(norms[p], T(kNormEps));
    result->d_features.row(p) += (d_mean / T(P) / n) * features.row(p);
  }
}

template <typename T>
ContrastiveLossResult<T> PaperLoss(const RowMatrix<T>& features, const SampledMasks& masks,
                                   const ContrastiveLossOptions& options) {
  const int P = static_cast<int>(features.rows()), D = static_cast<int>(features.cols());
  ContrastiveLossResult<T> result;
  result.d_features = RowMatrix<T>::Zero(P, D);
  if (P < 2) {
    AddNormTerm(features, options, false, &result);
    return result;
  }
  Vector<T> norms = features.rowwise().norm().cwiseMax(T(kNormEps));
  const RowMatrix<T> G = norms.cwiseInverse().asDiagonal() * features;
  const RowMatrix<T> cos = G * G.transpose();
  // Each pixel's region is the smallest mask (by area) containing it: with nested masks
  // (a whole-object mask over its parts) "share any mask" would make every pair positive.
  const int words = masks.words_per_pixel();
  std::vector<std::uint64_t> finest(masks.membership.size(), 0);
  for (int p = 0; p < P; ++p) {
    int best = -1;
    for (int m = 0; m < masks.num_masks; ++m)
      if (masks.Contains(p, m) && (best < 0 || masks.area[m] < masks.area[best])) best = m;
    if (best >= 0) finest[static_cast<std::size_t>(p) * words + best / 64] |= std::uint64_t{1} << (best % 64);
  }
  const std::vector<std::uint8_t> label = PairLabels(finest, P, words);
  RowMatrix<T> coeff = RowMatrix<T>::Zero(P, P);  // d loss / d cos, symmetric
  const T inv = T(1) / (T(P) * T(P));
  T pair_loss = 0;
  for (int a = 0; a < P; ++a) {
    for (int b = a + 1; b < P; ++b) {
      const bool same = label[static_cast<std::size_t>(a) * P + b];
      (same ? result.positive_pairs : result.negative_pairs) += 1;
      const T c = cos(a, b);
      if (c <= 0) continue;
      const T sign = same ? T(-1) : T(1);
      pair_loss += 2 * sign * c * inv;  // ordered pairs (a, b) and (b, a)
      coeff(a, b) = coeff(b, a) = 2 * sign * inv;
    }
  }
  result.pair_loss = pair_loss;
  result.loss = pair_loss;
  const RowMatrix<T> dG = coeff * G;
  for (int p = 0; p < P; ++p) {
    const auto g = G.row(p);
    result.d_features.row(p) = (dG.row(p) - dG.row(p).dot(g) * g) / norms[p];
  }
  AddNormTerm(features, options, false, &result);
  return result;
}

template <typename T>
ContrastiveLossResult<T> SagaLoss(const RowMatrix<T>& features, const SampledMasks& masks, const Vector<T>& gate_weight,
                                  const Vector<T>& gate_bias, const std::vector<SampledScale>& scales,
                                  const ContrastiveLossOptions& options, std::uint64_t seed) {
  const int P = static_cast<int>(features.rows()), D = static_cast<int>(features.cols());
  if (gate_weight.size() != D || gate_bias.size() != D)
    throw std::invalid_argument("ContrastiveLoss: gate size differs from the feature dimension");
  ContrastiveLossResult<T> result;
  result.d_features = RowMatrix<T>::Zero(P, D);
  result.d_gate_weight = Vector<T>::Zero(D);
  result.d_gate_bias = Vector<T>::Zero(D);
  if (P >= 2 && !scales.empty()) {
    const int words = masks.words_per_pixel();
    // Labels per scale, and which pairs change label across the scales.
    std::vector<std::vector<std::uint8_t>> labels;
    labels.resize(scales.size());
    ParallelFor(std::size_t{0}, scales.size(),
                [&](std::size_t si) { labels[si] = PairLabels(KeptMasks(masks, scales[si].scale), P, words); });
    std::vector<std::uint8_t> inconsistent(static_cast<std::size_t>(P) * P, 0);
    std::size_t num_inconsistent = 0;
    for (int a = 0; a < P; ++a)
      for (int b = a + 1; b < P; ++b) {
        const std::size_t i = static_cast<std::size_t>(a) * P + b;
        bool any = false, all = true;
        for (const auto& l : labels) any |= l[i] != 0, all &= l[i] != 0;
        inconsistent[i] = any != all;
        num_inconsistent += inconsistent[i];
      }
    const std::size_t num_pairs = static_cast<std::size_t>(P) * (P - 1) / 2;
    const std::size_t num_consistent = num_pairs - num_inconsistent;
    const double keep_consistent =
        num_consistent > 0 ? std::min(1.0, 0.5 * static_cast<double>(num_inconsistent) / static_cast<double>(num_consistent))
                           : 0.0;
    // Pair weights: each pixel's mean area of the masks containing it; small regions weigh more.
    std::vector<double> size(P, 0.0);
    for (int p = 0; p < P; ++p) {
      double sum = 0;
      int count = 0;
      for (int m = 0; m < masks.num_masks; ++m)
        if (masks.Contains(p, m)) sum += masks.area[m], ++count;
      size[p] = count > 0 ? std::max(1.0, sum / count) : 1.0;
    }
    double max_product = 0;
    for (int p = 0; p < P; ++p) max_product = std::max(max_product, size[p]);
    max_product *= max_product;
    std::vector<float> weight(static_cast<std::size_t>(P) * P, 1.f);
    double wmin = std::numeric_limits<double>::infinity(), wmax = -wmin;
    for (int a = 0; a < P; ++a)
      for (int b = a + 1; b < P; ++b) {
        const double w = std::max(1.0, max_product / (size[a] * size[b]));
        weight[static_cast<std::size_t>(a) * P + b] = static_cast<float>(w);
        wmin = std::min(wmin, w), wmax = std::max(wmax, w);
      }
    for (int a = 0; a < P; ++a)
      for (int b = a + 1; b < P; ++b) {
        float& w = weight[static_cast<std::size_t>(a) * P + b];
        w = wmax > wmin ? static_cast<float>(1.0 + (options.max_pair_weight - 1.0) * (w - wmin) / (wmax - wmin)) : 1.f;
      }
    // The consistent pairs drawn at random: one draw for all scales.
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<std::uint8_t> drawn(static_cast<std::size_t>(P) * P, 0);
    for (int a = 0; a < P; ++a)
      for (int b = a + 1; b < P; ++b) {
        const std::size_t i = static_cast<std::size_t>(a) * P + b;
        if (!inconsistent[i]) drawn[i] = unit(rng) < keep_consistent;
      }

    const T inv_scales = T(1) / T(scales.size());
    // Scales are independent: one task each, summed in scale order (deterministic).
    struct ScaleResult {
      T pair_loss = 0;
      int npos = 0, nneg = 0;
      RowMatrix<T> d_features;
      Vector<T> d_weight, d_bias;
    };
    std::vector<ScaleResult> per_scale(scales.size());
    ParallelFor(std::size_t{0}, scales.size(), [&](std::size_t si) {
      ScaleResult& out = per_scale[si];
      const T s = T(scales[si].normalised);
      Vector<T> gate(D);
      for (int d = 0; d < D; ++d) gate[d] = T(1) / (T(1) + std::exp(-(gate_weight[d] * s + gate_bias[d])));
      const RowMatrix<T> H = features * gate.asDiagonal();
      const Vector<T> norms = H.rowwise().norm().cwiseMax(T(kNormEps));
      const RowMatrix<T> G = norms.cwiseInverse().asDiagonal() * H;
      const RowMatrix<T> cos = G * G.transpose();
      const auto& label = labels[si];
      // Selected positives and negatives, then their means.
      int npos = 0, nneg = 0;
      T spos = 0, sneg = 0;
      RowMatrix<T> coeff = RowMatrix<T>::Zero(P, P);
      for (int a = 0; a < P; ++a) {
        const std::size_t row = static_cast<std::size_t>(a) * P;
        for (int b = a + 1; b < P; ++b) {
          const std::size_t i = row + b;
          const bool same = label[i] != 0;
          const T c = cos(a, b);
          const bool take = inconsistent[i] || drawn[i] ||
                            (same ? c < T(options.hard_positive_cos) : c > T(options.hard_negative_cos));
          if (!take) continue;
          const T w = T(weight[i]);
          if (same) {
            ++npos;
            spos += -w * c;
            coeff(a, b) = -w;  // scaled by 1/npos below
          } else {
            ++nneg;
            if (c > 0) {
              sneg += w * c;
              coeff(a, b) = w;  // scaled by 1/nneg below
            }
          }
        }
      }
      const T pos_scale = npos > 0 ? inv_scales / T(npos) : T(0);
      const T neg_scale = nneg > 0 ? inv_scales / T(nneg) : T(0);
      out.pair_loss = spos * pos_scale + sneg * neg_scale;
      out.npos = npos;
      out.nneg = nneg;
      for (int a = 0; a < P; ++a)
        for (int b = a + 1; b < P; ++b) {
          T& c = coeff(a, b);
          if (c == 0) continue;
          c *= label[static_cast<std::size_t>(a) * P + b] ? pos_scale : neg_scale;
          coeff(b, a) = c;
        }
      const RowMatrix<T> dG = coeff * G;
      // Through the normalisation and the gate.
      out.d_features = RowMatrix<T>(P, D);
      Vector<T> d_gate = Vector<T>::Zero(D);
      for (int p = 0; p < P; ++p) {
        const auto g = G.row(p);
        const Eigen::Matrix<T, 1, Eigen::Dynamic> dH = (dG.row(p) - dG.row(p).dot(g) * g) / norms[p];
        out.d_features.row(p) = dH.cwiseProduct(gate.transpose());
        d_gate += dH.cwiseProduct(features.row(p)).transpose();
      }
      out.d_weight = Vector<T>(D);
      out.d_bias = Vector<T>(D);
      for (int d = 0; d < D; ++d) {
        const T dz = d_gate[d] * gate[d] * (1 - gate[d]);
        out.d_bias[d] = dz;
        out.d_weight[d] = dz * s;
      }
    });
    for (const ScaleResult& r : per_scale) {
      result.pair_loss += r.pair_loss;
      result.positive_pairs += r.npos;
      result.negative_pairs += r.nneg;
      result.d_features += r.d_features;
      result.d_gate_weight += r.d_weight;
      result.d_gate_bias += r.d_bias;
    }
    result.loss = result.pair_loss;
  }
  AddNormTerm(features, options, true, &result);
  return result;
}

}  // namespace

template <typename T>
ContrastiveLossResult<T> ContrastiveLoss(const RowMatrix<T>& features, const SampledMasks& masks,
                                         const Vector<T>& gate_weight, const Vector<T>& gate_bias,
                                         const std::vector<SampledScale>& scales,
                                         const ContrastiveLossOptions& options, std::uint64_t seed) {
  CheckInputs(features, masks);
  if (options.form == LossForm::kPaper) return PaperLoss(features, masks, options);
  return SagaLoss(features, masks, gate_weight, gate_bias, scales, options, seed);
}

template ContrastiveLossResult<float> ContrastiveLoss<float>(const RowMatrix<float>&, const SampledMasks&,
                                                             const Vector<float>&, const Vector<float>&,
                                                             const std::vector<SampledScale>&,
                                                             const ContrastiveLossOptions&, std::uint64_t);
template ContrastiveLossResult<double> ContrastiveLoss<double>(const RowMatrix<double>&, const SampledMasks&,
                                                               const Vector<double>&, const Vector<double>&,
                                                               const std::vector<SampledScale>&,
                                                               const ContrastiveLossOptions&, std::uint64_t);

}  // namespace pugs::region
