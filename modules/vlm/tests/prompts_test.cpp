#include "pugs/vlm/prompts.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

#include "pugs/core/error.h"
#include "pugs/vlm/answer_parser.h"
#include "pugs/vlm/materials.h"
#include "test_scene.h"

namespace pugs::vlm {
namespace {

TEST(VlmPrompts, ShippedPromptsAskForEverythingTheParserNeeds) {
  const std::vector<std::string> versions = ShippedPromptVersions();
  ASSERT_GE(versions.size(), 2u);
  EXPECT_NE(std::find(versions.begin(), versions.end(), kDefaultPromptVersion), versions.end());
  for (const std::string& version : versions) {
    SCOPED_TRACE(version);
    const Prompt prompt = LoadPrompt(version);
    EXPECT_EQ(prompt.version, version);
    EXPECT_FALSE(prompt.user_text.empty());
    EXPECT_EQ(prompt.sha256.size(), 64u);
    for (const char* needed : {"description", "materials", "density_kg_m3", "pure_volume_m3", "kg/m^3", "m^3"})
      EXPECT_NE(prompt.system_message.find(needed), std::string::npos) << needed;
    EXPECT_EQ(prompt.system_message.find("---- user ----"), std::string::npos);
  }
  const Prompt full = LoadPrompt("materials_full_v1");
  for (const char* needed : {"youngs_modulus_gpa", "Shore A", "Shore D", "friction"})
    EXPECT_NE(full.system_message.find(needed), std::string::npos) << needed;
}

TEST(VlmPrompts, CustomPromptFilesAndErrors) {
  const testing::TempDir dir("prompts");
  std::ofstream(dir / "my_prompt_v3.txt") << "Describe the materials.\n---- user ----\nHere it is.\n";
  const Prompt prompt = LoadPrompt((dir / "my_prompt_v3.txt").string());
  EXPECT_EQ(prompt.version, "my_prompt_v3");
  EXPECT_EQ(prompt.system_message, "Describe the materials.");
  EXPECT_EQ(prompt.user_text, "Here it is.");
  std::ofstream(dir / "no_separator.txt") << "Only a system message.\n";
  EXPECT_THROW(LoadPrompt((dir / "no_separator.txt").string()), DataError);
  EXPECT_THROW(LoadPrompt("materials_density_v99"), OptionError);
  EXPECT_THROW(LoadPrompt((dir / "absent.txt").string()), DataError);
}

TEST(VlmPrompts, FullV2AsksForTheObjectSizeAndTheParserReadsIt) {
  const Prompt v2 = LoadPrompt("materials_full_v2");
  for (const char* needed : {"object_size_m", "height", "width", "depth", "youngs_modulus_gpa", "friction"})
    EXPECT_NE(v2.system_message.find(needed), std::string::npos) << needed;
  // The form the prompt shows, filled in, parses with the size in metres.
  ParseResult r = ParseMaterialsAnswer(
      R"j({"description": "a mug", "materials": [{"name": "ceramic", "density_kg_m3": [2000, 2400]}],
          "pure_volume_m3": 0.0002, "object_size_m": {"height": [0.09, 0.1], "width": [0.115, 0.125], "depth": 0.082}})j");
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_TRUE(r.answer.object_size);
  EXPECT_EQ(r.answer.object_size->height_m, (Range{0.09, 0.1}));
  EXPECT_EQ(r.answer.object_size->width_m, (Range{0.115, 0.125}));
  EXPECT_EQ(r.answer.object_size->depth_m, (Range{0.082, 0.082}));
  EXPECT_NEAR(*r.answer.pure_volume_m3, 0.0002, 1e-15);  // the size is not taken for a volume
  // Units in strings and keys; a bare number is the largest dimension.
  r = ParseMaterialsAnswer(R"j({"materials": [{"name": "steel", "density_kg_m3": 7850}], "pure_volume_m3": 1e-4,
                               "object_size_m": {"height (cm)": 30, "width": "20-22 cm", "depth_mm": [95, 105]}})j");
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_TRUE(r.answer.object_size);
  EXPECT_NEAR(r.answer.object_size->height_m->low, 0.30, 1e-12);
  EXPECT_NEAR(r.answer.object_size->width_m->high, 0.22, 1e-12);
  EXPECT_NEAR(r.answer.object_size->depth_m->low, 0.095, 1e-12);
  r = ParseMaterialsAnswer(R"j({"materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "object_size_m": 0.45})j");
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.answer.object_size->largest_m, (Range{0.45, 0.45}));
  // Older answers without it still parse, with no size; a bad size is a warning, not a rejection.
  r = ParseMaterialsAnswer(R"j({"materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": 0.01})j");
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_FALSE(r.answer.object_size);
  r = ParseMaterialsAnswer(R"j({"materials": [{"name": "wood", "density_kg_m3": [600, 800]}],
                               "object_size_m": {"height": 250, "width": "about 20"}})j");
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_FALSE(r.answer.object_size);
  std::string warnings;
  for (const auto& w : r.warnings) warnings += w + "\n";
  EXPECT_NE(warnings.find("outside 0.001-20 m"), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("has no unit of length"), std::string::npos) << warnings;
}

TEST(VlmPrompts, MaterialsJsonKeepsTheObjectSizeAndOlderFilesUnchanged) {
  MaterialsDocument document;
  document.answer.description = "a mug";
  document.answer.materials.push_back({"ceramic", {2000, 2400}, std::nullopt, std::nullopt, std::nullopt, std::nullopt});
  document.answer.pure_volume_m3 = 2e-4;
  const std::string without = MaterialsDocumentToJson(document);
  EXPECT_EQ(without.find("object_size_m"), std::string::npos);
  ObjectSize size;
  size.height_m = Range{0.09, 0.1};
  document.answer.object_size = size;
  const std::string with = MaterialsDocumentToJson(document);
  EXPECT_NE(with.find("\"object_size_m\""), std::string::npos);
  const testing::TempDir dir("materials_size");
  std::ofstream(dir / "with.json") << with;
  std::ofstream(dir / "without.json") << without;
  const MaterialsDocument read = ReadMaterialsDocument(dir / "with.json");
  ASSERT_TRUE(read.answer.object_size);
  EXPECT_EQ(*read.answer.object_size, size);
  EXPECT_FALSE(ReadMaterialsDocument(dir / "without.json").answer.object_size);
}

}  // namespace
}  // namespace pugs::vlm
