/// \file size_scale.h
/// \brief Metric scale from the language model's size estimate (the last fallback after an
/// ArUco marker and a known dimension): the answer's `object_size_m` (vlm/materials.h) against
/// the visual hull's extent in the reconstruction's units, in the table's frame.
///
/// The rule: every edge the answer gives (height, width, depth, largest) is one estimate
/// r = answer midpoint / measured extent of metres per unit. Each has a relative uncertainty
/// u = max(half-width / midpoint of the answer's range, `min_uncertainty`) (a single number from
/// a model that saw one photo is not better than 10 % by default). The scale is the weighted
/// geometric mean of the r (weights 1/u^2); its relative uncertainty is the larger of the
/// edges' root-mean-square u, sqrt(n / sum(1/u^2)) (their errors are taken as fully correlated:
/// a model that misjudges what the object is misjudges all of its size, so more edges do not
/// make it smaller), and the weighted spread of log r between the edges (the answer disagreeing
/// with itself, or the hull's shape differing from the model's idea).
#pragma once

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "pugs/core/options.h"
#include "pugs/vlm/materials.h"

namespace pugs::capture {

/// \brief The object's extent in the reconstruction's units (table frame, z up).
struct MeasuredExtent {
  double height = 0.0;  ///< Top of the visual hull above the table.
  double width = 0.0;   ///< Longest horizontal extent (major principal axis of the footprint).
  double depth = 0.0;   ///< Horizontal extent across it (minor axis).
  double Largest() const { return std::max(height, std::max(width, depth)); }
};

struct SizeScaleOptions {
  double min_uncertainty = 0.1;  ///< Floor of each edge's relative uncertainty.
  bool Check() const {
    PUGS_CHECK_OPTION_GT(min_uncertainty, 0.0);
    PUGS_CHECK_OPTION_LT(min_uncertainty, 1.0);
    return true;
  }
};

struct SizeScaleTerm {
  std::string edge;             ///< "height", "width", "depth" or "largest".
  vlm::Range answer_m;          ///< The answer's range.
  double measured = 0.0;        ///< Model units.
  double metres_per_unit = 0.0; ///< answer midpoint / measured.
  double uncertainty = 0.0;     ///< Relative, after the floor.
};

struct SizeScale {
  double metres_per_unit = 0.0;
  double relative_uncertainty = 0.0;
  std::vector<SizeScaleTerm> terms;
  std::string detail;  ///< One line, for capture.json and the report.
};

/// \brief Applies the rule above. Throws DataError naming `what` when the answer has no object
/// size or a measured extent it needs is not positive.
SizeScale ScaleFromObjectSize(const std::optional<vlm::ObjectSize>& size, const MeasuredExtent& measured,
                              const std::string& what, const SizeScaleOptions& options = {});

/// \brief Reads an answer for its size: a `materials.json` (pugs_vlm's output, pugs.materials/1)
/// or a model's raw answer (parsed by vlm::ParseMaterialsAnswer). Throws DataError naming the
/// file when it cannot be read or parsed.
std::optional<vlm::ObjectSize> ReadAnswerObjectSize(const std::filesystem::path& path);

}  // namespace pugs::capture
