/// \file contrastive_loss.h
/// \brief The region-aware contrastive loss on sampled pixel features, with its exact gradient.
///
/// Two forms (reference-pipeline.md section 1.5, paper Eq. L_region):
/// - **SAGA** (the reference code's default): a scale gate g(s) = sigmoid(W s + b) in (0,1)^D
///   multiplies each rendered feature, which is then L2-normalised; for each sampled scale s the
///   pair label is "the two pixels share the smallest mask of scale >= s that contains each of
///   them, or any mask of scale < s"; the pairs taken are those whose label changes across the
///   sampled scales, about half as many consistent ones drawn at random, the hard positives
///   (cos < 0.75) and the hard negatives (cos > 0.5); pair weights (small regions weigh more)
///   are rescaled to [1, 10]; loss per scale = mean(-w cos) over positives + mean(w relu(cos))
///   over negatives, averaged over scales, plus norm_weight (1 - mean_p |F(p)|)^2.
/// - **paper**: (1/P^2) sum over ordered pairs a != b of (1 - 2 y_ab) max(cos_ab, 0) with
///   y = "the pixels share a mask" and cos of the normalised (ungated) features, plus
///   norm_weight (1/P) sum_p (1 - |F(p)|). With overlapping masks "the pixels share a mask"
///   is ambiguous; here each pixel belongs to the smallest mask (by area) containing it and
///   y = 1 when those coincide (the literal "share any mask" makes every pair positive as
///   soon as one mask covers the whole object, and the features collapse).
///
/// Mask membership of the sampled pixels is a bitset per pixel (any number of masks).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace pugs::region {

enum class LossForm {
  kSaga,   ///< Scale-aware SAGA loss of the reference code (default).
  kPaper,  ///< The paper's two-line form.
};

/// \brief The masks of one view as seen by the sampled pixels.
struct SampledMasks {
  int num_pixels = 0;
  int num_masks = 0;
  /// Bitset of the masks containing each pixel: words_per_pixel() uint64 per pixel.
  std::vector<std::uint64_t> membership;
  std::vector<float> scale;   ///< Per mask: 3D scale (metres), used to order masks.
  std::vector<float> area;    ///< Per mask: area in pixels (pair weights).

  int words_per_pixel() const { return (num_masks + 63) / 64; }
  bool Contains(int pixel, int mask) const {
    return (membership[static_cast<std::size_t>(pixel) * words_per_pixel() + mask / 64] >> (mask % 64)) & 1u;
  }
  void Set(int pixel, int mask) {
    membership[static_cast<std::size_t>(pixel) * words_per_pixel() + mask / 64] |= std::uint64_t{1} << (mask % 64);
  }
  /// \brief Sizes the arrays for `pixels` x `masks` (membership cleared).
  void Resize(int pixels, int masks);
};

/// \brief One scale at which the SAGA loss compares pixels.
struct SampledScale {
  double scale = 0;       ///< Threshold in metres for the pair labels.
  double normalised = 0;  ///< Quantile-normalised value in [0, 1] fed to the gate.
};

struct ContrastiveLossOptions {
  LossForm form = LossForm::kSaga;
  double norm_weight = 1.0;           ///< Weight of the feature-norm term (reference rfn = 1).
  double hard_positive_cos = 0.75;    ///< SAGA: positives below this cosine are always taken.
  double hard_negative_cos = 0.5;     ///< SAGA: negatives above this cosine are always taken.
  double max_pair_weight = 10.0;      ///< SAGA: pair weights rescaled to [1, this].
  bool Check() const;
};

/// \brief Loss value and gradients (same shapes as the inputs).
template <typename T>
struct ContrastiveLossResult {
  T loss = 0;
  T pair_loss = 0;  ///< Contrastive part.
  T norm_loss = 0;  ///< Feature-norm part.
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> d_features;  ///< P x D
  Eigen::Matrix<T, Eigen::Dynamic, 1> d_gate_weight, d_gate_bias;              ///< D (SAGA only)
  int positive_pairs = 0, negative_pairs = 0;  ///< Pairs taken (summed over scales).
};

/// \brief Loss of the rendered features `features` (P x D, row p = pixel p) of the sampled
/// pixels. For SAGA, `gate_weight`/`gate_bias` (D) are the scale gate and `scales` the sampled
/// scales; `seed` draws the random consistent pairs (same seed, same pairs). The paper form
/// ignores the gate and the scales.
template <typename T>
ContrastiveLossResult<T> ContrastiveLoss(
    const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& features, const SampledMasks& masks,
    const Eigen::Matrix<T, Eigen::Dynamic, 1>& gate_weight, const Eigen::Matrix<T, Eigen::Dynamic, 1>& gate_bias,
    const std::vector<SampledScale>& scales, const ContrastiveLossOptions& options, std::uint64_t seed);

}  // namespace pugs::region
