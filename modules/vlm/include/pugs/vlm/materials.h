/// \file materials.h
/// \brief What the VLM stage produces: candidate materials with property ranges, the
/// object's pure volume and the provenance of the answer, and the `materials.json`
/// ("pugs.materials/1") file that carries them (fields documented in docs/vlm.md).
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace pugs::vlm {

inline constexpr const char* kMaterialsFormat = "pugs.materials/1";

/// \brief A closed interval [low, high] of one physical property; low <= high.
struct Range {
  double low = 0.0;
  double high = 0.0;
  double Mid() const { return 0.5 * (low + high); }
  bool operator==(const Range&) const = default;
};

/// \brief One candidate material and its property ranges.
struct Material {
  std::string name;                        ///< Lower-case, trimmed.
  Range density_kg_m3;                     ///< Mass density, kg/m^3 (always present).
  std::optional<Range> youngs_modulus_gpa; ///< Young's modulus, GPa.
  std::optional<Range> hardness_shore;     ///< Shore hardness, A scale, D values + 100.
  std::optional<Range> friction;           ///< Kinetic friction coefficient (unitless).
  /// Typical thickness of the parts made of this material, metres (`thickness_m`; the
  /// NeRF2Physics thickness prompt asks centimetres). Used by pugs_volume's thickness baseline.
  std::optional<Range> thickness_m;
};

/// \brief The model's estimate of the object's size (`object_size_m`), metres: the edges of
/// its bounding box as it stands, each optional. Captures use it as the last metric-scale
/// fallback (docs/capture.md).
struct ObjectSize {
  std::optional<Range> height_m;   ///< Vertical extent, from what it stands on to its top.
  std::optional<Range> width_m;    ///< Longest horizontal extent.
  std::optional<Range> depth_m;    ///< Horizontal extent across the width.
  std::optional<Range> largest_m;  ///< Largest of the three (when only that is given).
  bool Empty() const { return !height_m && !width_m && !depth_m && !largest_m; }
  bool operator==(const ObjectSize&) const = default;
};

/// \brief Physical limits of an object size edge, metres: a bead to a house.
inline constexpr Range kObjectSizeBoundsM{1e-3, 20.0};

/// \brief Reads an answer's `object_size_m` value: an object {"height": .., "width": ..,
/// "depth": .., "largest": ..} whose members are metres as a number or [low, high], or strings
/// with a length unit ("16 cm", "0.15-0.17 m"); a bare number or [low, high] is the largest
/// dimension. Unknown members are ignored; null members are absent. Returns an empty size and
/// sets `reason` when nothing usable is there (a value out of kObjectSizeBoundsM, no unit in a
/// string, a wrong type); `warnings` gets what was dropped.
ObjectSize ObjectSizeFromJson(const nlohmann::ordered_json& value, std::string* reason, std::vector<std::string>* warnings);

/// \brief A parsed, validated answer: what a model (or a stored answer, or the table) says.
struct MaterialsAnswer {
  std::string description;
  std::vector<Material> materials;
  std::optional<double> pure_volume_m3;  ///< Summed solid volume in m^3; absent = unknown.
  std::optional<ObjectSize> object_size;  ///< `object_size_m`; absent in older answers.
};

/// \brief Where an answer came from. Never holds the API key.
struct Provenance {
  std::string source;  ///< "model", "response-file" or "table".
  std::string endpoint, model, prompt_version;
  std::string image, image_sha256, view;
  std::string view_selection;       ///< How the view was chosen.
  std::optional<double> temperature;
  std::optional<int> seed;
  std::string raw_answer;
  std::string response_file;        ///< --response: the file read.
  std::string response_provenance;  ///< --response: the file's own "provenance" string.
  bool from_cache = false;          ///< The model answer was read from the cache.
  std::vector<std::string> warnings;
};

/// \brief Everything `materials.json` holds.
struct MaterialsDocument {
  MaterialsAnswer answer;
  Provenance provenance;
};

/// \brief `materials.json` text (pretty-printed JSON, trailing newline).
std::string MaterialsDocumentToJson(const MaterialsDocument& document);

/// \brief Reads a `materials.json` written by MaterialsDocumentToJson. Throws DataError naming
/// the file for invalid JSON, another format, no or more than kMaxMaterials (8) materials, a
/// range that is not [low, high] with low <= high (densities and thicknesses > 0), or a pure
/// volume that is not positive.
MaterialsDocument ReadMaterialsDocument(const std::filesystem::path& path);

struct ParseOptions;

/// \brief The candidate materials every stage reads (pugs_clip, pugs_propagate, pugs_volume,
/// pugs_capture): a `materials.json` (a JSON object with a "format" member, read by
/// ReadMaterialsDocument), or a bare answer such as a sample's `reference_answer.json` or a
/// model's reply, parsed and checked as `pugs_vlm --response` does (ParseMaterialsAnswer).
/// Throws DataError naming the file.
MaterialsAnswer ReadMaterialsAnswer(const std::filesystem::path& path, const ParseOptions& options);
MaterialsAnswer ReadMaterialsAnswer(const std::filesystem::path& path);

}  // namespace pugs::vlm
