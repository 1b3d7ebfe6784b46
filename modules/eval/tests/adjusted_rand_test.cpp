// Adjusted Rand index against hand-computed values (contingency tables worked out in the
// comments) and scikit-learn's documented examples.
#include "pugs/eval/adjusted_rand.h"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

namespace pugs::eval {
namespace {

TEST(AdjustedRandIndex, HandComputedValues) {
  // Table {2,1 | 0,1,2}: sum C(n_ij,2) = 2; rows 3,3 -> 6; cols 2,2,2 -> 3; C(6,2) = 15;
  // expected 6*3/15 = 1.2; max 4.5; ARI = 0.8 / 3.3.
  EXPECT_NEAR(AdjustedRandIndex({0, 0, 0, 1, 1, 1}, {0, 0, 1, 1, 2, 2}), 0.8 / 3.3, 1e-12);
  // scikit-learn's documented examples.
  EXPECT_NEAR(AdjustedRandIndex({0, 0, 1, 2}, {0, 0, 1, 1}), 4.0 / 7.0, 1e-12);
  EXPECT_NEAR(AdjustedRandIndex({0, 0, 1, 1}, {0, 0, 1, 2}), 4.0 / 7.0, 1e-12);
  EXPECT_NEAR(AdjustedRandIndex({0, 0, 0, 0}, {0, 1, 2, 3}), 0.0, 1e-12);
  // Below chance: table {1,1 | 1,1}: index 0, expected 2*2/6, max 2 -> -0.5.
  EXPECT_NEAR(AdjustedRandIndex({0, 0, 1, 1}, {0, 1, 0, 1}), -0.5, 1e-12);
}

TEST(AdjustedRandIndex, RenamedLabelsAndTrivialPartitions) {
  EXPECT_DOUBLE_EQ(AdjustedRandIndex({5, 5, 7, 9, 9}, {1, 1, 0, 3, 3}), 1.0);
  EXPECT_DOUBLE_EQ(AdjustedRandIndex({2, 2, 2}, {4, 4, 4}), 1.0);
  EXPECT_DOUBLE_EQ(AdjustedRandIndex({0, 1, 2}, {2, 1, 0}), 1.0);
  EXPECT_THROW(AdjustedRandIndex({0, 1}, {0}), std::invalid_argument);
}

TEST(AdjustedRandIndex, IndependentLabelingsScoreNearZero) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> a(0, 3), b(0, 4);
  std::vector<int> x(20000), y(20000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = a(rng), y[i] = b(rng);
  EXPECT_NEAR(AdjustedRandIndex(x, y), 0.0, 2e-3);
}

}  // namespace
}  // namespace pugs::eval
