// Inputs fuzz_answer found (fuzz/regressions/answer_*), kept as regressions. This is its own
// test program with a ctest TIMEOUT of a few seconds (modules/vlm/CMakeLists.txt): a parser
// that loops again fails by that timeout, not by a timing assert.
#include "pugs/vlm/answer_parser.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace pugs::vlm {
namespace {

const std::filesystem::path kRegressions = std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions";

std::string ReadAll(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A unit word ending in 'm' right before ".digit" ("ceram.2") made ScanQuantityText take the
// '.' for the start of a unit exponent that consumed no character, and loop forever
// (ParseLegacyList -> MaterialFromJson -> ParseQuantity -> ScanQuantityText).
// The broken JSON is no JSON candidate, so the lenient legacy-list fallback reads it line by
// line: its first line ("{"description": ... "density": "2000-2500 kg/m^3", ...") becomes one
// material, the others are dropped with reasons (as for every such input that did terminate).
TEST(VlmAnswerRegression, AnswerTimeoutReturnsAndIsRefused) {
  // Found as a hang by fuzz_answer. Until 2026-12-22 the legacy-list fallback then took its
  // first line of broken JSON as one material named '{"description"' (density 2000-2500); a
  // name with JSON punctuation is no "(name: value)" entry, so the mangled answer is refused.
  const std::string text = ReadAll(kRegressions / "answer_timeout.txt");
  ASSERT_EQ(text.size(), 553u);
  const ParseResult result = ParseMaterialsAnswer(text);
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.reason.find("no JSON object and no (material: low-high unit) list"), std::string::npos)
      << result.reason;
  EXPECT_TRUE(result.answer.materials.empty());
}

TEST(VlmAnswerRegression, BrokenJsonLinesAreNotLegacyEntries) {
  const ParseResult broken = ParseMaterialsAnswer(
      "{\"description\": \"mug\", \"materials\": [{\"name\": \"ceramic\", \"density\": \"2000-2500 "
      "kg/m^3\",\n"
      "  \"hardness\": \"60 Shore D\",\n");
  EXPECT_FALSE(broken.ok);
  for (const auto& m : broken.answer.materials) ADD_FAILURE() << "took a material named " << m.name;
  // The NeRF2Physics list itself still parses, bullets and all.
  const ParseResult legacy = ParseMaterialsAnswer("(wood: 600-800 kg/m^3);\n- steel: 7800-8000 kg/m^3\n");
  ASSERT_TRUE(legacy.ok) << legacy.reason;
  EXPECT_TRUE(legacy.legacy_list);
  ASSERT_EQ(legacy.answer.materials.size(), 2u);
  EXPECT_EQ(legacy.answer.materials[0].name, "wood");
  EXPECT_EQ(legacy.answer.materials[1].name, "steel");
}

TEST(VlmAnswerRegression, DotNumberAfterAUnitWordEndingInM) {
  // Before the fix each of these never returned.
  for (const char* text : {"ceram.2", "2 kg/m.5", "m.5", "cm.25 to 3"}) {
    const QuantityResult result = ParseQuantity(text, Quantity::kDensity);
    EXPECT_FALSE(result.reason.empty() && !result.range) << text;
  }
  // A unit exponent right after the 'm' still belongs to the unit.
  const QuantityResult exponent = ParseQuantity("600-800 kg/m3", Quantity::kDensity);
  ASSERT_TRUE(exponent.range) << exponent.reason;
  EXPECT_DOUBLE_EQ(exponent.range->low, 600);
  EXPECT_DOUBLE_EQ(exponent.range->high, 800);
}

TEST(VlmAnswerRegression, EveryKeptFuzzerInputGetsAnAnswer) {
  int seen = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kRegressions)) {
    if (entry.path().filename().string().rfind("answer_", 0) != 0) continue;
    ++seen;
    const ParseResult result = ParseMaterialsAnswer(ReadAll(entry.path()));
    if (!result.ok) {
      EXPECT_FALSE(result.reason.empty()) << entry.path();
    }
  }
  EXPECT_GE(seen, 1);
}

}  // namespace
}  // namespace pugs::vlm
