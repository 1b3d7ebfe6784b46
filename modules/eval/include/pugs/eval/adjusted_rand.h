/// \file adjusted_rand.h
/// \brief Agreement of two labelings of the same items (clusters vs ground-truth parts):
/// the adjusted Rand index of Hubert and Arabie (1985), as scikit-learn's adjusted_rand_score.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace pugs::eval {

/// \brief Adjusted Rand index of two labelings: 1 for identical partitions (labels may be
/// renamed), about 0 for independent ones, negative below chance. Labels are arbitrary
/// integers. Two trivial partitions that agree (both one cluster, or both all singletons)
/// give 1, as scikit-learn. Throws std::invalid_argument if the sizes differ.
double AdjustedRandIndex(const std::vector<int>& truth, const std::vector<int>& predicted);

}  // namespace pugs::eval
