// The batch workflow and the one-object driver: a Snakemake dry run over a copy of the real
// ABO-500 layout (tests/data/abo500_layout, two fake scenes) and over the shipped samples must
// resolve every rule for every scene, and scripts/pugs_run.sh must refuse bad options and data
// with the documented exit codes before running anything.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <map>
#include <regex>
#include <sstream>

#include "../modules/io/tests/test_util.h"

namespace {

using pugs::io::testing::ReadBytes;
using pugs::io::testing::TempDir;

struct Result {
  int exit_code = -1;
  std::string output;  ///< stdout and stderr together.
};

Result RunShell(const std::string& command, const TempDir& dir) {
  const std::string log = (dir / "output.txt").string();
  const int status = std::system((command + " > " + log + " 2>&1").c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ReadBytes(log)};
}

// The "Job stats" table of a Snakemake 7 dry run: rule name -> job count.
std::map<std::string, int> JobCounts(const std::string& output) {
  std::map<std::string, int> counts;
  const auto table = output.find("Job stats:");
  if (table == std::string::npos) return counts;
  std::istringstream lines(output.substr(table));
  std::string line;
  const std::regex row(R"(^(\w+)\s+(\d+)\s+\d+\s+\d+\s*$)");
  std::smatch match;
  while (std::getline(lines, line)) {
    if (line.empty() && !counts.empty()) break;
    if (std::regex_match(line, match, row)) counts[match[1]] = std::stoi(match[2]);
  }
  return counts;
}

std::string DryRun(const std::string& dataset, const TempDir& dir, const std::string& extra = "") {
  return "snakemake -n -j 2 -s " + std::string(PUGS_SOURCE_DIR) + "/workflow/Snakefile -d " + dir.path().string() +
         " --config dataset=" + dataset + " out=" + (dir / "out").string() + " " + extra;
}

const char* kStageRules[] = {"reconstruct", "masks", "region_features", "vlm", "sources",
                             "clip",        "propagate", "volume"};

TEST(Workflow, DryRunOnTheAbo500LayoutResolvesEveryRule) {
  TempDir dir("workflow_abo");
  // The real ABO-500 has no reference answers: the language model is asked (answers=vlm).
  const Result r = RunShell(DryRun(std::string(PUGS_SOURCE_DIR) + "/tests/data/abo500_layout", dir, "answers=vlm"), dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto counts = JobCounts(r.output);
  for (const char* rule : kStageRules) EXPECT_EQ(counts.count(rule) ? counts.at(rule) : 0, 2) << rule << "\n" << r.output;
  EXPECT_EQ(counts.count("evaluate") ? counts.at("evaluate") : 0, 1) << r.output;
  EXPECT_EQ(counts.count("total") ? counts.at("total") : 0, 18) << r.output;
  // Scene ids keep the ABO-500 form <ASIN>_<marketplace>.
  EXPECT_NE(r.output.find("B075X4N3KC_ATVPDKIKX0DER/reconstruct"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "out")) << "a dry run must write nothing";
}

TEST(Workflow, DryRunOnTheShippedSamplesUsesTheirReferenceAnswers) {
  TempDir dir("workflow_samples");
  const Result r = RunShell(DryRun(std::string(PUGS_SOURCE_DIR) + "/samples", dir, "-p"), dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto counts = JobCounts(r.output);
  for (const char* rule : kStageRules) EXPECT_EQ(counts.count(rule) ? counts.at(rule) : 0, 3) << rule;
  EXPECT_NE(r.output.find("--response " + std::string(PUGS_SOURCE_DIR) +
                          "/samples/scenes/pugs_stool_0002/reference_answer.json"),
            std::string::npos)
      << r.output;
}

TEST(Workflow, AblationWithoutRegionFeaturesSkipsMasksAndUsesKnn) {
  TempDir dir("workflow_ablation");
  const Result r =
      RunShell(DryRun(std::string(PUGS_SOURCE_DIR) + "/samples", dir, "region_features=false -p"), dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto counts = JobCounts(r.output);
  EXPECT_EQ(counts.count("masks"), 0u) << r.output;
  EXPECT_EQ(counts.count("region_features"), 0u) << r.output;
  EXPECT_EQ(counts.at("propagate"), 3);
  EXPECT_NE(r.output.find("--method knn"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pugs_stool_0002/reconstruct/gaussians.pcd"), std::string::npos) << r.output;
}

TEST(Workflow, MissingDatasetIsAClearError) {
  TempDir dir("workflow_missing");
  const Result r = RunShell(DryRun((dir / "nowhere").string(), dir), dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("ABO-500 layout"), std::string::npos) << r.output;
}

std::string RunScript(const std::string& args) {
  return "bash " + std::string(PUGS_SOURCE_DIR) + "/scripts/pugs_run.sh " + args;
}

TEST(PugsRun, RefusesBadOptionsWithExitTwo) {
  TempDir dir("pugs_run_options");
  const std::string scene = std::string(PUGS_SOURCE_DIR) + "/samples/scenes/pugs_mug_0001";
  const std::string out = (dir / "out").string();
  for (const std::string& args :
       {std::string(""), scene, "--method nearest " + scene + " " + out,
        "--iterations many " + scene + " " + out, "--alpha-loss-form soft " + scene + " " + out,
        "--geometry-from late " + scene + " " + out, "--downscale 0 " + scene + " " + out,
        "--downscale half " + scene + " " + out, "--metric maybe " + scene + " " + out,
        "--support-plane down " + scene + " " + out, "--clip-max-views some " + scene + " " + out,
        "--frobnicate " + scene + " " + out}) {
    const Result r = RunShell(RunScript(args), dir);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_NE(r.output.find("pugs_run.sh: "), std::string::npos) << r.output;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

TEST(PugsRun, RefusesBadDataWithExitOne) {
  TempDir dir("pugs_run_data");
  const std::string out = (dir / "out").string();
  Result r = RunShell(RunScript((dir / "no_scene").string() + " " + out), dir);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("no such scene folder"), std::string::npos) << r.output;
  r = RunShell(RunScript(std::string(PUGS_SOURCE_DIR) + "/samples/scenes/pugs_mug_0001 " + out + " --answer " +
                    (dir / "missing.json").string()),
          dir);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("missing.json"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

TEST(PugsRun, HelpDescribesEveryOption) {
  TempDir dir("pugs_run_help");
  const Result r = RunShell(RunScript("--help"), dir);
  EXPECT_EQ(r.exit_code, 0);
  for (const char* option : {"--bin", "--answer", "--vlm", "--clip-image-encoder", "--part-labels",
                             "--method", "--no-region-features", "--iterations", "--downscale",
                             "--alpha-loss-form", "--geometry-from", "--metric", "--threads", "--force"})
    EXPECT_NE(r.output.find(option), std::string::npos) << option;
}

}  // namespace
