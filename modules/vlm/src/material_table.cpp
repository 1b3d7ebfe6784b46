#include "pugs/vlm/material_table.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <sstream>

#include "pugs/core/error.h"
#include "pugs_vlm_embedded_data.h"

namespace pugs::vlm {
namespace {

using nlohmann::json;

std::string LowerWords(std::string_view text) {
  std::string out;
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isalnum(u)) {
      out.push_back(static_cast<char>(std::tolower(u)));
    } else if (!out.empty() && out.back() != ' ') {
      out.push_back(' ');
    }
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

bool ContainsWords(const std::string& haystack, const std::string& needle) {
  const std::string padded = " " + haystack + " ";
  return padded.find(" " + needle + " ") != std::string::npos;
}

std::optional<Range> OptionalRange(const json& entry, const char* key) {
  if (!entry.contains(key) || entry[key].is_null()) return std::nullopt;
  const json& value = entry[key];
  if (!value.is_array() || value.size() != 2 || !value[0].is_number() || !value[1].is_number() ||
      value[0].get<double>() > value[1].get<double>())
    throw std::runtime_error(std::string(key) + " of " + entry.value("name", "?") +
                             " must be [low, high] with low <= high");
  return Range{value[0].get<double>(), value[1].get<double>()};
}

std::string FormatRange(const Range& range) {
  std::ostringstream out;
  out << range.low << "-" << range.high;
  return out.str();
}

bool Overlaps(const Range& given, const Range& table) {
  return given.high >= table.low / 2 && given.low <= table.high * 2;
}

}  // namespace

const MaterialTable& MaterialTable::Builtin() {
  static const MaterialTable table =
      FromJson(embedded::kMaterialsTableJson, "modules/vlm/data/materials_table.json (embedded)");
  return table;
}

MaterialTable MaterialTable::FromJson(std::string_view text, const std::string& origin) {
  MaterialTable table;
  try {
    const json root = json::parse(text);
    if (root.value("format", "") != "pugs.material_table/1")
      throw std::runtime_error("not a pugs.material_table/1 file");
    for (auto it = root.at("sources").begin(); it != root.at("sources").end(); ++it)
      table.sources_.emplace_back(it.key(), it.value().get<std::string>());
    for (const json& entry : root.at("materials")) {
      TableMaterial material;
      material.name = entry.at("name").get<std::string>();
      if (entry.contains("aliases")) material.aliases = entry["aliases"].get<std::vector<std::string>>();
      material.density_kg_m3 = *OptionalRange(entry, "density_kg_m3");
      material.youngs_modulus_gpa = OptionalRange(entry, "youngs_modulus_gpa");
      material.hardness_shore = OptionalRange(entry, "hardness_shore");
      material.friction = OptionalRange(entry, "friction");
      material.sources = entry.at("sources").get<std::vector<std::string>>();
      if (material.sources.empty()) throw std::runtime_error(material.name + " names no source");
      for (const std::string& key : material.sources) {
        if (std::none_of(table.sources_.begin(), table.sources_.end(),
                         [&](const auto& s) { return s.first == key; }))
          throw std::runtime_error(material.name + " cites unknown source '" + key + "'");
      }
      table.materials_.push_back(std::move(material));
    }
  } catch (const std::exception& e) {
    throw DataError(origin, e.what());
  }
  return table;
}

std::string MaterialTable::Source(const std::string& key) const {
  for (const auto& [k, citation] : sources_)
    if (k == key) return citation;
  return key;
}

const TableMaterial* MaterialTable::Find(std::string_view name) const {
  const std::string wanted = LowerWords(name);
  if (wanted.empty()) return nullptr;
  for (const TableMaterial& material : materials_) {
    if (LowerWords(material.name) == wanted) return &material;
  }
  for (const TableMaterial& material : materials_) {
    for (const std::string& alias : material.aliases)
      if (LowerWords(alias) == wanted) return &material;
  }
  const TableMaterial* best = nullptr;
  std::size_t best_length = 0;
  for (const TableMaterial& material : materials_) {
    std::vector<std::string> names = material.aliases;
    names.push_back(material.name);
    for (const std::string& candidate : names) {
      const std::string words = LowerWords(candidate);
      if (words.size() > best_length && ContainsWords(wanted, words)) {
        best = &material;
        best_length = words.size();
      }
    }
  }
  return best;
}

std::vector<std::string> MaterialTable::PlausibilityWarnings(const MaterialsAnswer& answer) const {
  std::vector<std::string> warnings;
  auto check = [&](const std::string& material, const char* property, const std::optional<Range>& given,
                   const std::optional<Range>& table, const TableMaterial& entry, const char* unit) {
    if (!given || !table || Overlaps(*given, *table)) return;
    warnings.push_back("implausible " + std::string(property) + " for '" + material + "': " +
                       FormatRange(*given) + unit + " is far from the table's " + FormatRange(*table) +
                       unit + " for " + entry.name + " (" + Source(entry.sources.front()) + ")");
  };
  for (const Material& material : answer.materials) {
    const TableMaterial* entry = Find(material.name);
    if (!entry) continue;
    check(material.name, "density", material.density_kg_m3, entry->density_kg_m3, *entry, " kg/m^3");
    check(material.name, "Young's modulus", material.youngs_modulus_gpa, entry->youngs_modulus_gpa, *entry, " GPa");
    check(material.name, "hardness", material.hardness_shore, entry->hardness_shore, *entry, " Shore");
    check(material.name, "friction", material.friction, entry->friction, *entry, "");
  }
  return warnings;
}

Material MaterialTable::ToMaterial(const TableMaterial& entry) {
  Material material;
  material.name = entry.name;
  material.density_kg_m3 = entry.density_kg_m3;
  material.youngs_modulus_gpa = entry.youngs_modulus_gpa;
  material.hardness_shore = entry.hardness_shore;
  material.friction = entry.friction;
  return material;
}

}  // namespace pugs::vlm
