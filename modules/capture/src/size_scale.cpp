#include "pugs/capture/size_scale.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/vlm/materials.h"

namespace pugs::capture {

SizeScale ScaleFromObjectSize(const std::optional<vlm::ObjectSize>& size, const MeasuredExtent& measured,
                              const std::string& what, const SizeScaleOptions& options) {
  CheckOptions(options);
  if (!size || size->Empty())
    throw DataError(what, "the answer gives no object size (object_size_m), so it cannot give the metric scale: ask "
                          "the model with a prompt that asks for it (pugs_vlm --prompt materials_full_v2), or give "
                          "--marker-length or --object-height");
  SizeScale out;
  auto add = [&](const char* edge, const std::optional<vlm::Range>& answer, double extent) {
    if (!answer) return;
    if (!(extent > 0.0) || !std::isfinite(extent))
      throw DataError(what, std::string("the visual hull has no ") + edge + " to compare the answer's with");
    SizeScaleTerm t;
    t.edge = edge;
    t.answer_m = *answer;
    t.measured = extent;
    const double mid = answer->Mid();
    t.metres_per_unit = mid / extent;
    t.uncertainty = std::max(options.min_uncertainty, 0.5 * (answer->high - answer->low) / mid);
    out.terms.push_back(t);
  };
  add("height", size->height_m, measured.height);
  add("width", size->width_m, measured.width);
  add("depth", size->depth_m, measured.depth);
  add("largest", size->largest_m, measured.Largest());
  double weight_sum = 0.0, log_sum = 0.0;
  for (const SizeScaleTerm& t : out.terms) {
    const double w = 1.0 / (t.uncertainty * t.uncertainty);
    weight_sum += w;
    log_sum += w * std::log(t.metres_per_unit);
  }
  const double log_scale = log_sum / weight_sum;
  double spread = 0.0;
  for (const SizeScaleTerm& t : out.terms) {
    const double d = std::log(t.metres_per_unit) - log_scale;
    spread += d * d / (t.uncertainty * t.uncertainty);
  }
  spread = out.terms.size() > 1 ? std::sqrt(spread / weight_sum) : 0.0;
  out.metres_per_unit = std::exp(log_scale);
  // The edges' errors are taken as fully correlated (a model that misjudges what the object is
  // misjudges all of its size): more edges do not shrink the uncertainty below their mean.
  out.relative_uncertainty = std::max(std::sqrt(static_cast<double>(out.terms.size()) / weight_sum), spread);
  std::string detail = "language model's size estimate:";
  for (const SizeScaleTerm& t : out.terms) {
    char buffer[160];
    std::snprintf(buffer, sizeof buffer, " %s %.3g-%.3g m (hull %.4g units)", t.edge.c_str(), t.answer_m.low,
                  t.answer_m.high, t.measured);
    detail += buffer;
  }
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "; about %.0f %% uncertain", 100 * out.relative_uncertainty);
  out.detail = detail + buffer;
  return out;
}

std::optional<vlm::ObjectSize> ReadAnswerObjectSize(const std::filesystem::path& path) {
  return vlm::ReadMaterialsAnswer(path).object_size;
}

}  // namespace pugs::capture
