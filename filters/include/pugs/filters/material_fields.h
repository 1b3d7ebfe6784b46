/// \file material_fields.h
/// \brief Writing material probabilities into a GaussianPoint and deriving its fields: the
/// one place that defines `material` and the property ranges (shared by propagation and the
/// clip stage).
#pragma once

#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"
#include "pugs/vlm/materials.h"

namespace pugs::filters {

/// \brief Refuses (DataError naming `path`) a material list that is empty or longer than
/// kMaxMaterials, or has a range that is not finite with low <= high.
void CheckMaterialCandidates(const std::vector<vlm::Material>& materials, const std::string& path);

/// \brief Sets mat_prob[0..K) from `probabilities` (normalised to sum 1; entries K..7 = 0),
/// material = argmax index (lowest index on ties), and the ranges: density = [P . low, P . high];
/// Young's modulus, hardness, friction = the same over the candidates that have the property,
/// renormalised by their probability mass, written only when the most probable material has
/// the property (else 0 = unknown). Probabilities that are all zero, negative or not finite
/// clear the point (ClearMaterialFields) and return false.
bool SetMaterialProbabilities(GaussianPoint& point, const std::vector<double>& probabilities,
                              const std::vector<vlm::Material>& materials);

/// \brief material = kNoMaterial, mat_prob and every range 0.
void ClearMaterialFields(GaussianPoint& point);

/// \brief True when mat_prob[0..k) are finite, >= 0 and sum to > 0.
bool HasMaterialProbabilities(const GaussianPoint& point, int k);

/// \brief True when the point has a material but another candidate is as probable (within
/// 1e-6): `material` is then only the lowest tied index, not a decision. Uniform source
/// probabilities (no CLIP model) make every target tied.
bool MaterialIsTied(const GaussianPoint& point);

}  // namespace pugs::filters
