/// \file material_table.h
/// \brief The shipped table of common materials (modules/vlm/data/materials_table.json):
/// typical density, Young's modulus, Shore hardness and kinetic friction ranges, each entry
/// with its sources. Used to flag implausible model answers and, with `--from-table`, to
/// build materials.json without any model.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pugs/vlm/materials.h"

namespace pugs::vlm {

struct TableMaterial {
  std::string name;
  std::vector<std::string> aliases;
  Range density_kg_m3;
  std::optional<Range> youngs_modulus_gpa;
  std::optional<Range> hardness_shore;
  std::optional<Range> friction;
  std::vector<std::string> sources;  ///< Keys into MaterialTable::sources().
};

class MaterialTable {
 public:
  /// \brief The table embedded in the library at build time.
  static const MaterialTable& Builtin();
  /// \brief Parses a table file's text; throws DataError naming `origin` on bad content.
  static MaterialTable FromJson(std::string_view text, const std::string& origin);

  const std::vector<TableMaterial>& materials() const { return materials_; }
  /// \brief Full citation for a source key, or the key itself if unknown.
  std::string Source(const std::string& key) const;

  /// \brief Exact match on name or alias (case-insensitive) first, then the longest name or
  /// alias that appears as whole words in `name` ("solid oak wood" -> oak). Null if none.
  const TableMaterial* Find(std::string_view name) const;

  /// \brief One warning per answer material whose density (or other given property) does
  /// not overlap the table's range widened by a factor of 2 on each side.
  std::vector<std::string> PlausibilityWarnings(const MaterialsAnswer& answer) const;

  /// \brief The materials.json entry for a table material (named as the table names it).
  static Material ToMaterial(const TableMaterial& entry);

 private:
  std::vector<TableMaterial> materials_;
  std::vector<std::pair<std::string, std::string>> sources_;
};

}  // namespace pugs::vlm
