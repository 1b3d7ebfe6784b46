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
TEST(VlmAnswerRegression, AnswerTimeoutParsesAsALegacyList) {
  const std::string text = ReadAll(kRegressions / "answer_timeout.txt");
  ASSERT_EQ(text.size(), 553u);
  const ParseResult result = ParseMaterialsAnswer(text);
  EXPECT_TRUE(result.ok) << result.reason;
  EXPECT_TRUE(result.legacy_list);
  ASSERT_EQ(result.answer.materials.size(), 1u);
  EXPECT_DOUBLE_EQ(result.answer.materials[0].density_kg_m3.low, 2000);
  EXPECT_DOUBLE_EQ(result.answer.materials[0].density_kg_m3.high, 2500);
  EXPECT_GE(result.warnings.size(), 3u);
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
