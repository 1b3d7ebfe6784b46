#include "pugs/vlm/answer_parser.h"

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace pugs::vlm {
namespace {

// ---------------------------------------------------------------------------------------
// Single quantities

struct QuantityCase {
  const char* label;
  const char* text;
  Quantity quantity;
  bool ok;
  double low, high;  // expected when ok
};

void PrintTo(const QuantityCase& c, std::ostream* os) { *os << c.label; }

class VlmQuantityParse : public ::testing::TestWithParam<QuantityCase> {};

TEST_P(VlmQuantityParse, GivesTheDocumentedRange) {
  const QuantityCase& c = GetParam();
  const QuantityResult result = ParseQuantity(c.text, c.quantity);
  if (!c.ok) {
    EXPECT_FALSE(result.range) << c.text << " -> " << (result.range ? result.range->low : 0.0);
    EXPECT_FALSE(result.reason.empty());
    EXPECT_EQ(result.reason.find('\n'), std::string::npos);
    return;
  }
  ASSERT_TRUE(result.range) << c.text << ": " << result.reason;
  // Every accepted form here is unambiguous: no warning about extra numbers.
  if (std::string(c.label) != "reversed_is_swapped") {
    EXPECT_TRUE(result.warnings.empty()) << c.text << ": " << result.warnings.front();
  }
  EXPECT_NEAR(result.range->low, c.low, 1e-9 * std::max(1.0, c.low)) << c.text;
  EXPECT_NEAR(result.range->high, c.high, 1e-9 * std::max(1.0, c.high)) << c.text;
}

const QuantityCase kQuantityCases[] = {
    {"hyphen_range", "600-800", Quantity::kDensity, true, 600, 800},
    {"hyphen_range_unit", "600-800 kg/m^3", Quantity::kDensity, true, 600, 800},
    {"en_dash_spaced", "600 \xE2\x80\x93 800 kg/m\xC2\xB3", Quantity::kDensity, true, 600, 800},
    {"em_dash", "7800\xE2\x80\x94" "8000", Quantity::kDensity, true, 7800, 8000},
    {"to_word", "0.3 to 0.5", Quantity::kFriction, true, 0.3, 0.5},
    {"thousands_separators", "1,200 - 1,500 kg/m3", Quantity::kDensity, true, 1200, 1500},
    {"single_value", "2700", Quantity::kDensity, true, 2700, 2700},
    {"g_per_cm3", "2.6-2.8 g/cm^3", Quantity::kDensity, true, 2600, 2800},
    {"g_per_cc_approx", "approximately 0.9 g/cc", Quantity::kDensity, true, 900, 900},
    {"unit_on_both_ends", "600 kg/m^3 - 800 kg/m^3", Quantity::kDensity, true, 600, 800},
    {"kg_m_minus3_superscript", "1000\xE2\x80\x93" "1200 kg m\xE2\x81\xBB\xC2\xB3", Quantity::kDensity, true, 1000, 1200},
    {"between_and", "between 500 and 700 kg/m^3", Quantity::kDensity, true, 500, 700},
    {"reversed_is_swapped", "800-600", Quantity::kDensity, true, 600, 800},
    {"mpa_to_gpa", "10-50 MPa", Quantity::kYoungsModulus, true, 0.01, 0.05},
    {"gpa", "190 - 210 GPa", Quantity::kYoungsModulus, true, 190, 210},
    {"shore_d_shifted", "60-70 Shore D", Quantity::kHardness, true, 160, 170},
    {"shore_a_kept", "Shore A 40-50", Quantity::kHardness, true, 40, 50},
    {"shore_d_letter", "75D", Quantity::kHardness, true, 175, 175},
    {"shore_hyphen_d", "Shore-D 55-65", Quantity::kHardness, true, 155, 165},
    {"shore_hardness_words_d", "Shore hardness D 70", Quantity::kHardness, true, 170, 170},
    {"volume_m3", "0.02 m^3", Quantity::kPureVolume, true, 0.02, 0.02},
    {"volume_scientific", "1.5e-3", Quantity::kPureVolume, true, 1.5e-3, 1.5e-3},
    {"volume_times_ten_power", "2.5 \xC3\x97 10^-4 m\xC2\xB3", Quantity::kPureVolume, true, 2.5e-4, 2.5e-4},
    {"volume_cm3", "350 cm^3", Quantity::kPureVolume, true, 3.5e-4, 3.5e-4},
    {"volume_litres", "1.2 liters", Quantity::kPureVolume, true, 1.2e-3, 1.2e-3},
    {"density_in_words", "about 7.8 grams per cubic centimetre", Quantity::kDensity, true, 7800, 7800},
    {"volume_in_words", "0.004 cubic meters", Quantity::kPureVolume, true, 0.004, 0.004},
    {"parenthesised_restatement", "0.0003 m^3 (300 cm^3)", Quantity::kPureVolume, true, 3e-4, 3e-4},
    {"only_parenthesised_numbers", "Shore A (40-50)", Quantity::kHardness, true, 40, 50},
    {"decimal_commas", "0,3-0,5", Quantity::kFriction, true, 0.3, 0.5},
    {"comma_separated_pair", "0.3, 0.5", Quantity::kFriction, true, 0.3, 0.5},
    {"negative_density", "-500", Quantity::kDensity, false, 0, 0},
    {"zero_density", "0", Quantity::kDensity, false, 0, 0},
    {"no_number", "unknown", Quantity::kDensity, false, 0, 0},
    {"wrong_unit_for_density", "200 GPa", Quantity::kDensity, false, 0, 0},
    {"mohs_is_not_shore", "5-6 Mohs", Quantity::kHardness, false, 0, 0},
    {"absurd_density", "900000 kg/m^3", Quantity::kDensity, false, 0, 0},
    {"absurd_volume", "5000 m^3", Quantity::kPureVolume, false, 0, 0},
    {"zero_friction", "0", Quantity::kFriction, false, 0, 0},
    {"thickness_cm_range", "1-4 cm", Quantity::kThickness, true, 0.01, 0.04},
    {"thickness_mm", "2 mm", Quantity::kThickness, true, 0.002, 0.002},
    {"thickness_mm_thick", "3-5 mm thick", Quantity::kThickness, true, 0.003, 0.005},
    {"thickness_metres", "0.005 m", Quantity::kThickness, true, 0.005, 0.005},
    {"thickness_inches", "0.5 inches", Quantity::kThickness, true, 0.0127, 0.0127},
    {"thickness_in_words", "about 1.5 centimetres", Quantity::kThickness, true, 0.015, 0.015},
    {"absurd_thickness", "300 cm", Quantity::kThickness, false, 0, 0},
    {"zero_thickness", "0 mm", Quantity::kThickness, false, 0, 0},
    {"thickness_in_a_volume_unit", "3 cm^3", Quantity::kThickness, false, 0, 0},
};

INSTANTIATE_TEST_SUITE_P(Variants, VlmQuantityParse, ::testing::ValuesIn(kQuantityCases),
                         [](const auto& info) { return std::string(info.param.label); });

TEST(VlmQuantityParse, AnUnknownUnitIsReadInThePromptsUnitWithAWarning) {
  // Neither a unit of the quantity nor one of another: read as the prompt's unit, but never
  // silently (before 2026-12-22 "600-800 furlongs" gave 600-800 kg/m^3 with no warning).
  const QuantityResult density = ParseQuantity("600-800 furlongs", Quantity::kDensity);
  ASSERT_TRUE(density.range) << density.reason;
  EXPECT_DOUBLE_EQ(density.range->low, 600);
  EXPECT_DOUBLE_EQ(density.range->high, 800);
  ASSERT_EQ(density.warnings.size(), 1u);
  EXPECT_NE(density.warnings[0].find("unit 'furlongs' not recognised; taken as kg/m^3"), std::string::npos)
      << density.warnings[0];
  const QuantityResult modulus = ParseQuantity("70 bananas", Quantity::kYoungsModulus);
  ASSERT_TRUE(modulus.range) << modulus.reason;
  ASSERT_EQ(modulus.warnings.size(), 1u);
  EXPECT_NE(modulus.warnings[0].find("taken as GPa"), std::string::npos) << modulus.warnings[0];
  // Words the scanner ignores ("approximately") are no unit.
  EXPECT_TRUE(ParseQuantity("approximately 600-800", Quantity::kDensity).warnings.empty());
}

// ---------------------------------------------------------------------------------------
// Whole answers

struct AnswerCase {
  const char* label;
  std::string text;
  bool ok;
  std::size_t materials = 0;     // expected count when ok
  double first_low = 0, first_high = 0;
  double volume = -1;            // expected pure volume, -1 = absent
  const char* reason_part = "";  // expected in the reason when !ok
};

void PrintTo(const AnswerCase& c, std::ostream* os) { *os << c.label; }

class VlmAnswerParse : public ::testing::TestWithParam<AnswerCase> {};

TEST_P(VlmAnswerParse, GivesTheDocumentedResult) {
  const AnswerCase& c = GetParam();
  const ParseResult result = ParseMaterialsAnswer(c.text);
  EXPECT_EQ(result.reason.find('\n'), std::string::npos) << result.reason;
  if (!c.ok) {
    EXPECT_FALSE(result.ok) << c.label;
    EXPECT_NE(result.reason.find(c.reason_part), std::string::npos) << result.reason;
    return;
  }
  ASSERT_TRUE(result.ok) << c.label << ": " << result.reason;
  ASSERT_EQ(result.answer.materials.size(), c.materials);
  EXPECT_NEAR(result.answer.materials[0].density_kg_m3.low, c.first_low, 1e-6);
  EXPECT_NEAR(result.answer.materials[0].density_kg_m3.high, c.first_high, 1e-6);
  if (c.volume < 0) {
    EXPECT_FALSE(result.answer.pure_volume_m3);
  } else {
    ASSERT_TRUE(result.answer.pure_volume_m3);
    EXPECT_NEAR(*result.answer.pure_volume_m3, c.volume, 1e-12);
  }
}

const std::string kReference =
    R"j({"description": "a wooden chair with steel legs", "materials": [{"name": "Wood", "mass density (kg/m^3)": "600-800"}, {"name": "steel", "mass density (kg/m^3)": "7800-8000"}], "pure_volume": 0.01})j";

std::string Repeat(const std::string& unit, std::size_t times) {
  std::string out;
  for (std::size_t i = 0; i < times; ++i) out += unit;
  return out;
}

const AnswerCase kAnswerCases[] = {
    {"reference_format_strings", kReference, true, 2, 600, 800, 0.01},
    {"our_format_numbers",
     R"({"description": "mug", "materials": [{"name": "ceramic", "density_kg_m3": [2300, 2500]}], "pure_volume_m3": 0.00015})",
     true, 1, 2300, 2500, 0.00015},
    {"code_fence_json", "```json\n" + kReference + "\n```", true, 2, 600, 800, 0.01},
    {"code_fence_no_language", "```\n" + kReference + "\n```\n", true, 2, 600, 800, 0.01},
    {"prose_around_json", "Sure! Here is my analysis of the object.\n" + kReference + "\nLet me know if you need more.",
     true, 2, 600, 800, 0.01},
    {"prose_with_braces_before_json",
     "The {object} looks like a chair. " + kReference, true, 2, 600, 800, 0.01},
    {"trailing_comma",
     R"({"description": "box", "materials": [{"name": "cardboard", "density": "500-700",},], "pure_volume": 0.001,})",
     true, 1, 500, 700, 0.001},
    {"numeric_single_density",
     R"({"description": "x", "materials": [{"name": "glass", "density": 2500}], "pure_volume": "0.0004 m^3"})",
     true, 1, 2500, 2500, 0.0004},
    {"object_low_high",
     R"({"description": "x", "materials": [{"name": "aluminum", "density": {"min": 2.6, "max": 2.8, "unit": "g/cm^3"}}], "pure_volume": 0.001})",
     true, 1, 2600, 2800, 0.001},
    {"materials_as_map",
     R"({"description": "lamp", "materials": {"steel": "7800-8000 kg/m^3", "glass": "2400-2600"}, "pure_volume": 0.0008})",
     true, 2, 7800, 8000, 0.0008},
    {"part_and_material_keys",
     R"({"description": "table", "materials": [{"part": "top", "material": "Oak", "density_kg_m3": "650 – 750 kg/m³"}], "pure_volume": 0.02})",
     true, 1, 650, 750, 0.02},
    {"legacy_list", "(wood: 600-800 kg/m^3);(steel: 7,800-8,000 kg/m^3);(fabric: 200-400 kg/m^3)", true, 3, 600, 800, -1},
    {"legacy_list_with_bullets", "Here you go:\n- (foam: 20-40 kg/m^3)\n- (fabric: 200-400 kg/m^3)", true, 2, 20, 40, -1},
    {"hand_written_reference_answer",
     R"({"provenance": "hand-written reference answer derived from ground_truth.json; NOT a model output", "description": "wooden block", "materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": 0.00123})",
     true, 1, 600, 800, 0.00123},
    {"one_bad_material_dropped",
     R"({"description": "x", "materials": [{"name": "wood", "density": "-5"}, {"name": "steel", "density": "7800-8000"}], "pure_volume": 0.01})",
     true, 1, 7800, 8000, 0.01},
    {"duplicate_material_dropped",
     R"({"description": "x", "materials": [{"name": "wood", "density": "600-800"}, {"name": "Wood", "density": "500-900"}], "pure_volume": 0.01})",
     true, 1, 600, 800, 0.01},
    {"bare_array_of_materials", R"([{"name": "rubber", "density": "1100-1200"}])", true, 1, 1100, 1200, -1},
    {"pure_volume_range_midpoint",
     R"({"description": "x", "materials": [{"name": "wood", "density": "600-800"}], "pure_volume": "0.01-0.03 m^3"})",
     true, 1, 600, 800, 0.02},
    // Adversarial ones.
    {"negative_density_only",
     R"({"description": "x", "materials": [{"name": "wood", "density": "-600--800"}], "pure_volume": 0.01})", false,
     0, 0, 0, -1, "not positive"},
    {"zero_density_only",
     R"({"description": "x", "materials": [{"name": "wood", "density": 0}], "pure_volume": 0.01})", false, 0, 0, 0,
     -1, "not positive"},
    {"absurd_pure_volume",
     R"({"description": "x", "materials": [{"name": "wood", "density": "600-800"}], "pure_volume": 250})", false, 0, 0,
     0, -1, "pure volume"},
    {"negative_pure_volume",
     R"({"description": "x", "materials": [{"name": "wood", "density": "600-800"}], "pure_volume": -0.01})", false, 0,
     0, 0, -1, "pure volume"},
    {"empty_material_list", R"({"description": "x", "materials": [], "pure_volume": 0.01})", false, 0, 0, 0, -1,
     "no materials"},
    {"materials_wrong_type", R"({"description": "x", "materials": 42, "pure_volume": 0.01})", false, 0, 0, 0, -1,
     "not a list"},
    {"name_wrong_type",
     R"({"description": "x", "materials": [{"name": 7, "density": "600-800"}], "pure_volume": 0.01})", false, 0, 0, 0,
     -1, "not a string"},
    {"density_wrong_type",
     R"({"description": "x", "materials": [{"name": "wood", "density": true}], "pure_volume": 0.01})", false, 0, 0, 0,
     -1, "boolean"},
    {"template_echo",
     R"({"description": "x", "materials": [{"name": "material 1", "density": "600-800"}], "pure_volume": 0.01})",
     false, 0, 0, 0, -1, "placeholder"},
    {"missing_materials_key", R"({"description": "x", "pure_volume": 0.01})", false, 0, 0, 0, -1, "no \"materials\""},
    {"malformed_json_cut_off", R"({"description": "a chair", "materials": [{"name": "wood", "dens)", false, 0, 0, 0,
     -1, "no JSON"},
    {"empty_answer", "   \n", false, 0, 0, 0, -1, "empty"},
    {"refusal_prose", "I'm sorry, I can't help with identifying materials in this image.", false, 0, 0, 0, -1,
     "no JSON"},
    {"huge_input", std::string(2u << 20, 'a'), false, 0, 0, 0, -1, "bytes"},
    {"deeply_nested_json", Repeat("[", 100000) + Repeat("]", 100000), false, 0, 0, 0, -1, "no"},
    {"many_braces_in_prose", Repeat("{ not json } ", 20000), false, 0, 0, 0, -1, "no JSON"},
    {"density_in_gpa",
     R"({"description": "x", "materials": [{"name": "steel", "density": "200 GPa"}], "pure_volume": 0.01})", false, 0,
     0, 0, -1, "unit"},
};

INSTANTIATE_TEST_SUITE_P(Variants, VlmAnswerParse, ::testing::ValuesIn(kAnswerCases),
                         [](const auto& info) { return std::string(info.param.label); });

TEST(VlmAnswerParser, KeepsOptionalPropertiesAndConvertsShoreD) {
  const ParseResult result = ParseMaterialsAnswer(
      R"({"description": "x", "materials": [{"name": "rubber", "density_kg_m3": [1100, 1200],
          "youngs_modulus_gpa": "2-10 MPa", "hardness": "50-60 Shore A", "friction": [0.6, 0.9]},
          {"name": "abs", "density_kg_m3": [1020, 1080], "hardness": "75-80 Shore D", "friction": null}],
          "pure_volume_m3": 0.0002})");
  ASSERT_TRUE(result.ok) << result.reason;
  const Material& rubber = result.answer.materials[0];
  ASSERT_TRUE(rubber.youngs_modulus_gpa);
  EXPECT_NEAR(rubber.youngs_modulus_gpa->low, 0.002, 1e-12);
  ASSERT_TRUE(rubber.hardness_shore);
  EXPECT_EQ(*rubber.hardness_shore, (Range{50, 60}));
  ASSERT_TRUE(rubber.friction);
  EXPECT_EQ(*rubber.friction, (Range{0.6, 0.9}));
  const Material& abs = result.answer.materials[1];
  EXPECT_EQ(*abs.hardness_shore, (Range{175, 180}));
  EXPECT_FALSE(abs.friction);
}

