#include "pugs/filters/material_fields.h"

#include <cmath>
#include <optional>

#include "pugs/core/error.h"

namespace pugs::filters {
namespace {

bool RangeOk(const vlm::Range& r) { return std::isfinite(r.low) && std::isfinite(r.high) && r.low <= r.high; }

// P . M over the candidates that have the property, renormalised; written into out[2].
void OptionalRange(const std::vector<double>& p, const std::vector<vlm::Material>& materials,
                   std::optional<vlm::Range> vlm::Material::*field, std::size_t best, float out[2]) {
  out[0] = out[1] = 0.f;
  if (!(materials[best].*field)) return;
  double mass = 0, low = 0, high = 0;
  for (std::size_t i = 0; i < materials.size(); ++i) {
    const auto& range = materials[i].*field;
    if (!range) continue;
    mass += p[i];
    low += p[i] * range->low;
    high += p[i] * range->high;
  }
  if (mass <= 0) return;
  out[0] = static_cast<float>(low / mass);
  out[1] = static_cast<float>(high / mass);
}

}  // namespace

void CheckMaterialCandidates(const std::vector<vlm::Material>& materials, const std::string& path) {
  if (materials.empty()) throw DataError(path, "no candidate materials (the material list is empty)");
  if (materials.size() > static_cast<std::size_t>(kMaxMaterials))
    throw DataError(path, std::to_string(materials.size()) + " candidate materials; a Gaussian holds at most " +
                              std::to_string(kMaxMaterials));
  for (const auto& m : materials) {
    bool ok = RangeOk(m.density_kg_m3);
    for (const auto* r : {&m.youngs_modulus_gpa, &m.hardness_shore, &m.friction})
      if (*r && !RangeOk(**r)) ok = false;
    if (!ok) throw DataError(path, "material \"" + m.name + "\": a range is not finite with low <= high");
  }
}

void ClearMaterialFields(GaussianPoint& point) {
  point.material = kNoMaterial;
  for (float& v : point.mat_prob) v = 0.f;
  for (float* r : {point.density, point.young, point.hardness, point.friction}) r[0] = r[1] = 0.f;
}

bool HasMaterialProbabilities(const GaussianPoint& point, int k) {
  double sum = 0;
  for (int i = 0; i < k && i < kMaxMaterials; ++i) {
    const float v = point.mat_prob[i];
    if (!std::isfinite(v) || v < 0.f) return false;
    sum += v;
  }
  return sum > 0;
}

bool MaterialIsTied(const GaussianPoint& point) {
  if (point.material >= static_cast<std::uint32_t>(kMaxMaterials)) return false;
  const float best = point.mat_prob[point.material];
  for (int i = 0; i < kMaxMaterials; ++i)
    if (i != static_cast<int>(point.material) && point.mat_prob[i] > 0.f && point.mat_prob[i] >= best - 1e-6f)
      return true;
  return false;
}

bool SetMaterialProbabilities(GaussianPoint& point, const std::vector<double>& probabilities,
                              const std::vector<vlm::Material>& materials) {
  const std::size_t k = materials.size();
  double sum = 0;
  bool ok = probabilities.size() == k && k >= 1 && k <= static_cast<std::size_t>(kMaxMaterials);
  for (std::size_t i = 0; ok && i < k; ++i) {
    if (!std::isfinite(probabilities[i]) || probabilities[i] < 0) ok = false;
    sum += probabilities[i];
  }
  if (!ok || !(sum > 0) || !std::isfinite(sum)) {
    ClearMaterialFields(point);
    return false;
  }
  std::vector<double> p(k);
  std::size_t best = 0;
  for (std::size_t i = 0; i < k; ++i) {
    p[i] = probabilities[i] / sum;
    if (p[i] > p[best]) best = i;
  }
  for (int i = 0; i < kMaxMaterials; ++i) point.mat_prob[i] = i < static_cast<int>(k) ? static_cast<float>(p[i]) : 0.f;
  point.material = static_cast<std::uint32_t>(best);
  double low = 0, high = 0;
  for (std::size_t i = 0; i < k; ++i) {
    low += p[i] * materials[i].density_kg_m3.low;
    high += p[i] * materials[i].density_kg_m3.high;
  }
  point.density[0] = static_cast<float>(low);
  point.density[1] = static_cast<float>(high);
  OptionalRange(p, materials, &vlm::Material::youngs_modulus_gpa, best, point.young);
  OptionalRange(p, materials, &vlm::Material::hardness_shore, best, point.hardness);
  OptionalRange(p, materials, &vlm::Material::friction, best, point.friction);
  return true;
}

}  // namespace pugs::filters
