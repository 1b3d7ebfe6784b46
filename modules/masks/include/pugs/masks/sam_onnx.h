/// \file sam_onnx.h
/// \brief SAM's automatic mask generator on SAM (or MobileSAM / EfficientSAM) exported to ONNX,
/// run through OpenCV DNN: the image encoder once per image, the prompt decoder once per point
/// of a regular grid, then SAM's filtering: predicted IoU, stability score (IoU of the mask
/// logits thresholded at mask_threshold +- offset), box NMS, and removal of small islands and
/// holes (min_mask_region_area) followed by a second NMS that prefers unchanged masks.
///
/// Models, as the common exports write them:
/// - encoder: input `image` 1x3xSxS float (the image resized so its longest side is S,
///   normalised with SAM's pixel mean/std on 0-255 values, zero-padded right and bottom),
///   output `image_embeddings` 1xCxExE;
/// - decoder (segment_anything/utils/onnx.py): inputs `image_embeddings`, `point_coords`
///   1xNx2 (pixels of the SxS frame), `point_labels` 1xN, `mask_input` 1x1x4Ex4E,
///   `has_mask_input` 1, `orig_im_size` 2 (h, w); outputs `masks` 1xKxHxW (logits at the
///   original size), `iou_predictions` 1xK, `low_res_masks` 1xKx4Ex4E. K = 4 (single-mask token
///   then the 3 multimask outputs, of which SAM's generator uses the 3) or K = 1
///   (`--return-single-mask` exports).
/// Each grid point is sent as N = 2 points: the point (label 1) and SAM's padding point (0, 0)
/// with label -1, as SamPredictor does without a box.
#pragma once

#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

#include "pugs/masks/mask_set.h"

namespace pugs::masks {

struct SamOnnxOptions {
  std::string encoder;                   ///< Image-encoder ONNX file.
  std::string decoder;                   ///< Prompt-decoder ONNX file.
  int points_per_side = 32;              ///< Grid of points_per_side^2 prompts.
  double pred_iou_thresh = 0.88;         ///< Drop masks whose predicted IoU is below.
  double stability_score_thresh = 0.95;  ///< Drop masks whose stability score is below.
  double stability_score_offset = 1.0;   ///< Logit offset of the stability score.
  double box_nms_thresh = 0.7;           ///< Box IoU above which the lower-scored mask goes.
  int min_mask_region_area = 100;        ///< Islands and holes smaller than this are removed (0 = off).
  double mask_threshold = 0.0;           ///< Logit threshold of a mask.
  int image_size = 1024;                 ///< Encoder input side S (longest image side is resized to it).
  bool bgr = false;                      ///< Feed B, G, R (the PUGS reference passes cv2.imread's BGR).
  bool Check() const;
};

/// \brief SAM's inclusive box of a mask: {x0, y0, x1, y1} with x1, y1 the last inside column
/// and row; {0, 0, 0, 0} if empty (segment_anything.utils.amg.batched_mask_to_box).
cv::Vec4i SamBox(const cv::Mat1b& mask);
/// \brief IoU of two SAM boxes, areas as (x1 - x0) * (y1 - y0) (torchvision.ops.box_iou).
double SamBoxIou(const cv::Vec4i& a, const cv::Vec4i& b);
/// \brief Greedy NMS: indices kept, best score first; a box goes if its IoU with a kept box is
/// above `threshold`.
std::vector<int> BoxNms(const std::vector<cv::Vec4i>& boxes, const std::vector<float>& scores, double threshold);
/// \brief Stability score of mask logits: |logits > t + offset| / |logits > t - offset| (1 if
/// the second is empty... as SAM: NaN avoided by returning 0).
float StabilityScore(const cv::Mat1f& logits, double threshold, double offset);
/// \brief SAM's small-region clean-up: removes islands (`holes` false) or fills holes (`holes`
/// true) with fewer than `area` pixels (8-connected); keeps the largest island if all are
/// small. Returns whether anything changed.
bool RemoveSmallRegions(cv::Mat1b& mask, int area, bool holes);
/// \brief The AMG point grid: n x n points in [0, 1]^2 at (i + 0.5) / n, x fastest.
std::vector<cv::Point2d> PointGrid(int n);

/// \brief Loads both models once; Generate() runs the automatic generator on one image.
class SamOnnxGenerator {
 public:
  /// \brief Throws DataError naming the file when a model cannot be read by OpenCV DNN, or
  /// lacks the inputs/outputs above, or its shapes disagree (checked with one dry run).
  explicit SamOnnxGenerator(const SamOnnxOptions& options);
  ~SamOnnxGenerator();
  /// \brief Masks of an image (CV_32FC3, RGB in [0, 1]); level = multimask output index.
  std::vector<Mask> Generate(const cv::Mat& rgb);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pugs::masks
