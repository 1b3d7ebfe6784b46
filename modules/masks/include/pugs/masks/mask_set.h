/// \file mask_set.h
/// \brief Per-image sets of binary masks, as `pugs_masks` writes them and the region stage
/// reads them (layout: docs/formats.md, "Masks").
///
/// On disk:
/// - `<dir>/masks.json`: `{"format": "pugs.masks/1", "provider": ..., "options": {...},
///   "images": [{"image": <file name>, "dir": <image stem>, "masks": N}, ...]}`, written last;
/// - `<dir>/<stem>/index.json`: `{"format": "pugs.mask_set/1", "image", "width", "height",
///   "masks": [{"file": "000.png", "area", "bbox": [x, y, w, h], "predicted_iou",
///   "stability_score", "level"}]}`;
/// - `<dir>/<stem>/NNN.png`: 8-bit grey, 255 inside, 0 outside, width x height.
///
/// \code
///   std::vector<pugs::masks::MaskSet> sets = pugs::masks::ReadMaskSets("out/masks");
///   for (const auto& set : sets)
///     for (const auto& mask : set.masks) use(mask.pixels, mask.area);
/// \endcode
#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace pugs::masks {

/// \brief One binary mask of an image.
struct Mask {
  cv::Mat1b pixels;             ///< width x height, 255 inside, 0 outside.
  int area = 0;                 ///< Number of inside pixels.
  cv::Rect bbox;                ///< Tight box of the inside pixels (x, y, w, h); empty if area 0.
  float predicted_iou = 1.0f;   ///< Model's IoU prediction (onnx, import); 1 where there is none.
  float stability_score = 1.0f; ///< IoU of the masks thresholded at +-offset (onnx, import); 1 where none.
  int level = 0;                ///< Granularity: SAM multimask index or classic scale (0 = coarsest).
};

/// \brief All masks of one image.
struct MaskSet {
  std::string image;  ///< Image file name, as the scene's view names it.
  int width = 0;
  int height = 0;
  std::vector<Mask> masks;
};

/// \brief Makes a mask from pixels (any non-zero value is inside): binarises to 0/255 and fills
/// area and bbox.
Mask MakeMask(const cv::Mat& pixels, float predicted_iou = 1.0f, float stability_score = 1.0f, int level = 0);

/// \brief The folder name of an image's masks: its file name's stem ("a/b/view_01.png" ->
/// "view_01").
std::string MaskSetDirName(const std::string& image);

/// \brief `value` as an integer in [lo, hi]; nothing when it is not an integer or is out of
/// range. The mask readers take sizes, areas, boxes and runs through it, so that a number past
/// the target type is refused rather than wrapped (2^32 + 768 read as an int is 768).
std::optional<long long> IntegerInRange(const nlohmann::json& value, long long lo, long long hi);

/// \brief Reads and validates a mask folder written by WriteMaskSets: formats, names, every
/// PNG's size, depth and binary values, and each mask's area and bbox against its pixels.
/// Throws DataError naming the offending file.
std::vector<MaskSet> ReadMaskSets(const std::filesystem::path& dir);

/// \brief The same, one set at a time: each set is validated, then handed to `take`, so that a
/// reader keeping less than the full-size masks (the region stage crops them) never holds them
/// all. Sets come in masks.json's order; an error after some sets were taken still throws.
void ReadMaskSets(const std::filesystem::path& dir, const std::function<void(MaskSet&&)>& take);

/// \brief Writes `sets` to `dir` as a whole (core's WriteFolderAtomically): a staging sibling that
/// replaces `dir` (if any) only when complete, so a failure leaves the previous `dir` or none;
/// files other tools put in `dir` are carried over. A non-empty `dir` without masks.json is
/// refused (DataError).
/// `provenance` must be an object with "provider" (string) and "options" (object); its keys are
/// copied into masks.json. Throws std::invalid_argument for inconsistent sets (mask size, area or
/// bbox not matching the pixels, duplicate image stems) and DataError when writing fails.
void WriteMaskSets(const std::filesystem::path& dir, const std::vector<MaskSet>& sets,
                   const nlohmann::json& provenance);

/// \brief The same for `count` sets made one at a time by `make(0)`, ..., `make(count - 1)` while
/// the staging folder is written, so that only one image's masks are in memory (pugs_masks on
/// hundreds of large images). A set that fails the checks above, or an exception from `make`,
/// discards the staging folder: the previous `dir` (or none) stays.
void WriteMaskSets(const std::filesystem::path& dir, std::size_t count,
                   const std::function<MaskSet(std::size_t)>& make, const nlohmann::json& provenance);

}  // namespace pugs::masks
