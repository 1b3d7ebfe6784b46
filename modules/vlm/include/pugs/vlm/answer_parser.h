/// \file answer_parser.h
/// \brief Turns what a model answers into a validated MaterialsAnswer. Accepts JSON inside
/// code fences or surrounded by prose, numbers or strings, ranges written `a-b`, `a – b`,
/// `a to b`, with or without units (converted: g/cm^3, MPa, Shore D, cm^3, L, ...), thousands
/// separators, and the legacy NeRF2Physics list `(material: low-high unit);...`. Rejections
/// come with a one-line reason.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pugs/vlm/materials.h"

namespace pugs::vlm {

/// \brief The quantities the parser knows, each with its units and physical bounds.
enum class Quantity { kDensity, kYoungsModulus, kHardness, kFriction, kPureVolume, kThickness };

/// \brief Short name used in messages ("density", "pure volume", ...).
const char* QuantityName(Quantity quantity);

/// \brief Plausible physical limits; values outside are rejected. Defaults: the lightest
/// foams and aerogels to osmium; rubber gels to diamond; Shore A 0 to Shore D 100 (= 200);
/// friction above 0 up to sticky rubber; a pure volume from a small bead to 10 m^3 (more
/// solid material than any household object holds); a thickness from 10 micrometres (foil) to
/// 2 m.
struct PhysicalBounds {
  Range density_kg_m3{1.0, 25000.0};
  Range youngs_modulus_gpa{1e-6, 1300.0};
  Range hardness_shore{0.0, 200.0};
  Range friction{1e-3, 3.0};
  Range pure_volume_m3{1e-8, 10.0};
  Range thickness_m{1e-5, 2.0};
  const Range& For(Quantity quantity) const;
};

struct ParseOptions {
  PhysicalBounds bounds;
  std::size_t max_answer_bytes = 1 << 20;  ///< Longer answers are rejected unread.
  std::size_t max_materials = 8;           ///< Extra materials are dropped (pugs::kMaxMaterials).
  bool require_pure_volume = false;        ///< Reject answers that give no pure volume.
};

/// \brief One value or range of one quantity, converted to the canonical unit.
struct QuantityResult {
  std::optional<Range> range;         ///< Empty when rejected.
  std::string reason;                 ///< Why it was rejected.
  std::vector<std::string> warnings;  ///< Accepted, but with something to note.
};

/// \brief Parses "600-800 kg/m^3", "2.7 g/cm³", "1,200 – 1,500", "0.3 to 0.5", "60 Shore D",
/// "about 0.02 m^3", "1.5e-3" ... into a range of `quantity` in its canonical unit
/// (kg/m^3, GPa, Shore A+D scale, unitless, m^3, m) and checks it against `bounds`. A
/// thickness without a unit is taken as centimetres (the unit the NeRF2Physics thickness
/// prompt asks for), with a warning; in JSON, a unit in the key (`thickness_m`,
/// `"thickness (mm)"`) decides.
QuantityResult ParseQuantity(std::string_view text, Quantity quantity,
                             const PhysicalBounds& bounds = {});

struct ParseResult {
  bool ok = false;
  std::string reason;  ///< One line, set when !ok.
  MaterialsAnswer answer;
  std::vector<std::string> warnings;
  std::string embedded_provenance;  ///< The answer's own "provenance" string, if any.
  bool legacy_list = false;         ///< Parsed as a `(material: low-high unit);...` list.
};

/// \brief Parses and validates a whole answer (JSON or legacy list).
ParseResult ParseMaterialsAnswer(std::string_view text, const ParseOptions& options = {});

}  // namespace pugs::vlm