TEST(VlmAnswerParser, ThicknessInMetresWithTheUnitFromTheKey) {
  const ParseResult result = ParseMaterialsAnswer(
      R"json({"description": "x", "materials": [
          {"name": "steel", "density_kg_m3": [7800, 8000], "thickness_m": [0.001, 0.002]},
          {"name": "wood", "density_kg_m3": [600, 800], "thickness (cm)": "1-4"},
          {"name": "foam", "density_kg_m3": [20, 40], "thickness_mm": 50},
          {"name": "fabric", "density_kg_m3": [300, 500], "thickness": "0.1-0.2"},
          {"name": "glass", "density_kg_m3": [2400, 2600], "thickness": 0.4},
          {"name": "rubber", "density_kg_m3": [1100, 1200]}],
          "pure_volume_m3": 0.001})json");
  ASSERT_TRUE(result.ok) << result.reason;
  const auto& m = result.answer.materials;
  ASSERT_EQ(m.size(), 6u);
  auto expect_range = [](const Material& material, double low, double high) {
    SCOPED_TRACE(material.name);
    ASSERT_TRUE(material.thickness_m);
    EXPECT_NEAR(material.thickness_m->low, low, 1e-12);
    EXPECT_NEAR(material.thickness_m->high, high, 1e-12);
  };
  expect_range(m[0], 0.001, 0.002);  // thickness_m: metres
  expect_range(m[1], 0.01, 0.04);    // unit in the key
  expect_range(m[2], 0.05, 0.05);
  expect_range(m[3], 0.001, 0.002);  // no unit anywhere: centimetres, with a warning
  expect_range(m[4], 0.004, 0.004);
  EXPECT_FALSE(m[5].thickness_m);
  EXPECT_NE(std::find_if(result.warnings.begin(), result.warnings.end(),
                         [](const std::string& w) { return w.find("centimetres") != std::string::npos; }),
            result.warnings.end());
}

