/// \file clip_stage.h
/// \brief The `pugs_clip` stage: material probabilities of source points from CLIP patch
/// features (reference-pipeline.md sections 1.7-1.8), from ground-truth part labels (a test
/// mode through the same pairs and the same writer), or uniform when no model is configured.
///
/// Pairs: for each source point and each view that visibility.json lists for it, the point
/// is projected (pinhole, pixel centres at +0.5); the pair is used when the point is in front
/// of the camera and the p x p patch around pixel (floor(u), floor(v)) lies fully inside the
/// image (and, with max_views_per_point, is among the evenly spaced ones kept). CLIP mode: the patch (RGB,
/// white where alpha = 0) is encoded; a point's feature is the mean over its used pairs, L2-normalised; P =
/// softmax(cos(feature, text_k) / T). Part-label mode: the label of gt/part/<image stem>.png at the projected
/// pixel (0 = background: the pair is skipped), through ground_truth.json's part -> material, to the
/// candidate of that name (case-insensitive); P = mean of the one-hot vectors. Points left
/// with no used pair get the mean P of the points that have one (the object-level average;
/// uniform if no point has one) and are counted.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "pugs/clip/encoders.h"
#include "pugs/core/gaussian_point.h"
#include "pugs/filters/source_visibility.h"
#include "pugs/io/scene.h"
#include "pugs/vlm/materials.h"

namespace pugs::clip {

inline constexpr const char* kClipReportFormat = "pugs.clip/1";

enum class ClipMode { kOnnx, kUniformFallback, kPartLabels };
/// \brief "onnx", "uniform-fallback", "part-labels".
const char* ClipModeName(ClipMode mode);

struct ClipStageOptions {
  int patch = 56;             ///< Patch side in pixels (reference 56).
  double temperature = 0.1;   ///< Softmax temperature T (reference 0.1).
  ImageEncoderOptions image;  ///< image.model empty = no CLIP model.
  /// Text side: a text encoder (text.model + text.vocab) or precomputed features.
  TextEncoderOptions text;
  std::string text_features;  ///< JSON file of precomputed text features.
  bool part_labels = false;   ///< Use the scene's ground-truth part labels instead of CLIP.
  /// At most this many usable views per point, evenly spaced in visibility.json's order
  /// (0 = every view, as the reference). The image encoder's cost is one forward per pair.
  int max_views_per_point = 0;
  bool Check() const;
  /// \brief The mode these options select (part labels, else onnx with a model, else uniform).
  ClipMode Mode() const;
};

/// \brief Counts of (point, view) pairs, over all points.
struct PairCounts {
  std::size_t listed = 0;           ///< Pairs visibility.json lists.
  std::size_t used = 0;             ///< Pairs that contributed.
  std::size_t behind_camera = 0;    ///< Point not in front of the camera.
  std::size_t patch_outside = 0;    ///< Patch not fully inside the image.
  std::size_t background_label = 0; ///< Part-label mode: label 0 at the pixel.
  std::size_t not_a_candidate = 0;  ///< Part-label mode: the part's material is no candidate.
  std::size_t over_cap = 0;         ///< Usable pairs left out by max_views_per_point.
};

struct ClipStageResult {
  ClipMode mode = ClipMode::kUniformFallback;
  std::vector<std::string> candidates;            ///< Candidate names, materials.json order.
  std::vector<std::vector<float>> probabilities;  ///< Per point, one value per candidate.
  std::vector<int> used_views;                    ///< Per point: pairs used.
  std::vector<int> listed_views;                  ///< Per point: views visibility.json lists.
  std::vector<std::size_t> no_view_points;        ///< Points with no used pair.
  std::string no_view_fallback;                   ///< "object-average" or "uniform".
  PairCounts pairs;
  std::vector<std::string> not_candidate_materials;  ///< Part-label mode: unmatched names.
  int feature_dim = 0;
  cv::Mat text_features;  ///< ONNX mode: the candidates' text features as encoded or read (candidate order).
  int batch_used = 0;
  std::size_t batches = 0;                        ///< Image-encoder forwards (calls of Encode).
  double encode_ms = 0.0;                         ///< Time in the image encoder.
  std::vector<std::string> warnings;
};

/// \brief Everything the stage reads, already loaded (the app loads and names the files).
struct ClipStageInputs {
  const GaussianCloud* sources = nullptr;
  const filters::SourceVisibility* visibility = nullptr;
  const io::Scene* scene = nullptr;
  const vlm::MaterialsAnswer* materials = nullptr;
  std::string materials_path;  ///< For messages.
};

/// \brief Checks that the inputs fit together (point count, views known to the scene,
/// 1-8 candidates); throws DataError naming the file at fault.
void CheckClipInputs(const ClipStageInputs& inputs, const std::string& visibility_path);

/// \brief Text features for the candidates (unit rows, candidate order) from the text
/// encoder or the text-features file; throws DataError for a candidate missing from the file.
/// With `raw`, also the rows before normalisation (what the encoder or the file gave).
cv::Mat CandidateTextFeatures(const std::vector<std::string>& candidates, const ClipStageOptions& options,
                              cv::Mat* raw = nullptr);

/// \brief `cap` of the indices 0..count-1, evenly spaced: the middle of each of `cap` equal
/// runs ((2j + 1) count / 2cap); all of them when cap >= count. How max_views_per_point picks.
std::vector<std::size_t> EvenlySpacedSubset(std::size_t count, std::size_t cap);

/// \brief Runs the stage. Throws DataError for unreadable images or labels, OptionError for
/// an inconsistent option set.
ClipStageResult RunClipStage(const ClipStageInputs& inputs, const ClipStageOptions& options);

/// \brief The sources with the result applied: mat_prob[k], material = argmax, and
/// density/young/hardness/friction = [sum_k P_k low_k, sum_k P_k high_k] when every candidate
/// gives that property, else 0.
GaussianCloud ApplyClipResult(const GaussianCloud& sources, const ClipStageResult& result,
                              const vlm::MaterialsAnswer& materials);

/// \brief Files named in clip.json, with their SHA-256.
struct ClipReportFiles {
  std::string sources, visibility, scene, materials, ground_truth;
  std::string image_encoder, text_encoder, vocab, token_embedding, text_features;
};

/// \brief clip.json text (format pugs.clip/1, documented in docs/formats.md).
std::string ClipReportJson(const ClipStageResult& result, const ClipStageOptions& options,
                           const ClipReportFiles& files);

}  // namespace pugs::clip
