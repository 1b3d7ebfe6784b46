#include "pugs/masks/sam_onnx.h"

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>

#include "pugs/core/error.h"
#include "pugs/core/options.h"
#include "pugs/io/onnx_model.h"

namespace pugs::masks {

bool SamOnnxOptions::Check() const {
  PUGS_CHECK_OPTION_GE(points_per_side, 1);
  PUGS_CHECK_OPTION_LE(points_per_side, 256);
  PUGS_CHECK_OPTION_GE(pred_iou_thresh, 0.0);
  PUGS_CHECK_OPTION_GE(stability_score_thresh, 0.0);
  PUGS_CHECK_OPTION_LE(stability_score_thresh, 1.0);
  PUGS_CHECK_OPTION_GE(stability_score_offset, 0.0);
  PUGS_CHECK_OPTION_GT(box_nms_thresh, 0.0);
  PUGS_CHECK_OPTION_LE(box_nms_thresh, 1.0);
  PUGS_CHECK_OPTION_GE(min_mask_region_area, 0);
  PUGS_CHECK_OPTION_GE(image_size, 16);
  return true;
}

cv::Vec4i SamBox(const cv::Mat1b& mask) {
  const cv::Rect r = cv::boundingRect(mask);
  if (r.area() == 0) return {0, 0, 0, 0};
  return {r.x, r.y, r.x + r.width - 1, r.y + r.height - 1};
}

double SamBoxIou(const cv::Vec4i& a, const cv::Vec4i& b) {
  const double area_a = double(a[2] - a[0]) * (a[3] - a[1]);
  const double area_b = double(b[2] - b[0]) * (b[3] - b[1]);
  const double w = std::max(0, std::min(a[2], b[2]) - std::max(a[0], b[0]));
  const double h = std::max(0, std::min(a[3], b[3]) - std::max(a[1], b[1]));
  const double inter = w * h;
  const double uni = area_a + area_b - inter;
  return uni > 0 ? inter / uni : 0.0;
}

std::vector<int> BoxNms(const std::vector<cv::Vec4i>& boxes, const std::vector<float>& scores, double threshold) {
  std::vector<int> order(boxes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return scores[a] > scores[b]; });
  std::vector<int> kept;
  for (int i : order) {
    bool keep = true;
    for (int k : kept)
      if (SamBoxIou(boxes[i], boxes[k]) > threshold) {
        keep = false;
        break;
      }
    if (keep) kept.push_back(i);
  }
  return kept;
}

float StabilityScore(const cv::Mat1f& logits, double threshold, double offset) {
  const int inner = cv::countNonZero(logits > threshold + offset);
  const int outer = cv::countNonZero(logits > threshold - offset);
  return outer > 0 ? static_cast<float>(inner) / outer : 0.0f;
}

bool RemoveSmallRegions(cv::Mat1b& mask, int area, bool holes) {
  cv::Mat1b working = holes ? cv::Mat1b(mask == 0) : cv::Mat1b(mask != 0);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(working, labels, stats, centroids, 8);
  std::vector<bool> small(n, false);
  bool any_small = false;
  int largest = -1;
  for (int i = 1; i < n; ++i) {
    const int size = stats.at<int>(i, cv::CC_STAT_AREA);
    if (size < area) small[i] = any_small = true;
    if (largest < 0 || size > stats.at<int>(largest, cv::CC_STAT_AREA)) largest = i;
  }
  if (!any_small) return false;
  // holes: inside = label 0 of the inverted mask (the mask itself) plus the small holes;
  // islands: inside = the labels that are neither background nor small (else the largest).
  std::vector<uchar> inside(n, 0);
  bool kept_any = false;
  for (int i = 0; i < n; ++i) {
    const bool in_fill = i == 0 || small[i];
    inside[i] = holes ? in_fill : !in_fill;
    kept_any |= !holes && inside[i];
  }
  if (!holes && !kept_any && largest > 0) inside[largest] = 1;
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) mask(y, x) = inside[labels.at<int>(y, x)] ? 255 : 0;
  return true;
}

std::vector<cv::Point2d> PointGrid(int n) {
  std::vector<cv::Point2d> points;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) points.emplace_back((i + 0.5) / n, (j + 0.5) / n);
  return points;
}

struct SamOnnxGenerator::Impl {
  SamOnnxOptions options;
  cv::dnn::Net encoder, decoder;
  int embedding_channels = 0, embedding_size = 0;
  bool has_has_mask_input = true, has_orig_im_size = true;  // the decoder's optional inputs