TEST(VlmMaterialsJson, ThicknessRoundTripsAndIsOptional) {
  MaterialsDocument document;
  Material steel;
  steel.name = "steel";
  steel.density_kg_m3 = {7800, 8000};
  steel.thickness_m = Range{0.001, 0.002};
  Material wood;
  wood.name = "wood";
  wood.density_kg_m3 = {600, 800};
  document.answer.materials = {steel, wood};
  const std::string text = MaterialsDocumentToJson(document);
  EXPECT_NE(text.find("\"thickness_m\": [0.001, 0.002]"), std::string::npos) << text;
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("pugs_thickness_" + std::to_string(::getpid()) + ".json");
  WriteTextAtomically(path, text);
  const MaterialsDocument read = ReadMaterialsDocument(path);
  std::filesystem::remove(path);
  ASSERT_EQ(read.answer.materials.size(), 2u);
  EXPECT_EQ(read.answer.materials[0].thickness_m, (Range{0.001, 0.002}));
  EXPECT_FALSE(read.answer.materials[1].thickness_m);
}

TEST(VlmAnswerParser, BadOptionalPropertyIsDroppedWithAWarning) {
  const ParseResult result = ParseMaterialsAnswer(
      R"({"description": "x", "materials": [{"name": "steel", "density": "7800-8000", "friction": "-1"}], "pure_volume": 0.01})");
  ASSERT_TRUE(result.ok);
  EXPECT_FALSE(result.answer.materials[0].friction);
  ASSERT_FALSE(result.warnings.empty());
}

