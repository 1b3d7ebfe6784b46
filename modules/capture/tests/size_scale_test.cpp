// The language-model size fallback: the rule against numbers worked out by hand, and reading
// the size from a raw answer and from a materials.json.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <unistd.h>

#include "pugs/capture/size_scale.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::capture {
namespace {

TEST(SizeScale, OneEdgeIsItsRatioWithTheFloorUncertainty) {
  vlm::ObjectSize size;
  size.height_m = vlm::Range{0.16, 0.16};
  const SizeScale s = ScaleFromObjectSize(size, {0.4, 0.2, 0.2}, "answer.json");
  EXPECT_NEAR(s.metres_per_unit, 0.4, 1e-12);
  EXPECT_NEAR(s.relative_uncertainty, 0.1, 1e-12);  // a single number: the 10 % floor
  ASSERT_EQ(s.terms.size(), 1u);
  EXPECT_EQ(s.terms[0].edge, "height");
  EXPECT_NE(s.detail.find("height 0.16-0.16 m"), std::string::npos) << s.detail;
}

TEST(SizeScale, WeightedGeometricMeanAndSpread) {
  // Height 0.15-0.25 (mid 0.2, u = 0.25) over 0.5 units: 0.4 m/unit. Width 0.095-0.105
  // (mid 0.1, u = 0.05 -> floor 0.1) over 0.2 units: 0.5 m/unit. Weights 16 and 100.
  vlm::ObjectSize size;
  size.height_m = vlm::Range{0.15, 0.25};
  size.width_m = vlm::Range{0.095, 0.105};
  const SizeScale s = ScaleFromObjectSize(size, {0.5, 0.2, 0.1}, "a");
  const double w1 = 16, w2 = 100;
  const double log_s = (w1 * std::log(0.4) + w2 * std::log(0.5)) / (w1 + w2);
  EXPECT_NEAR(s.metres_per_unit, std::exp(log_s), 1e-12);
  const double combined = std::sqrt(2 / (w1 + w2));  // the edges' RMS uncertainty (correlated errors)
  const double spread = std::sqrt((w1 * std::pow(std::log(0.4) - log_s, 2) + w2 * std::pow(std::log(0.5) - log_s, 2)) / (w1 + w2));
  EXPECT_NEAR(s.relative_uncertainty, std::max(combined, spread), 1e-12);
  // The largest edge compares with the largest measured extent.
  vlm::ObjectSize largest;
  largest.largest_m = vlm::Range{0.3, 0.3};
  EXPECT_NEAR(ScaleFromObjectSize(largest, {0.5, 0.6, 0.1}, "a").metres_per_unit, 0.5, 1e-12);
}

TEST(SizeScale, MissingSizeIsAClearError) {
  try {
    ScaleFromObjectSize(std::nullopt, {1, 1, 1}, "answer.json");
    FAIL() << "no error";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("answer.json: the answer gives no object size (object_size_m)"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ScaleFromObjectSize(vlm::ObjectSize{}, {1, 1, 1}, "a"), DataError);
  vlm::ObjectSize size;
  size.width_m = vlm::Range{0.1, 0.1};
  EXPECT_THROW(ScaleFromObjectSize(size, {1, 0, 0}, "a"), DataError);  // no hull width
}

TEST(SizeScale, ReadsRawAnswersAndMaterialsJson) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("pugs_size_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  WriteTextAtomically(dir / "raw.txt", "Here you go:\n```json\n{\"description\": \"mug\", \"materials\": [{\"name\": "
                                       "\"ceramic\", \"density_kg_m3\": [2000, 2400]}], \"pure_volume_m3\": 0.0002, "
                                       "\"object_size_m\": {\"height\": \"9-10 cm\", \"width\": [0.11, 0.12]}}\n```\n");
  auto size = ReadAnswerObjectSize(dir / "raw.txt");
  ASSERT_TRUE(size);
  ASSERT_TRUE(size->height_m);
  EXPECT_NEAR(size->height_m->low, 0.09, 1e-12);
  EXPECT_NEAR(size->height_m->high, 0.10, 1e-12);
  EXPECT_NEAR(size->width_m->high, 0.12, 1e-12);
  EXPECT_FALSE(size->depth_m);
  WriteTextAtomically(dir / "materials.json", R"({"format": "pugs.materials/1", "description": "mug",
    "materials": [{"name": "ceramic", "density_kg_m3": [2000, 2400]}], "pure_volume_m3": 0.0002,
    "object_size_m": {"height": [0.09, 0.1], "width": null, "depth": null, "largest": null}, "provenance": {}})");
  size = ReadAnswerObjectSize(dir / "materials.json");
  ASSERT_TRUE(size);
  EXPECT_NEAR(size->height_m->high, 0.1, 1e-12);
  EXPECT_FALSE(size->width_m);
  WriteTextAtomically(dir / "bad.txt", "no json here");
  EXPECT_THROW(ReadAnswerObjectSize(dir / "bad.txt"), DataError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs::capture
