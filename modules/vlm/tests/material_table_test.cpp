#include "pugs/vlm/material_table.h"

#include <gtest/gtest.h>

#include "pugs/core/error.h"
#include "pugs/vlm/answer_parser.h"

namespace pugs::vlm {
namespace {

TEST(VlmMaterialTable, ShipsAboutFiftyMaterialsEachWithASource) {
  const MaterialTable& table = MaterialTable::Builtin();
  EXPECT_GE(table.materials().size(), 50u);
  const PhysicalBounds bounds;
  for (const TableMaterial& entry : table.materials()) {
    SCOPED_TRACE(entry.name);
    ASSERT_FALSE(entry.sources.empty());
    EXPECT_NE(table.Source(entry.sources.front()), entry.sources.front());  // resolves to a citation
    EXPECT_LE(entry.density_kg_m3.low, entry.density_kg_m3.high);
    EXPECT_GE(entry.density_kg_m3.low, bounds.density_kg_m3.low);
    EXPECT_LE(entry.density_kg_m3.high, bounds.density_kg_m3.high);
    if (entry.hardness_shore) {
      EXPECT_LE(entry.hardness_shore->high, 200.0);
    }
    if (entry.friction) {
      EXPECT_GT(entry.friction->low, 0.0);
    }
    EXPECT_EQ(table.Find(entry.name), &entry);
  }
}

TEST(VlmMaterialTable, FindsByAliasAndByWordsInALongerName) {
  const MaterialTable& table = MaterialTable::Builtin();
  ASSERT_TRUE(table.Find("Aluminium"));
  EXPECT_EQ(table.Find("Aluminium")->name, "aluminum");
  ASSERT_TRUE(table.Find("solid oak wood"));
  EXPECT_EQ(table.Find("solid oak wood")->name, "oak");
  ASSERT_TRUE(table.Find("brushed stainless steel"));
  EXPECT_EQ(table.Find("brushed stainless steel")->name, "stainless steel");
  EXPECT_EQ(table.Find("unobtainium"), nullptr);
  EXPECT_EQ(table.Find(""), nullptr);
}

TEST(VlmMaterialTable, FlagsDensitiesFarFromTheTable) {
  MaterialsAnswer answer;
  answer.materials.push_back({"steel", {100, 200}, {}, {}, {}, {}});   // far too light
  answer.materials.push_back({"wood", {500, 700}, {}, {}, {}, {}});    // plausible
  answer.materials.push_back({"mystery", {1, 2}, {}, {}, {}, {}});     // unknown: no opinion
  const std::vector<std::string> warnings = MaterialTable::Builtin().PlausibilityWarnings(answer);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("steel"), std::string::npos);
  EXPECT_NE(warnings[0].find("7750-8050"), std::string::npos);
}

TEST(VlmMaterialTable, RejectsATableWithoutSources) {
  EXPECT_THROW(MaterialTable::FromJson(
                   R"({"format": "pugs.material_table/1", "sources": {}, "materials": [{"name": "x", "density_kg_m3": [1, 2], "sources": []}]})",
                   "t.json"),
               DataError);
  EXPECT_THROW(MaterialTable::FromJson("{", "t.json"), DataError);
}

}  // namespace
}  // namespace pugs::vlm