TEST(VlmAnswerParser, RequiredPureVolumeRejectsAnAnswerWithout) {
  ParseOptions options;
  options.require_pure_volume = true;
  const ParseResult result = ParseMaterialsAnswer(R"({"description": "x", "materials": [{"name": "wood", "density": "600-800"}]})", options);
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.reason.find("no pure volume"), std::string::npos);
}

TEST(VlmAnswerParser, KeepsAtMostMaxMaterials) {
  std::string text = R"({"description": "x", "pure_volume": 0.01, "materials": [)";
  for (int i = 0; i < 12; ++i) text += std::string(i ? "," : "") + R"({"name": "m)" + std::string(1, char('a' + i)) + R"(", "density": "1000"})";
  text += "]}";
  const ParseResult result = ParseMaterialsAnswer(text);
  ASSERT_TRUE(result.ok) << result.reason;
  EXPECT_EQ(result.answer.materials.size(), 8u);
}

TEST(VlmAnswerParser, KeepsTheEmbeddedProvenanceString) {
  const ParseResult result = ParseMaterialsAnswer(
      R"({"provenance": "hand-written reference answer; NOT a model output", "materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": 0.001})");
  ASSERT_TRUE(result.ok);
  EXPECT_EQ(result.embedded_provenance, "hand-written reference answer; NOT a model output");
}