  cv::Mat Encode(const cv::Mat& blob) {
    try {
      encoder.setInput(blob, "image");
      cv::Mat out = encoder.forward("image_embeddings");
      return out.clone();
    } catch (const cv::Exception& e) {
      throw DataError(options.encoder, "encoder needs input 'image' (1x3x" + std::to_string(options.image_size) + "x" +
                                           std::to_string(options.image_size) + ") and output 'image_embeddings': " +
                                           std::string(e.err));
    }
  }

  // Runs the decoder for one prompt point (in the SxS frame): iou (1xK) and low-res logits (1xKx4Ex4E).
  void Decode(const cv::Mat& embedding, cv::Point2f point, int height, int width, cv::Mat& iou, cv::Mat& low_res) {
    const int low = 4 * embedding_size;
    float coords_data[] = {point.x, point.y, 0.0f, 0.0f};
    float labels_data[] = {1.0f, -1.0f};
    const int coords_shape[] = {1, 2, 2};
    const int labels_shape[] = {1, 2};
    const int mask_shape[] = {1, 1, low, low};
    cv::Mat coords(3, coords_shape, CV_32F, coords_data);
    cv::Mat labels(2, labels_shape, CV_32F, labels_data);
    cv::Mat mask_input(4, mask_shape, CV_32F, cv::Scalar(0));
    cv::Mat has_mask(1, 1, CV_32F, cv::Scalar(0));
    cv::Mat size = (cv::Mat_<float>(1, 2) << float(height), float(width));
    try {
      decoder.setInput(embedding, "image_embeddings");
      decoder.setInput(coords, "point_coords");
      decoder.setInput(labels, "point_labels");
      decoder.setInput(mask_input, "mask_input");
      // A decoder through scripts/prepare_onnx_model.py may have these two fixed or unused.
      if (has_has_mask_input) decoder.setInput(has_mask, "has_mask_input");
      if (has_orig_im_size) decoder.setInput(size.reshape(1, 1), "orig_im_size");
      std::vector<cv::Mat> outs;
      decoder.forward(outs, std::vector<cv::String>{"iou_predictions", "low_res_masks"});
      iou = outs[0].clone();
      low_res = outs[1].clone();
    } catch (const cv::Exception& e) {
      throw DataError(options.decoder,
                      "decoder needs inputs image_embeddings, point_coords, point_labels, mask_input "
                      "(has_mask_input, orig_im_size if it has them) and outputs iou_predictions, "
                      "low_res_masks: " +
                          std::string(e.err));
    }
    if (low_res.dims != 4 || low_res.size[0] != 1 || low_res.size[2] != low || low_res.size[3] != low ||
        iou.total() != static_cast<std::size_t>(low_res.size[1]))
      throw DataError(options.decoder, "low_res_masks must be 1xKx" + std::to_string(low) + "x" + std::to_string(low) +
                                           " with iou_predictions 1xK");
  }

  // SAM's mask post-processing: low-res logits -> SxS -> crop the unpadded part -> original size.
  cv::Mat1f Upscale(const cv::Mat& low_res, int k, int height, int width, int new_h, int new_w) const {
    const int low = low_res.size[2];
    cv::Mat1f plane(low, low, const_cast<float*>(low_res.ptr<float>(0, k)));
    cv::Mat1f full, out;
    cv::resize(plane, full, cv::Size(options.image_size, options.image_size), 0, 0, cv::INTER_LINEAR);
    cv::resize(full(cv::Rect(0, 0, new_w, new_h)), out, cv::Size(width, height), 0, 0, cv::INTER_LINEAR);
    return out;
  }
};

SamOnnxGenerator::SamOnnxGenerator(const SamOnnxOptions& options) : impl_(std::make_unique<Impl>()) {
  CheckOptions(options);
  impl_->options = options;
  impl_->encoder = io::ReadOnnxModel(options.encoder, "SAM encoder");
  impl_->decoder = io::ReadOnnxModel(options.decoder, "SAM decoder");
  // The importer's input layer knows the graph inputs it kept (it drops unused ones).
  const cv::Ptr<cv::dnn::Layer> inputs = impl_->decoder.getLayer(0);
  impl_->has_has_mask_input = inputs->outputNameToIndex("has_mask_input") >= 0;
  impl_->has_orig_im_size = inputs->outputNameToIndex("orig_im_size") >= 0;
  // Dry run: shapes must agree before any image is processed.
  const int s = options.image_size;
  const int shape[] = {1, 3, s, s};
  const cv::Mat embedding = impl_->Encode(cv::Mat(4, shape, CV_32F, cv::Scalar(0)));
  if (embedding.dims != 4 || embedding.size[0] != 1 || embedding.size[2] != embedding.size[3])
    throw DataError(options.encoder, "image_embeddings must be 1xCxExE");
  impl_->embedding_channels = embedding.size[1];
  impl_->embedding_size = embedding.size[2];
  cv::Mat iou, low_res;
  impl_->Decode(embedding, {s / 2.0f, s / 2.0f}, s, s, iou, low_res);
}

