#include "pugs/core/app.h"

#include <gtest/gtest.h>

#include <fstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"

namespace pugs {
namespace {

struct ToyOptions {
  double leaf = 0.01;  ///< Voxel size.
  int count = 3;
  bool Check() const {
    PUGS_CHECK_OPTION_GT(leaf, 0.0);
    PUGS_CHECK_OPTION_GE(count, 1);
    return true;
  }
};

int RunToy(std::vector<std::string> args, ToyOptions* options,
           const std::function<void()>& body = [] {}) {
  App app({"pugs_toy", "A toy.", "pugs_toy INPUT [options]", "pugs_toy in.pcd -leaf 0.1"});
  std::string input;
  app.cli().add_option("input", input, "Input file")->required();
  app.cli().add_option("--leaf", options->leaf, "Leaf size");
  app.cli().add_option("--count", options->count, "Count");
  args.insert(args.begin(), "pugs_toy");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return app.Run(static_cast<int>(argv.size()), argv.data(), [&] {
    CheckOptions(*options);
    body();
  });
}

TEST(App, AcceptsPclStyleSingleDashLongOptionsAndNegativeNumbers) {
  ToyOptions options;
  EXPECT_EQ(RunToy({"in.pcd", "-leaf", "0.5", "--count", "7"}, &options), 0);
  EXPECT_DOUBLE_EQ(options.leaf, 0.5);
  EXPECT_EQ(options.count, 7);
  ToyOptions negative;
  EXPECT_EQ(RunToy({"in.pcd", "-leaf", "-0.5"}, &negative), 2);  // parsed, then Check() fails
  EXPECT_DOUBLE_EQ(negative.leaf, -0.5);
}

TEST(App, ExitCodesFollowTheErrorTiers) {
  ToyOptions options;  // a failed conversion may leave a field changed: reset before each run
  EXPECT_EQ(RunToy({}, &options), 2);                               // missing positional
  EXPECT_EQ(RunToy({"in.pcd", "--nope"}, &options), 2);             // unknown option
  EXPECT_EQ(RunToy({"in.pcd", "--count", "many"}, &options), 2);    // not a number
  options = ToyOptions();
  EXPECT_EQ(RunToy({"in.pcd"}, &options, [] { throw DataError("in.pcd", "bad"); }), 1);
  EXPECT_EQ(RunToy({"in.pcd"}, &options, [] { throw std::runtime_error("boom"); }), 1);
  EXPECT_EQ(RunToy({"in.pcd"}, &options, [] { throw OptionError("bad combination"); }), 2);
  EXPECT_EQ(RunToy({"--help"}, &options), 0);
  EXPECT_EQ(RunToy({"--version"}, &options), 0);
}

TEST(App, HelpMarkdownListsEveryOptionWithDefault) {
  App app({"pugs_toy", "A toy.", "pugs_toy INPUT [options]", "pugs_toy in.pcd"});
  double leaf = 0.25;
  app.cli().add_option("--leaf", leaf, "Leaf size");
  const std::string md = app.HelpMarkdown();
  EXPECT_NE(md.find("### `pugs_toy`"), std::string::npos);
  EXPECT_NE(md.find("`--leaf` | Leaf size | `0.25`"), std::string::npos);
  EXPECT_NE(md.find("--threads"), std::string::npos);
}

TEST(AtomicFile, FailedWriteKeepsPreviousContentAndLeavesNoTemporary) {
  const auto dir = std::filesystem::temp_directory_path() / "pugs_atomic_test";
  std::filesystem::remove_all(dir);
  const auto path = dir / "out.txt";
  WriteTextAtomically(path, "first");
  EXPECT_EQ(ReadTextFile(path), "first");
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](const std::filesystem::path& tmp) {
                                     std::ofstream(tmp) << "partial";
                                     throw DataError(tmp, "simulated failure");
                                   }),
               DataError);
  EXPECT_EQ(ReadTextFile(path), "first");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1);
  WriteTextAtomically(path, "second");
  EXPECT_EQ(ReadTextFile(path), "second");
  EXPECT_THROW(ReadTextFile(dir / "missing.txt"), DataError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs

namespace pugs {
namespace {

TEST(ProgressReporter, PlainLinesWhenNotATtyAndTimingLines) {
  ::testing::internal::CaptureStderr();
  {
    ProgressReporter progress("training", 10, /*plain_interval_s=*/0.0);
    for (std::size_t i = 1; i <= 10; ++i) progress.Update(i, "loss 0.1");
  }
  TicToc timer;
  timer.LogDone(81234, "points");
  const std::string err = ::testing::internal::GetCapturedStderr();
  // ctest's stderr is not a TTY: one plain line per update, no carriage returns.
  EXPECT_EQ(err.find('\r'), std::string::npos);
  EXPECT_NE(err.find("training 5/10 (50%) loss 0.1"), std::string::npos) << err;
  EXPECT_NE(err.find("training 10/10 (100%)"), std::string::npos) << err;
  EXPECT_NE(err.find(" ms : 81234 points]"), std::string::npos) << err;
  EXPECT_NE(err.find("  [done, "), std::string::npos) << err;
}

TEST(ProgressReporter, QuietPrintsNothing) {
  SetVerbosity(Verbosity::kQuiet);
  ::testing::internal::CaptureStderr();
  {
    ProgressReporter progress("x", 3, 0.0);
    progress.Update(3);
    LogInfo("hidden");
  }
  const std::string err = ::testing::internal::GetCapturedStderr();
  SetVerbosity(Verbosity::kNormal);
  EXPECT_TRUE(err.empty()) << err;
}

}  // namespace
}  // namespace pugs
