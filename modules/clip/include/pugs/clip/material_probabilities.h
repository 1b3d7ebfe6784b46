/// \file material_probabilities.h
/// \brief From CLIP features to material probabilities, as the reference's property
/// prediction does (reference-pipeline.md section 1.8): per-point feature = mean over visible
/// views, L2-normalised; text features L2-normalised; P = softmax(cos / T).
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace pugs::clip {

/// \brief softmax(logits / temperature), computed stably (the maximum is subtracted first), so
/// a tiny temperature gives a one-hot (ties share equally) instead of inf/inf, and a huge one
/// tends to uniform. Throws std::invalid_argument for temperature <= 0, a non-finite logit or
/// no logits.
std::vector<double> SoftmaxWithTemperature(const std::vector<double>& logits, double temperature);

/// \brief Rows scaled to unit length (CV_32F in, CV_32F out); throws std::invalid_argument
/// for a zero row.
cv::Mat L2NormalizeRows(const cv::Mat& rows);

/// \brief Material probabilities of one point: `feature_sum` (the sum, or mean, of its
/// per-view image features, 1 x E) is normalised, its cosine with each unit row of
/// `text_unit` (K x E) divided by T goes through the softmax. Throws std::invalid_argument
/// for mismatched dimensions or a zero feature.
std::vector<double> MaterialProbabilities(const cv::Mat& feature_sum, const cv::Mat& text_unit,
                                          double temperature);

}  // namespace pugs::clip