SamOnnxGenerator::~SamOnnxGenerator() = default;

std::vector<Mask> SamOnnxGenerator::Generate(const cv::Mat& rgb) {
  const SamOnnxOptions& o = impl_->options;
  const int height = rgb.rows, width = rgb.cols, s = o.image_size;
  // ResizeLongestSide: scale the longest side to S, rounding as SAM does.
  const double scale = double(s) / std::max(height, width);
  const int new_h = static_cast<int>(height * scale + 0.5), new_w = static_cast<int>(width * scale + 0.5);
  cv::Mat image = rgb * 255.0;
  if (o.bgr) cv::cvtColor(image, image, cv::COLOR_RGB2BGR);
  cv::Mat resized;
  cv::resize(image, resized, cv::Size(new_w, new_h), 0, 0, scale < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  const cv::Scalar mean(123.675, 116.28, 103.53), stdev(58.395, 57.12, 57.375);
  cv::Mat padded(s, s, CV_32FC3, cv::Scalar(0, 0, 0));
  cv::Mat normalised = resized - mean;
  std::vector<cv::Mat> channels;
  cv::split(normalised, channels);
  for (int c = 0; c < 3; ++c) channels[c] /= stdev[c];
  cv::merge(channels, normalised);
  normalised.copyTo(padded(cv::Rect(0, 0, new_w, new_h)));
  const cv::Mat blob = cv::dnn::blobFromImage(padded);  // 1x3xSxS, channel order kept
  const cv::Mat embedding = impl_->Encode(blob);

  struct Candidate {
    cv::Mat1b pixels;
    cv::Vec4i box;
    float iou, stability;
    int level;
  };
  std::vector<Candidate> candidates;
  for (const cv::Point2d& g : PointGrid(o.points_per_side)) {
    // Grid point in image pixels, then in the resized frame (ResizeLongestSide.apply_coords).
    const cv::Point2f point(static_cast<float>(g.x * width * new_w / width), static_cast<float>(g.y * height * new_h / height));
    cv::Mat iou, low_res;
    impl_->Decode(embedding, point, height, width, iou, low_res);
    const int k_count = low_res.size[1];
    const int first = k_count == 4 ? 1 : 0;  // 4 = single-mask token + 3 multimask outputs
    for (int k = first; k < k_count; ++k) {
      const float predicted = iou.ptr<float>()[k];
      if (o.pred_iou_thresh > 0 && predicted <= o.pred_iou_thresh) continue;
      const cv::Mat1f logits = impl_->Upscale(low_res, k, height, width, new_h, new_w);
      const float stability = StabilityScore(logits, o.mask_threshold, o.stability_score_offset);
      if (o.stability_score_thresh > 0 && stability < o.stability_score_thresh) continue;
      cv::Mat1b pixels = logits > o.mask_threshold;
      candidates.push_back({pixels, SamBox(pixels), predicted, stability, k - first});
    }
  }
  // Box NMS by predicted IoU.
  std::vector<cv::Vec4i> boxes;
  std::vector<float> scores;
  for (const auto& c : candidates) {
    boxes.push_back(c.box);
    scores.push_back(c.iou);
  }
  std::vector<Candidate> kept;
  for (int i : BoxNms(boxes, scores, o.box_nms_thresh)) kept.push_back(candidates[i]);
  // Small islands and holes, then NMS preferring unchanged masks.
  if (o.min_mask_region_area > 0 && !kept.empty()) {
    boxes.clear();
    scores.clear();
    for (auto& c : kept) {
      const bool holes = RemoveSmallRegions(c.pixels, o.min_mask_region_area, true);
      const bool islands = RemoveSmallRegions(c.pixels, o.min_mask_region_area, false);
      c.box = SamBox(c.pixels);
      boxes.push_back(c.box);
      scores.push_back(holes || islands ? 0.0f : 1.0f);
    }
    std::vector<Candidate> cleaned;
    for (int i : BoxNms(boxes, scores, o.box_nms_thresh)) cleaned.push_back(kept[i]);
    kept = std::move(cleaned);
  }
  std::vector<Mask> masks;
  for (const auto& c : kept) {
    Mask mask = MakeMask(c.pixels, c.iou, c.stability, c.level);
    if (mask.area > 0) masks.push_back(std::move(mask));
  }
  return masks;
}

}  // namespace pugs::masks
