// The contrastive loss: gradients against central finite differences (both forms, features and
// scale gate), the paper form against a direct pair-by-pair evaluation, SAGA's scale labels.
#include "pugs/region/contrastive_loss.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pugs::region {
namespace {

using RowMatrixD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// P pixels, nested masks: two halves (large), quarters (small) and one mask over everything.
SampledMasks NestedMasks(int P) {
  SampledMasks m;
  m.Resize(P, 7);
  const float scales[7] = {2.0f, 1.0f, 1.1f, 0.3f, 0.35f, 0.4f, 0.45f};
  for (int k = 0; k < 7; ++k) m.scale[k] = scales[k];
  for (int p = 0; p < P; ++p) {
    m.Set(p, 0);
    m.Set(p, 1 + (2 * p) / P);
    m.Set(p, 3 + (4 * p) / P);
  }
  m.area = {400.f, 200.f, 200.f, 100.f, 100.f, 100.f, 50.f};
  return m;
}

struct Problem {
  RowMatrixD features;
  Eigen::VectorXd w, b;
  SampledMasks masks;
  std::vector<SampledScale> scales;
};

Problem RandomProblem(int P, int D, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Problem pr;
  pr.features = RowMatrixD(P, D);
  for (int i = 0; i < P; ++i)
    for (int d = 0; d < D; ++d) pr.features(i, d) = 0.3 * g(rng);
  pr.w = Eigen::VectorXd(D);
  pr.b = Eigen::VectorXd(D);
  for (int d = 0; d < D; ++d) pr.w[d] = g(rng), pr.b[d] = g(rng);
  pr.masks = NestedMasks(P);
  pr.scales = {{0.5, 0.4}, {1.05, 0.7}, {0.3, 0.0}, {2.5, 1.0}};
  return pr;
}

void CheckGradients(const ContrastiveLossOptions& options, unsigned seed) {
  const Problem pr = RandomProblem(24, 6, seed);
  const std::uint64_t pair_seed = 11;
  const auto base = ContrastiveLoss<double>(pr.features, pr.masks, pr.w, pr.b, pr.scales, options, pair_seed);
  ASSERT_GT(base.positive_pairs + base.negative_pairs, 0);
  const double h = 1e-6;
  double worst = 0;
  auto compare = [&](double analytic, double numeric) {
    const double err = std::abs(analytic - numeric) / std::max(1e-4, std::abs(numeric) + std::abs(analytic));
    worst = std::max(worst, err);
  };
  for (int i = 0; i < pr.features.rows(); ++i)
    for (int d = 0; d < pr.features.cols(); ++d) {
      RowMatrixD plus = pr.features, minus = pr.features;
      plus(i, d) += h;
      minus(i, d) -= h;
      const double lp = ContrastiveLoss<double>(plus, pr.masks, pr.w, pr.b, pr.scales, options, pair_seed).loss;
      const double lm = ContrastiveLoss<double>(minus, pr.masks, pr.w, pr.b, pr.scales, options, pair_seed).loss;
      compare(base.d_features(i, d), (lp - lm) / (2 * h));
    }
  if (options.form == LossForm::kSaga) {
    for (int d = 0; d < pr.w.size(); ++d) {
      Eigen::VectorXd wp = pr.w, wm = pr.w, bp = pr.b, bm = pr.b;
      wp[d] += h, wm[d] -= h, bp[d] += h, bm[d] -= h;
      compare(base.d_gate_weight[d],
              (ContrastiveLoss<double>(pr.features, pr.masks, wp, pr.b, pr.scales, options, pair_seed).loss -
               ContrastiveLoss<double>(pr.features, pr.masks, wm, pr.b, pr.scales, options, pair_seed).loss) /
                  (2 * h));
      compare(base.d_gate_bias[d],
              (ContrastiveLoss<double>(pr.features, pr.masks, pr.w, bp, pr.scales, options, pair_seed).loss -
               ContrastiveLoss<double>(pr.features, pr.masks, pr.w, bm, pr.scales, options, pair_seed).loss) /
                  (2 * h));
    }
  }
  EXPECT_LT(worst, 1e-5);
}

TEST(ContrastiveLoss, SagaGradientMatchesFiniteDifferences) {
  ContrastiveLossOptions options;
  for (unsigned seed : {1u, 2u, 3u}) CheckGradients(options, seed);
}

TEST(ContrastiveLoss, PaperGradientMatchesFiniteDifferences) {
  ContrastiveLossOptions options;
  options.form = LossForm::kPaper;
  for (unsigned seed : {1u, 2u, 3u}) CheckGradients(options, seed);
}

TEST(ContrastiveLoss, PaperFormEqualsThePairSum) {
  const Problem pr = RandomProblem(16, 5, 9);
  ContrastiveLossOptions options;
  options.form = LossForm::kPaper;
  options.norm_weight = 0.7;
  const auto result = ContrastiveLoss<double>(pr.features, pr.masks, pr.w, pr.b, {}, options, 0);
  // Nested masks: the finest (smallest-area) mask of each pixel decides; with the quarters of
  // NestedMasks, pixels are "same" only within a quarter. Here: one mask over all pixels
  // (largest) and two regions of 6 and 10 pixels.
  SampledMasks masks = pr.masks;
  masks.Resize(16, 3);
  masks.area = {400.f, 60.f, 100.f};
  for (int p = 0; p < 16; ++p) masks.Set(p, 0), masks.Set(p, p < 6 ? 1 : 2);
  const auto split = ContrastiveLoss<double>(pr.features, masks, pr.w, pr.b, {}, options, 0);
  double expected = 0, norm = 0;
  const int P = 16;
  for (int a = 0; a < P; ++a) {
    norm += 1 - pr.features.row(a).norm();
    for (int b = 0; b < P; ++b) {
      if (a == b) continue;
      const double c = pr.features.row(a).normalized().dot(pr.features.row(b).normalized());
      const double y = (a < 6) == (b < 6) ? 1 : 0;
      expected += (1 - 2 * y) * std::max(c, 0.0);
    }
  }
  expected = expected / (P * P) + 0.7 * norm / P;
  EXPECT_NEAR(split.loss, expected, 1e-12);
  EXPECT_EQ(split.positive_pairs, 15 + 45);
  EXPECT_EQ(split.negative_pairs, 60);
  // NestedMasks: four quarters of 4 pixels each -> 4 * 6 positive pairs.
  EXPECT_EQ(result.positive_pairs, 24);
}

TEST(ContrastiveLoss, SagaLabelsFollowTheScale) {
  // Two pixels in different small masks (0.3, 0.35) of the same half (1.0): at scale 0.2 they
  // are apart (each keeps its quarter), at scale 0.5 together (the half is the smallest mask
  // >= 0.5 for both), and above every mask together.
  SampledMasks m;
  m.Resize(2, 3);
  m.scale = {1.0f, 0.3f, 0.35f};
  m.area = {200.f, 100.f, 100.f};
  m.Set(0, 0), m.Set(1, 0), m.Set(0, 1), m.Set(1, 2);
  RowMatrixD f(2, 2);
  f << 1, 0, 0, 1;  // cos 0: negative pair is not "hard", positive pair is
  Eigen::VectorXd w = Eigen::VectorXd::Zero(2), b = Eigen::VectorXd::Constant(2, 5.0);
  ContrastiveLossOptions options;
  options.norm_weight = 0;
  auto at = [&](double s) {
    return ContrastiveLoss<double>(f, m, w, b, {{s, 0.5}}, options, 0);
  };
  EXPECT_EQ(at(0.2).positive_pairs, 0);
  EXPECT_EQ(at(0.5).positive_pairs, 1);
  EXPECT_EQ(at(3.0).positive_pairs, 1);
  // Two scales that disagree: the pair is inconsistent and taken at both.
  const auto both = ContrastiveLoss<double>(f, m, w, b, {{0.2, 0.1}, {0.5, 0.5}}, options, 0);
  EXPECT_EQ(both.positive_pairs, 1);
  EXPECT_EQ(both.negative_pairs, 1);
}

TEST(ContrastiveLoss, RefusesMismatchedInputs) {
  const Problem pr = RandomProblem(8, 4, 1);
  SampledMasks masks = pr.masks;
  masks.Resize(7, 7);
  EXPECT_THROW(ContrastiveLoss<double>(pr.features, masks, pr.w, pr.b, pr.scales, {}, 0), std::invalid_argument);
  EXPECT_THROW(ContrastiveLoss<double>(pr.features, pr.masks, Eigen::VectorXd::Zero(3), pr.b, pr.scales, {}, 0),
               std::invalid_argument);
}

}  // namespace
}  // namespace pugs::region
