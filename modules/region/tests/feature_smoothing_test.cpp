// kNN feature smoothing: neighbour lists against brute force, forward values, and the backward
// pass against central finite differences (with and without re-normalisation, with dropout).
#include "pugs/region/feature_smoothing.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace pugs::region {
namespace {

GaussianCloud RandomCentres(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  GaussianCloud cloud;
  for (int i = 0; i < n; ++i) {
    GaussianPoint p;
    p.x = u(rng), p.y = u(rng), p.z = u(rng);
    cloud.push_back(p);
  }
  return cloud;
}

TEST(NearestNeighbours, MatchBruteForceWithSelfFirst) {
  const GaussianCloud cloud = RandomCentres(300, 4);
  const int k = 6;
  const std::vector<int> nb = NearestNeighbours(cloud, k);
  ASSERT_EQ(nb.size(), 300u * k);
  for (int i = 0; i < 300; ++i) {
    EXPECT_EQ(nb[i * k], i);
    std::vector<std::pair<float, int>> all;
    for (int j = 0; j < 300; ++j)
      all.emplace_back((cloud[i].getVector3fMap() - cloud[j].getVector3fMap()).squaredNorm(), j);
    std::sort(all.begin(), all.end());
    std::vector<int> expected, got(nb.begin() + i * k, nb.begin() + (i + 1) * k);
    for (int j = 0; j < k; ++j) expected.push_back(all[j].second);
    std::sort(expected.begin(), expected.end());
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, expected);
  }
}

void CheckBackward(int subset, bool renormalise) {
  const int n = 40, k = 5, D = 4;
  const GaussianCloud cloud = RandomCentres(n, 8);
  NeighbourSmoothing<double> smoothing(NearestNeighbours(cloud, k), k, D);
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> f(n * D), weights(n * D);
  for (double& v : f) v = g(rng);
  for (double& v : weights) v = g(rng);
  auto loss = [&](const std::vector<double>& x) {
    std::vector<double> out;
    smoothing.Forward(x, subset, renormalise, 77, &out);
    double s = 0;
    for (std::size_t i = 0; i < out.size(); ++i) s += weights[i] * out[i];
    return s;
  };
  std::vector<double> out, grad;
  smoothing.Forward(f, subset, renormalise, 77, &out);
  if (renormalise)
    for (int i = 0; i < n; ++i) {
      double s = 0;
      for (int d = 0; d < D; ++d) s += out[i * D + d] * out[i * D + d];
      EXPECT_NEAR(s, 1.0, 1e-12);
    }
  smoothing.Backward(weights, &grad);
  const double h = 1e-6;
  for (std::size_t i = 0; i < f.size(); ++i) {
    std::vector<double> p = f, m = f;
    p[i] += h, m[i] -= h;
    EXPECT_NEAR(grad[i], (loss(p) - loss(m)) / (2 * h), 1e-6) << i;
  }
}

TEST(NeighbourSmoothing, BackwardMatchesFiniteDifferences) {
  CheckBackward(5, false);
  CheckBackward(3, true);
  CheckBackward(5, true);
}

TEST(NeighbourSmoothing, SavedFormIsTheMeanOfUnitFeatures) {
  const GaussianCloud cloud = RandomCentres(20, 1);
  const std::vector<int> nb = NearestNeighbours(cloud, 3);
  NeighbourSmoothing<float> smoothing(nb, 3, 2);
  std::vector<float> f(40), out;
  for (int i = 0; i < 20; ++i) f[2 * i] = (i % 2) ? 3.f : -0.5f, f[2 * i + 1] = 0.f;
  smoothing.Forward(f, 3, false, 0, &out);
  for (int i = 0; i < 20; ++i) {
    float expected = 0;
    for (int j = 0; j < 3; ++j) expected += (nb[i * 3 + j] % 2 ? 1.f : -1.f) / 3.f;
    EXPECT_NEAR(out[2 * i], expected, 1e-6f);
    EXPECT_LE(std::abs(out[2 * i]), 1.f + 1e-6f);
  }
}

}  // namespace
}  // namespace pugs::region
