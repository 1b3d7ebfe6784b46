#include "pugs/eval/adjusted_rand.h"

#include <map>
#include <string>
#include <stdexcept>
#include <utility>

namespace pugs::eval {

double AdjustedRandIndex(const std::vector<int>& truth, const std::vector<int>& predicted) {
  if (truth.size() != predicted.size())
    throw std::invalid_argument("AdjustedRandIndex: " + std::to_string(truth.size()) + " true labels but " +
                                std::to_string(predicted.size()) + " predicted ones");
  const double n = static_cast<double>(truth.size());
  if (truth.size() < 2) return 1.0;
  std::map<std::pair<int, int>, double> joint;
  std::map<int, double> rows, cols;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    joint[{truth[i], predicted[i]}] += 1;
    rows[truth[i]] += 1;
    cols[predicted[i]] += 1;
  }
  auto pairs = [](double m) { return 0.5 * m * (m - 1); };
  double index = 0, sum_rows = 0, sum_cols = 0;
  for (const auto& [key, m] : joint) index += pairs(m);
  for (const auto& [key, m] : rows) sum_rows += pairs(m);
  for (const auto& [key, m] : cols) sum_cols += pairs(m);
  const double expected = sum_rows * sum_cols / pairs(n);
  const double maximum = 0.5 * (sum_rows + sum_cols);
  if (maximum == expected) return 1.0;  // both trivial and equal (one cluster / all singletons)
  return (index - expected) / (maximum - expected);
}

}  // namespace pugs::eval
