// Temperature softmax and the cosine -> probability step, against a slow reference.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "pugs/clip/material_probabilities.h"

namespace pugs::clip {
namespace {

// Direct formula in long double (no max subtraction): fine for moderate logits / T.
std::vector<double> SlowSoftmax(const std::vector<double>& x, double t) {
  long double sum = 0;
  for (double v : x) sum += std::exp(static_cast<long double>(v) / t);
  std::vector<double> p;
  for (double v : x) p.push_back(static_cast<double>(std::exp(static_cast<long double>(v) / t) / sum));
  return p;
}

TEST(SoftmaxWithTemperature, MatchesSlowReference) {
  const std::vector<double> cos = {0.31, 0.27, -0.05, 0.30};
  for (double t : {0.01, 0.1, 1.0, 7.0}) {
    const auto p = SoftmaxWithTemperature(cos, t);
    const auto q = SlowSoftmax(cos, t);
    double sum = 0;
    for (std::size_t k = 0; k < p.size(); ++k) {
      EXPECT_NEAR(p[k], q[k], 1e-12) << "T " << t;
      sum += p[k];
    }
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
}

TEST(SoftmaxWithTemperature, EdgeCases) {
  // Tiny temperature: one-hot on the maximum, no inf/inf NaN.
  auto p = SoftmaxWithTemperature({0.2, 0.5, 0.1}, 1e-300);
  EXPECT_EQ(p, (std::vector<double>{0.0, 1.0, 0.0}));
  // Ties share equally, even at a tiny temperature.
  p = SoftmaxWithTemperature({0.5, 0.5, 0.1}, 1e-9);
  EXPECT_DOUBLE_EQ(p[0], 0.5);
  EXPECT_DOUBLE_EQ(p[1], 0.5);
  EXPECT_DOUBLE_EQ(p[2], 0.0);
  // Huge temperature: uniform.
  p = SoftmaxWithTemperature({1.0, -1.0, 0.0, 0.3}, 1e12);
  for (double v : p) EXPECT_NEAR(v, 0.25, 1e-12);
  // One candidate: probability 1 whatever the logit.
  EXPECT_EQ(SoftmaxWithTemperature({-0.7}, 0.1), (std::vector<double>{1.0}));
  // Shift invariance, and large logits do not overflow.
  const auto a = SoftmaxWithTemperature({1000.0, 1000.5}, 0.1);
  const auto b = SoftmaxWithTemperature({0.0, 0.5}, 0.1);
  EXPECT_NEAR(a[0], b[0], 1e-12);
  EXPECT_NEAR(a[1], b[1], 1e-12);
  // Refusals.
  EXPECT_THROW(SoftmaxWithTemperature({0.1}, 0.0), std::invalid_argument);
  EXPECT_THROW(SoftmaxWithTemperature({0.1}, -0.1), std::invalid_argument);
  EXPECT_THROW(SoftmaxWithTemperature({0.1}, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(SoftmaxWithTemperature({}, 0.1), std::invalid_argument);
  EXPECT_THROW(SoftmaxWithTemperature({0.1, std::numeric_limits<double>::infinity()}, 0.1), std::invalid_argument);
}

TEST(MaterialProbabilities, CosineOfNormalisedMeanFeature) {
  // Two views of one point; the sum (not yet normalised) is what the stage accumulates.
  cv::Mat views = (cv::Mat_<float>(2, 3) << 2, 0, 0, 0, 1, 0);
  cv::Mat sum;
  cv::reduce(views, sum, 0, cv::REDUCE_SUM);
  const cv::Mat text = L2NormalizeRows((cv::Mat_<float>(2, 3) << 1, 0, 0, 1, 1, 0));
  const auto p = MaterialProbabilities(sum, text, 0.1);
  // z = (2,1,0)/sqrt5: cos0 = 2/sqrt5, cos1 = 3/sqrt10.
  const auto q = SlowSoftmax({2 / std::sqrt(5.0), 3 / std::sqrt(10.0)}, 0.1);
  EXPECT_NEAR(p[0], q[0], 1e-6);
  EXPECT_NEAR(p[1], q[1], 1e-6);
  // Scaling the feature (a mean instead of a sum) changes nothing.
  const auto p2 = MaterialProbabilities(sum * 0.5, text, 0.1);
  EXPECT_NEAR(p2[0], p[0], 1e-7);
  EXPECT_THROW(MaterialProbabilities(cv::Mat::zeros(1, 3, CV_32F), text, 0.1), std::invalid_argument);
  EXPECT_THROW(MaterialProbabilities(cv::Mat::ones(1, 4, CV_32F), text, 0.1), std::invalid_argument);
  EXPECT_THROW(L2NormalizeRows(cv::Mat::zeros(1, 3, CV_32F)), std::invalid_argument);
}

}  // namespace
}  // namespace pugs::clip
