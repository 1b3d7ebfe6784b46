#include "pugs/vlm/materials.h"

#include <nlohmann/json.hpp>

#include <algorithm>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::vlm {
namespace {

using nlohmann::ordered_json;

ordered_json RangeJson(const Range& range) { return ordered_json::array({range.low, range.high}); }

template <typename T>
ordered_json OptionalJson(const std::optional<T>& value) {
  return value ? ordered_json(*value) : ordered_json(nullptr);
}

Range RangeFromJson(const ordered_json& value, const std::string& what) {
  if (!value.is_array() || value.size() != 2 || !value[0].is_number() || !value[1].is_number())
    throw std::runtime_error(what + " must be [low, high]");
  return {value[0].get<double>(), value[1].get<double>()};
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

}  // namespace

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

MaterialsDocument ReadMaterialsDocument(const std::filesystem::path& path) {
  const std::string text = ReadTextFile(path);
  MaterialsDocument document;
  try {
    const ordered_json root = ordered_json::parse(text);
    if (root.value("format", "") != kMaterialsFormat)
      throw std::runtime_error(std::string("not a ") + kMaterialsFormat + " file");
    document.answer.description = root.value("description", "");
    for (const auto& entry : root.at("materials")) {
      Material material;
      material.name = entry.at("name").get<std::string>();
      material.density_kg_m3 = RangeFromJson(entry.at("density_kg_m3"), "density_kg_m3");
      if (entry.contains("youngs_modulus_gpa"))
        material.youngs_modulus_gpa = RangeFromJson(entry["youngs_modulus_gpa"], "youngs_modulus_gpa");
      if (entry.contains("hardness_shore"))
        material.hardness_shore = RangeFromJson(entry["hardness_shore"], "hardness_shore");
      if (entry.contains("friction")) material.friction = RangeFromJson(entry["friction"], "friction");
      if (entry.contains("thickness_m")) material.thickness_m = RangeFromJson(entry["thickness_m"], "thickness_m");
      document.answer.materials.push_back(std::move(material));
    }
    if (root.contains("pure_volume_m3") && root["pure_volume_m3"].is_number())
      document.answer.pure_volume_m3 = root["pure_volume_m3"].get<double>();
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
  } catch (const std::exception& e) {
    throw DataError(path, e.what());
  }
  return document;
}

}  // namespace pugs::vlm