// Token soup from a fixed seed: whatever comes in, the parser answers (accepts or gives a
// one-line reason) and never throws or crashes.
TEST(VlmAnswerParser, NeverThrowsOnRandomInput) {
  const std::vector<std::string> tokens = {
      "{", "}", "[", "]", ":", ",", "\"", "\"materials\"", "\"name\"", "\"wood\"", "\"density\"",
      "\"pure_volume\"", "600", "-800", "1e308", "-0", "0.02", "NaN", "null", "true", "```json\n", "```",
      "(steel: ", ")", ";", "\n", " to ", "\xE2\x80\x93", "\xC2\xB3", "\xFF\xFE", "kg/m^3", "g/cm3", "Shore D",
      "\\", "\\u0000", "material 1", "e", "x 10^", "^-", "//", "/*"};
  std::mt19937 random(12345);
  for (int iteration = 0; iteration < 3000; ++iteration) {
    std::string text;
    const int length = 1 + static_cast<int>(random() % 60);
    for (int i = 0; i < length; ++i) text += tokens[random() % tokens.size()];
    ParseResult result;
    ASSERT_NO_THROW(result = ParseMaterialsAnswer(text)) << text;
    if (!result.ok) {
      EXPECT_FALSE(result.reason.empty()) << text;
      EXPECT_EQ(result.reason.find('\n'), std::string::npos) << text;
    } else {
      EXPECT_FALSE(result.answer.materials.empty());
      for (const Material& m : result.answer.materials) {
        EXPECT_GT(m.density_kg_m3.low, 0.0);
        EXPECT_LE(m.density_kg_m3.low, m.density_kg_m3.high);
      }
    }
  }
}

