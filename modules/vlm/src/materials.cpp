#include "pugs/vlm/materials.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/vlm/answer_parser.h"

namespace pugs::vlm {
namespace {

using nlohmann::ordered_json;

ordered_json RangeJson(const Range& range) { return ordered_json::array({range.low, range.high}); }

template <typename T>
ordered_json OptionalJson(const std::optional<T>& value) {
  return value ? ordered_json(*value) : ordered_json(nullptr);
}

// A property range as the file writes it: [low, high], finite, low <= high; a density (and a
// thickness, a size) must also be positive.
Range RangeFromJson(const ordered_json& value, const std::string& what, bool positive = false) {
  if (!value.is_array() || value.size() != 2 || !value[0].is_number() || !value[1].is_number())
    throw std::runtime_error(what + " must be [low, high]");
  const Range range{value[0].get<double>(), value[1].get<double>()};
  if (!std::isfinite(range.low) || !std::isfinite(range.high) || !(range.low <= range.high))
    throw std::runtime_error(what + " must satisfy low <= high (both finite)");
  if (positive && !(range.low > 0.0)) throw std::runtime_error(what + " must satisfy 0 < low <= high");
  return range;
}

// Pretty-printed like dump(2), except that arrays of numbers stay on one line ([600, 800]).
void WriteCompact(const ordered_json& value, int indent, std::string* out) {
  constexpr auto kReplace = ordered_json::error_handler_t::replace;
  const std::string pad(indent + 2, ' ');
  if (value.is_object() && !value.empty()) {
    *out += "{\n";
    std::size_t i = 0;
    for (auto it = value.begin(); it != value.end(); ++it, ++i) {
      *out += pad + ordered_json(it.key()).dump(-1, ' ', false, kReplace) + ": ";
      WriteCompact(it.value(), indent + 2, out);
      *out += (i + 1 < value.size() ? ",\n" : "\n");
    }
    *out += std::string(indent, ' ') + "}";
  } else if (value.is_array() && !value.empty() &&
             std::any_of(value.begin(), value.end(), [](const ordered_json& v) { return v.is_structured() || v.is_string(); })) {
    *out += "[\n";
    for (std::size_t i = 0; i < value.size(); ++i) {
      *out += pad;
      WriteCompact(value[i], indent + 2, out);
      *out += (i + 1 < value.size() ? ",\n" : "\n");
    }
    *out += std::string(indent, ' ') + "]";
  } else if (value.is_array()) {
    *out += "[";
    for (std::size_t i = 0; i < value.size(); ++i) *out += (i ? ", " : "") + value[i].dump(-1, ' ', false, kReplace);
    *out += "]";
  } else {
    *out += value.dump(-1, ' ', false, kReplace);
  }
}

// One edge of an object size: a number or [low, high] in `unit` (metres unless the key said
// otherwise), or a string with a unit of length.
std::optional<Range> SizeEdge(const ordered_json& value, const std::string& name, const std::string& unit,
                              std::string* reason) {
  const double factor = unit == "mm" ? 1e-3 : unit == "cm" ? 1e-2 : 1.0;
  auto checked = [&](Range r) -> std::optional<Range> {
    if (r.low > r.high) std::swap(r.low, r.high);
    if (!(r.low >= kObjectSizeBoundsM.low && r.high <= kObjectSizeBoundsM.high)) {
      *reason = "object size " + name + " " + std::to_string(r.low) + "-" + std::to_string(r.high) +
                " m is outside 0.001-20 m";
      return std::nullopt;
    }
    return r;
  };
  if (value.is_number()) return checked({factor * value.get<double>(), factor * value.get<double>()});
  if (value.is_array() && value.size() == 2 && value[0].is_number() && value[1].is_number())
    return checked({factor * value[0].get<double>(), factor * value[1].get<double>()});
  if (value.is_string()) {
    PhysicalBounds bounds;
    bounds.thickness_m = Range{-1e300, 1e300};  // checked below, with the size's own bounds
    const std::string text = value.get<std::string>() + (unit.empty() ? "" : " " + unit);
    const QuantityResult length = ParseQuantity(text, Quantity::kThickness, bounds);
    if (!length.range) {
      *reason = "object size " + name + ": " + length.reason;
      return std::nullopt;
    }
    for (const std::string& w : length.warnings)
      if (w.find("no unit") != std::string::npos) {  // a size string must say its unit
        *reason = "object size " + name + " \"" + value.get<std::string>().substr(0, 40) + "\" has no unit of length";
        return std::nullopt;
      }
    return checked(*length.range);
  }
  *reason = "object size " + name + " is a " + std::string(value.type_name()) + ", not metres or [low, high]";
  return std::nullopt;
}

}  // namespace

ObjectSize ObjectSizeFromJson(const nlohmann::ordered_json& value, std::string* reason, std::vector<std::string>* warnings) {
  ObjectSize size;
  reason->clear();
  if (value.is_null()) {
    *reason = "object_size_m is null";
    return size;
  }
  if (!value.is_object()) {  // one value: the largest dimension, metres
    size.largest_m = SizeEdge(value, "largest", "", reason);
    return size;
  }
  for (auto it = value.begin(); it != value.end(); ++it) {
    // "height", "height_m", "Height (cm)" -> stem "height", unit "m" / "cm".
    std::string key;
    for (char c : it.key())
      if (std::isalpha(static_cast<unsigned char>(c))) key.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
    std::string unit;
    for (const char* stem : {"height", "width", "length", "depth", "largest"})
      if (key.starts_with(stem)) {
        const std::string rest = key.substr(std::strlen(stem));
        if (rest == "m" || rest == "cm" || rest == "mm") unit = rest;
        if (rest.empty() || !unit.empty()) key = stem;
      }
    std::optional<Range>* slot = key == "height"                     ? &size.height_m
                                 : key == "width" || key == "length" ? &size.width_m
                                 : key == "depth"                    ? &size.depth_m
                                 : key == "largest"                  ? &size.largest_m
                                                                     : nullptr;
    if (!slot || it.value().is_null()) continue;
    std::string edge_reason;
    *slot = SizeEdge(it.value(), key, unit, &edge_reason);
    if (!*slot) warnings->push_back(edge_reason + "; ignored");
  }
  if (size.Empty()) *reason = "object_size_m has no usable height, width, depth or largest";
  return size;
}

std::string MaterialsDocumentToJson(const MaterialsDocument& document) {
  const MaterialsAnswer& answer = document.answer;
  const Provenance& provenance = document.provenance;
  ordered_json root;
  root["format"] = kMaterialsFormat;
  root["description"] = answer.description;
  ordered_json materials = ordered_json::array();
  for (const Material& material : answer.materials) {
    ordered_json entry;
    entry["name"] = material.name;
    entry["density_kg_m3"] = RangeJson(material.density_kg_m3);
    if (material.youngs_modulus_gpa) entry["youngs_modulus_gpa"] = RangeJson(*material.youngs_modulus_gpa);
    if (material.hardness_shore) entry["hardness_shore"] = RangeJson(*material.hardness_shore);
    if (material.friction) entry["friction"] = RangeJson(*material.friction);
    if (material.thickness_m) entry["thickness_m"] = RangeJson(*material.thickness_m);
    materials.push_back(std::move(entry));
  }
  root["materials"] = std::move(materials);
  root["pure_volume_m3"] = OptionalJson(answer.pure_volume_m3);
  if (answer.object_size) {  // only when the answer gave one: older files stay byte-identical
    ordered_json size;
    const ObjectSize& s = *answer.object_size;
    size["height"] = s.height_m ? RangeJson(*s.height_m) : ordered_json(nullptr);
    size["width"] = s.width_m ? RangeJson(*s.width_m) : ordered_json(nullptr);
    size["depth"] = s.depth_m ? RangeJson(*s.depth_m) : ordered_json(nullptr);
    size["largest"] = s.largest_m ? RangeJson(*s.largest_m) : ordered_json(nullptr);
    root["object_size_m"] = std::move(size);
  }
  ordered_json prov;
  prov["source"] = provenance.source;
  prov["endpoint"] = provenance.endpoint;
  prov["model"] = provenance.model;
  prov["prompt_version"] = provenance.prompt_version;
  prov["image"] = provenance.image;
  prov["image_sha256"] = provenance.image_sha256;
  prov["view"] = provenance.view;
  if (!provenance.view_selection.empty()) prov["view_selection"] = provenance.view_selection;
  prov["temperature"] = OptionalJson(provenance.temperature);
  prov["seed"] = OptionalJson(provenance.seed);
  prov["raw_answer"] = provenance.raw_answer;
  if (!provenance.response_file.empty()) prov["response_file"] = provenance.response_file;
  if (!provenance.response_provenance.empty())
    prov["response_provenance"] = provenance.response_provenance;
  prov["from_cache"] = provenance.from_cache;
  prov["warnings"] = provenance.warnings;
  root["provenance"] = std::move(prov);
  // Invalid UTF-8 from a model must not make the write fail: it is replaced (U+FFFD).
  std::string text;
  WriteCompact(root, 0, &text);
  return text + "\n";
}

namespace {

// The JSON text of a materials file, or DataError naming it.
ordered_json ParseMaterialsJson(const std::filesystem::path& path, const std::string& text) {
  try {
    return ordered_json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw DataError(path, std::string("not valid JSON: ") + e.what());
  }
}

MaterialsDocument DocumentFromJson(const std::filesystem::path& path, const ordered_json& root) {
  MaterialsDocument document;
  try {
    if (!root.is_object() || !root.contains("materials") || !root["materials"].is_array())
      throw std::runtime_error(std::string("no \"materials\" array (expected ") + kMaterialsFormat +
                               ", see docs/vlm.md)");
    if (root.value("format", "") != kMaterialsFormat)
      throw std::runtime_error(std::string("not a ") + kMaterialsFormat + " file");
    document.answer.description = root.value("description", "");
    const ordered_json& materials = root["materials"];
    if (materials.empty()) throw std::runtime_error("\"materials\" is empty");
    const std::size_t max_materials = ParseOptions{}.max_materials;  // pugs::kMaxMaterials
    if (materials.size() > max_materials)
      throw std::runtime_error(std::to_string(materials.size()) + " materials, at most " +
                               std::to_string(max_materials) + " fit a Gaussian's mat_prob");
    for (std::size_t k = 0; k < materials.size(); ++k) {
      const ordered_json& entry = materials[k];
      const std::string where = "materials[" + std::to_string(k) + "].";
      if (!entry.is_object() || !entry.contains("name") || !entry["name"].is_string())
        throw std::runtime_error("materials[" + std::to_string(k) + "] has no \"name\"");
      if (!entry.contains("density_kg_m3"))
        throw std::runtime_error(where + "density_kg_m3 must be [low, high]");
      Material material;
      material.name = entry["name"].get<std::string>();
      material.density_kg_m3 = RangeFromJson(entry["density_kg_m3"], where + "density_kg_m3", true);
      auto optional_range = [&](const char* key, std::optional<Range>* slot, bool positive) {
        if (entry.contains(key) && !entry[key].is_null())
          *slot = RangeFromJson(entry[key], where + key, positive);
      };
      optional_range("youngs_modulus_gpa", &material.youngs_modulus_gpa, false);
      optional_range("hardness_shore", &material.hardness_shore, false);
      optional_range("friction", &material.friction, false);
      optional_range("thickness_m", &material.thickness_m, true);
      document.answer.materials.push_back(std::move(material));
    }
    if (root.contains("pure_volume_m3") && !root["pure_volume_m3"].is_null()) {
      const ordered_json& v = root["pure_volume_m3"];
      if (!v.is_number() || !(v.get<double>() > 0.0) || !std::isfinite(v.get<double>()))
        throw std::runtime_error("pure_volume_m3 must be a positive number or null");
      document.answer.pure_volume_m3 = v.get<double>();
    }
    if (root.contains("object_size_m") && root["object_size_m"].is_object()) {
      ObjectSize size;
      const ordered_json& s = root["object_size_m"];
      auto edge = [&](const char* key, std::optional<Range>* slot) {
        if (s.contains(key) && !s[key].is_null())
          *slot = RangeFromJson(s[key], std::string("object_size_m.") + key, true);
      };
      edge("height", &size.height_m);
      edge("width", &size.width_m);
      edge("depth", &size.depth_m);
      edge("largest", &size.largest_m);
      if (!size.Empty()) document.answer.object_size = size;
    }
    const ordered_json& prov = root.at("provenance");
    Provenance& p = document.provenance;
    p.source = prov.value("source", "");
    p.endpoint = prov.value("endpoint", "");
    p.model = prov.value("model", "");
    p.prompt_version = prov.value("prompt_version", "");
    p.image = prov.value("image", "");
    p.image_sha256 = prov.value("image_sha256", "");
    p.view = prov.value("view", "");
    p.view_selection = prov.value("view_selection", "");
    if (prov.contains("temperature") && prov["temperature"].is_number())
      p.temperature = prov["temperature"].get<double>();
    if (prov.contains("seed") && prov["seed"].is_number_integer()) p.seed = prov["seed"].get<int>();
    p.raw_answer = prov.value("raw_answer", "");
    p.response_file = prov.value("response_file", "");
    p.response_provenance = prov.value("response_provenance", "");
    p.from_cache = prov.value("from_cache", false);
    if (prov.contains("warnings")) p.warnings = prov["warnings"].get<std::vector<std::string>>();
  } catch (const DataError&) {
    throw;
  } catch (const std::exception& e) {
    throw DataError(path, e.what());
  }
  return document;
}

}  // namespace

MaterialsDocument ReadMaterialsDocument(const std::filesystem::path& path) {
  return DocumentFromJson(path, ParseMaterialsJson(path, ReadTextFile(path)));
}

MaterialsAnswer ReadMaterialsAnswer(const std::filesystem::path& path, const ParseOptions& options) {
  const std::string text = ReadTextFile(path);
  const ordered_json root = ordered_json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) {
    // A broken materials.json must say so, not go through the lenient answer parser.
    if (text.find("\"pugs.materials/") != std::string::npos) ParseMaterialsJson(path, text);
  } else {
    if (root.is_object() && root.contains("format")) return DocumentFromJson(path, root).answer;
    if (!root.is_object() || !root.contains("materials") || !root["materials"].is_array())
      throw DataError(path, std::string("no \"materials\" array (expected ") + kMaterialsFormat +
                                " or an answer object, see docs/vlm.md)");
  }
  // A bare answer (a model's reply, a sample's reference_answer.json): as pugs_vlm --response.
  ParseResult parsed = ParseMaterialsAnswer(text, options);
  if (!parsed.ok) throw DataError(path, "answer rejected: " + parsed.reason);
  for (const std::string& warning : parsed.warnings) LogWarn(path.string() + ": " + warning);
  return std::move(parsed.answer);
}

MaterialsAnswer ReadMaterialsAnswer(const std::filesystem::path& path) {
  return ReadMaterialsAnswer(path, {});
}

}  // namespace pugs::vlm
