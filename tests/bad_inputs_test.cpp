// The bad-input corpus (tests/bad_inputs/, issue 12): every malformed file of cases.json is
// given to the app its case names, which must exit with the expected code, print exactly one
// line on stderr (run with -q) holding the expected fragment (and the input's file name for
// data errors), and leave nothing at all in its output folder. See docs/reliability.md.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <set>
#include <string>
#include <vector>

#include "../modules/io/tests/test_util.h"

namespace {

namespace fs = std::filesystem;
using pugs::io::testing::ReadBytes;
using pugs::io::testing::TempDir;

struct BadInputCase {
  std::string name, input, message;
  std::vector<std::string> args;
  int exit_code = 0;
  bool names_input = true;
};

const fs::path& CorpusDir() {
  static const fs::path dir = fs::path(PUGS_SOURCE_DIR) / "tests" / "bad_inputs";
  return dir;
}

std::vector<BadInputCase> LoadCases() {
  std::ifstream in(CorpusDir() / "cases.json");
  const nlohmann::json doc = nlohmann::json::parse(in);
  std::vector<BadInputCase> cases;
  for (const auto& c : doc.at("cases")) {
    BadInputCase bad;
    bad.name = c.at("name").get<std::string>();
    bad.input = c.at("input").get<std::string>();
    bad.args = c.at("args").get<std::vector<std::string>>();
    bad.exit_code = c.at("exit").get<int>();
    bad.message = c.at("message").get<std::string>();
    bad.names_input = c.value("names_input", true);
    cases.push_back(bad);
  }
  return cases;
}

std::string Substitute(std::string arg, const std::string& key, const std::string& value) {
  for (auto at = arg.find(key); at != std::string::npos; at = arg.find(key, at + value.size()))
    arg.replace(at, key.size(), value);
  return arg;
}

struct Outcome {
  int exit_code = -1;
  std::string err;
};

// fork/exec (no shell: paths are passed verbatim), stderr to a file, stdout discarded.
Outcome RunApp(const std::vector<std::string>& argv, const fs::path& err_file, const fs::path& cwd) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int err = open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null = open("/dev/null", O_WRONLY);
    if (err < 0 || null < 0 || dup2(err, 2) < 0 || dup2(null, 1) < 0 || chdir(cwd.c_str()) != 0) _exit(127);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  Outcome outcome;
  outcome.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  outcome.err = ReadBytes(err_file);
  return outcome;
}

class BadInput : public ::testing::TestWithParam<BadInputCase> {};

TEST_P(BadInput, ExitCodeMessageAndNoOutput) {
  const BadInputCase& c = GetParam();
  TempDir dir("bad_input_" + c.name);
  const fs::path out = dir / "out";  // the app's output folder: must stay empty
  const fs::path work = dir / "work";  // its working folder (a stray relative write shows up here)
  fs::create_directories(out);
  fs::create_directories(work);
  const fs::path input = CorpusDir() / c.input;
  std::vector<std::string> argv;
  for (const auto& a : c.args) {
    std::string arg = Substitute(a, "{in}", input.string());
    arg = Substitute(arg, "{out}", out.string());
    arg = Substitute(arg, "{good}", (CorpusDir() / "good").string());
    arg = Substitute(arg, "{samples}", (fs::path(PUGS_SOURCE_DIR) / "samples").string());
    argv.push_back(arg);
  }
  ASSERT_FALSE(argv.empty());
  const fs::path app = fs::path(PUGS_BINARY_DIR) / "bin" / argv[0];
  if (!fs::exists(app)) GTEST_SKIP() << app << " is not built";
  argv[0] = app.string();
  argv.insert(argv.begin() + 1, "-q");  // only the error line
  const Outcome r = RunApp(argv, dir / "stderr.txt", work);

  EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
  EXPECT_NE(r.err.find(c.message), std::string::npos) << "expected '" << c.message << "' in:\n" << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "expected one error line, got:\n" << r.err;
  if (c.names_input) {
    EXPECT_NE(r.err.find(input.filename().string()), std::string::npos) << "error does not name the input:\n" << r.err;
  }
  for (const fs::path& folder : {out, work})
    for (const auto& entry : fs::recursive_directory_iterator(folder))
      ADD_FAILURE() << c.name << " left " << entry.path();
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadInput, ::testing::ValuesIn(LoadCases()),
                         [](const ::testing::TestParamInfo<BadInputCase>& info) { return info.param.name; });

// The issue asks for at least 40 cases across every format the apps read (the later stages' own
// formats too: visibility, labelled and featured clouds, mask sets, SAM imports, frame folders).
TEST(BadInputCorpus, HasFortyCasesAcrossFormats) {
  const auto cases = LoadCases();
  EXPECT_GE(cases.size(), 40u);
  std::set<std::string> formats;
  for (const auto& c : cases) formats.insert(c.input.substr(0, c.input.find('/')));
  for (const char* f :
       {"pcd", "ply", "splat", "colmap_txt", "colmap_bin", "transforms", "materials", "answers", "eval",
        "visibility", "stage_pcd", "mask_sets", "models", "sam_import", "frames"})
    EXPECT_TRUE(formats.count(f)) << "no case for " << f;
}

}  // namespace