// The one reader of candidate materials (ReadMaterialsAnswer, used by pugs_clip,
// pugs_propagate, pugs_volume and pugs_capture): a materials.json is checked field by field,
// anything else is an answer read as pugs_vlm --response reads it.
TEST(VlmMaterialsJson, ReadMaterialsAnswerChecksDocumentsAndParsesBareAnswers) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("pugs_read_answer_" + std::to_string(::getpid()) + ".json");
  auto refusal = [&](const std::string& text) {
    WriteTextAtomically(path, text);
    try {
      ReadMaterialsAnswer(path);
    } catch (const DataError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string head = R"({"format": "pugs.materials/1", "provenance": {}, )";
  // Every refusal names the file and the field.
  EXPECT_NE(
      refusal(head + R"("materials": [{"name": "a", "density_kg_m3": [900, 800]}]})").find("low <= high"),
      std::string::npos);
  EXPECT_NE(refusal(head + R"("materials": [{"name": "a", "density_kg_m3": [0, 800]}]})").find("0 < low"),
            std::string::npos);
  EXPECT_NE(
      refusal(head + R"("materials": [{"name": "a", "density_kg_m3": [1, 2], "thickness_m": [-1, 2]}]})")
          .find("materials[0].thickness_m"),
      std::string::npos);
  EXPECT_NE(refusal(head + R"("materials": [{"name": "a", "density_kg_m3": [1, 2]}], "pure_volume_m3": -1})")
                .find("pure_volume_m3 must be a positive number"),
            std::string::npos);
  EXPECT_NE(refusal(head + R"("materials": []})").find("\"materials\" is empty"), std::string::npos);
  std::string nine = head + R"("materials": [)";
  for (int k = 0; k < 9; ++k)
    nine +=
        std::string(k ? ", " : "") + R"({"name": "m)" + std::to_string(k) + R"(", "density_kg_m3": [1, 2]})";
  EXPECT_NE(refusal(nine + "]}").find("at most 8"), std::string::npos);
  EXPECT_NE(
      refusal(
          R"({"format": "pugs.materials/9", "provenance": {}, "materials": [{"name": "a", "density_kg_m3": [1, 2]}]})")
          .find("not a pugs.materials/1 file"),
      std::string::npos);
  EXPECT_NE(refusal(R"({"format": "pugs.materials/1", "materials": [)").find("not valid JSON"),
            std::string::npos);
  EXPECT_NE(refusal("[1, 2, 3]").find("no \"materials\" array"), std::string::npos);
  EXPECT_NE(refusal(head + R"("materials": [{"name": "a", "density_kg_m3": [2, 1]}]})")
                .find(path.filename().string()),
            std::string::npos);
  EXPECT_EQ(refusal(head + R"("materials": [{"name": "a", "density_kg_m3": [1, 2]}]})"), "accepted");

  // A bare answer: as pugs_vlm --response (units converted, a high-low range swapped).
  WriteTextAtomically(
      path, R"({"description": "a stool", "materials": [{"name": "Wood", "density": "0.8-0.6 g/cm^3",
                                "thickness_m": [0.02, 0.03]}], "pure_volume_m3": 0.002})");
  const MaterialsAnswer bare = ReadMaterialsAnswer(path);
  ASSERT_EQ(bare.materials.size(), 1u);
  EXPECT_EQ(bare.materials[0].name, "wood");
  EXPECT_NEAR(bare.materials[0].density_kg_m3.low, 600.0, 1e-9);
  EXPECT_NEAR(bare.materials[0].density_kg_m3.high, 800.0, 1e-9);
  EXPECT_EQ(bare.materials[0].thickness_m, (Range{0.02, 0.03}));
  ASSERT_TRUE(bare.pure_volume_m3.has_value());
  EXPECT_DOUBLE_EQ(*bare.pure_volume_m3, 0.002);
  // ... and a model's reply with prose around the JSON.
  WriteTextAtomically(path,
                      "Here it is:\n```json\n{\"materials\": [{\"name\": \"steel\", \"density\": \"7800-8000 "
                      "kg/m3\"}]}\n```\n");
  EXPECT_EQ(ReadMaterialsAnswer(path).materials.at(0).name, "steel");
  // The same document through both readers gives the same answer.
  MaterialsDocument document;
  document.answer = bare;
  WriteTextAtomically(path, MaterialsDocumentToJson(document));
  const MaterialsAnswer again = ReadMaterialsAnswer(path);
  EXPECT_EQ(again.materials[0].density_kg_m3, bare.materials[0].density_kg_m3);
  EXPECT_EQ(again.materials[0].thickness_m, bare.materials[0].thickness_m);
  EXPECT_EQ(again.pure_volume_m3, bare.pure_volume_m3);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace pugs::vlm
