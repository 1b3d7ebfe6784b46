#include "pugs/clip/material_probabilities.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pugs::clip {

std::vector<double> SoftmaxWithTemperature(const std::vector<double>& logits, double temperature) {
  if (!(temperature > 0.0) || !std::isfinite(temperature))
    throw std::invalid_argument("softmax temperature must be a positive number");
  if (logits.empty()) throw std::invalid_argument("softmax of no logits");
  for (double v : logits)
    if (!std::isfinite(v)) throw std::invalid_argument("softmax of a non-finite logit");
  const double top = *std::max_element(logits.begin(), logits.end());
  std::vector<double> p(logits.size());
  double sum = 0.0;
  for (std::size_t k = 0; k < logits.size(); ++k) {
    // (v - top) / T <= 0: exp never overflows; the maximum gives exp(0) = 1, so sum >= 1.
    p[k] = std::exp((logits[k] - top) / temperature);
    sum += p[k];
  }
  for (double& v : p) v /= sum;
  return p;
}

cv::Mat L2NormalizeRows(const cv::Mat& rows) {
  cv::Mat out;
  rows.convertTo(out, CV_32F);
  for (int r = 0; r < out.rows; ++r) {
    const double n = cv::norm(out.row(r));
    if (!(n > 0.0) || !std::isfinite(n)) throw std::invalid_argument("cannot normalise a zero or non-finite feature");
    out.row(r) /= n;
  }
  return out;
}

std::vector<double> MaterialProbabilities(const cv::Mat& feature_sum, const cv::Mat& text_unit, double temperature) {
  if (feature_sum.total() != static_cast<std::size_t>(text_unit.cols))
    throw std::invalid_argument("image feature dimension " + std::to_string(feature_sum.total()) +
                                " differs from the text feature dimension " + std::to_string(text_unit.cols));
  const cv::Mat z = L2NormalizeRows(feature_sum.reshape(1, 1));
  std::vector<double> cos(static_cast<std::size_t>(text_unit.rows));
  for (int k = 0; k < text_unit.rows; ++k) cos[static_cast<std::size_t>(k)] = z.dot(text_unit.row(k));
  return SoftmaxWithTemperature(cos, temperature);
}

}  // namespace pugs::clip
