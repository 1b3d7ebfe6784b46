#include "pugs/eval/metrics.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>

#include "pugs/core/error.h"
#include "pugs/eval/report.h"
#include "pugs/io/scene.h"

namespace pugs::eval {
namespace {

struct TempDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() / ("pugs_eval_" + std::to_string(::getpid()));
  TempDir() {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
};

void Write(const std::filesystem::path& p, const std::string& text) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

// Hand-computed fixture: three objects, one looked up by its ABO-500 ASIN prefix.
TEST(EvalMetrics, ReproduceHandComputedValuesExactly) {
  TempDir dir;
  Write(dir.path / "pred.json", R"({"a": [1, 3], "b": 0.5, "B0001_ATVPDKIKX0DER": {"low": 10, "high": 14}})");
  Write(dir.path / "truth.json", R"({"a": 4, "b": 1, "B0001": 10, "unused": 7})");
  const auto predictions = LoadPredictions(dir.path / "pred.json");
  const auto truth = LoadGroundTruth(dir.path / "truth.json");
  std::vector<ObjectResult> results;
  for (const auto& [id, range] : predictions) results.push_back(Score(id, range, *io::FindMassKg(truth, id)));
  const Summary s = Summarise(results);
  ASSERT_EQ(s.count, 3u);
  // p = 2, 0.5, 12 against g = 4, 1, 10.
  EXPECT_DOUBLE_EQ(s.ade, (2.0 + 0.5 + 2.0) / 3.0);
  EXPECT_DOUBLE_EQ(s.alde, (std::log(2.0) + std::log(2.0) + std::log(1.2)) / 3.0);  // natural log
  EXPECT_NEAR(s.ape, (0.5 + 0.5 + 0.2) / 3.0, 1e-15);
  EXPECT_NEAR(s.mnre, (0.5 + 0.5 + 10.0 / 12.0) / 3.0, 1e-15);  // mean of min(p/g, g/p)
  EXPECT_NEAR(s.alde, 0.5228720, 1e-7);  // (2 ln 2 + ln 1.2) / 3
  EXPECT_NEAR(s.mnre, 11.0 / 18.0, 1e-15);
}

TEST(EvalMetrics, ScoreRejectsNonPositiveValues) {
  EXPECT_THROW(Score("x", {0, 0}, 1.0), std::invalid_argument);
  EXPECT_THROW(Score("x", {1, 2}, 0.0), std::invalid_argument);
  EXPECT_DOUBLE_EQ(Score("x", {2, 2}, 2.0).min_ratio, 1.0);
}

TEST(EvalMetrics, ReportsFolderAndDatasetRoot) {
  TempDir dir;
  Write(dir.path / "runs" / "s1" / "report.json", R"({"id": "s1", "mass_kg": [1, 2]})");
  Write(dir.path / "runs" / "s2" / "report.json", R"({"id": "s2", "mass_kg": {"low": 3, "high": 5}})");
  const auto predictions = LoadPredictions(dir.path / "runs");
  ASSERT_EQ(predictions.size(), 2u);
  EXPECT_DOUBLE_EQ(predictions.at("s2").Midpoint(), 4.0);
  std::filesystem::create_directories(dir.path / "data" / "scenes" / "s1");
  Write(dir.path / "data" / "filtered_product_weights.json", R"({"s1": 1.5})");
  EXPECT_DOUBLE_EQ(LoadGroundTruth(dir.path / "data").at("s1"), 1.5);
  // A report without a mass in kg (pugs_volume writes mass_kg null) is named, and why.
  Write(dir.path / "runs" / "s3" / "report.json", R"({"id": "s3", "mass_kg": null})");
  try {
    LoadPredictions(dir.path / "runs");
    ADD_FAILURE() << "null mass accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("s3/report.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("mass_kg is null"), std::string::npos) << e.what();
  }
}

TEST(EvalMetrics, BadInputsNameTheFile) {
  TempDir dir;
  const std::vector<std::string> bad = {R"([1, 2])", R"({"a": "heavy"})", R"({"a": [3, 1]})", R"({"a": [1, 2, 3]})",
                                        R"({)", R"({})"};
  for (const auto& text : bad) {
    Write(dir.path / "p.json", text);
    try {
      LoadPredictions(dir.path / "p.json");
      ADD_FAILURE() << text << " accepted";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find("p.json"), std::string::npos) << e.what();
    }
  }
  Write(dir.path / "t.json", R"({"a": -2})");
  EXPECT_THROW(LoadGroundTruth(dir.path / "t.json"), DataError);
  std::filesystem::create_directories(dir.path / "empty");
  EXPECT_THROW(LoadPredictions(dir.path / "empty"), DataError);
}

TEST(EvalReport, TablesInThePaperLayout) {
  std::vector<ObjectResult> results = {Score("a,b", {1, 3}, 4.0)};
  const std::string csv = PerObjectCsv(results);
  EXPECT_NE(csv.find("\"a,b\",1,3,2,4,2,"), std::string::npos) << csv;
  RunSummary run{"PUGS", "pred.json", Summarise(results), 0};
  const std::string md = SummaryMarkdown({run});
  EXPECT_NE(md.find("| method | objects | ADE (kg) ↓ | ALDE ↓ | APE ↓ | MnRE ↑ |"), std::string::npos);
  EXPECT_NE(md.find("| PUGS | 1 | 2.000 | 0.693 | 0.500 | 0.500 |"), std::string::npos) << md;
  EXPECT_NE(SummaryJson({run}).find("\"MnRE\": 0.5"), std::string::npos);
}

}  // namespace
}  // namespace pugs::eval
