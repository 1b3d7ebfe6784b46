/// \file sam_import.h
/// \brief Reads the outputs of SAM's automatic mask generator (`scripts/amg.py` of
/// segment-anything) exactly as users produce them:
/// - the folder form: `<root>/<image stem>/` with `0.png`, `1.png`, ... (the mask times 255)
///   and `metadata.csv` (header `id,area,bbox_x0,bbox_y0,bbox_w,bbox_h,point_input_x,
///   point_input_y,predicted_iou,stability_score,crop_box_x0,crop_box_y0,crop_box_w,crop_box_h`);
/// - the COCO-RLE form (`--convert-to-rle`): `<root>/<image stem>.json`, a list of annotations
///   with `segmentation` = `{"size": [h, w], "counts": ...}` (pycocotools' compressed string, or
///   the uncompressed list of run lengths), `area`, `bbox`, `predicted_iou`,
///   `stability_score`, `point_coords`, `crop_box`.
/// Masks are taken pixel for pixel; SAM's area is checked against the pixels, and SAM's bbox
/// (whose width and height are max - min, one less than the tight box) is checked and then
/// replaced by the tight box of our format.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "pugs/masks/mask_set.h"

namespace pugs::masks {

/// \brief A COCO run-length encoding: `counts` alternate runs of 0 and 1 (starting with 0) over
/// the pixels in column-major order (down each column, columns left to right).
struct Rle {
  int height = 0;
  int width = 0;
  std::vector<std::uint32_t> counts;
};

/// \brief Decodes pycocotools' compressed counts string (6-bit characters from '0', 5 data
/// bits and a continuation bit each, sign-extended, counts after the second stored as
/// differences to the one two places before). Throws std::invalid_argument when malformed.
std::vector<std::uint32_t> DecodeRleString(const std::string& counts);
/// \brief The compressed counts string of `counts` (the inverse of DecodeRleString).
std::string EncodeRleString(const std::vector<std::uint32_t>& counts);
/// \brief The RLE of a mask (any non-zero pixel is inside).
Rle EncodeRle(const cv::Mat1b& mask);
/// \brief The mask (255 / 0) of an RLE; throws std::invalid_argument if the runs do not add up
/// to height x width.
cv::Mat1b DecodeRle(const Rle& rle);

/// \brief Reads the SAM output for one image (`image` = its file name) of size width x height
/// under `root`, in whichever form is there (folder with metadata.csv, or `<stem>.json`).
/// Throws DataError naming the file: missing output, wrong mask size, area or bbox not
/// matching the pixels, malformed CSV/JSON/RLE, no masks at all.
MaskSet ImportSamMasks(const std::filesystem::path& root, const std::string& image, int width, int height);

}  // namespace pugs::masks
