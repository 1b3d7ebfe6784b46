#include "pugs/vlm/vlm_stage.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include "loopback_server.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/vlm/answer_cache.h"
#include "test_scene.h"

namespace pugs::vlm {
namespace {

namespace fs = std::filesystem;
using testing::Answer;
using testing::CannedResponse;
using testing::LoopbackServer;
using testing::TempDir;
using testing::WriteScene;

constexpr const char* kApiKey = "sk-pugs-test-7f3a9c1e5b2d4f60";
const std::string kGoodAnswer =
    R"({"description": "a ceramic mug with a handle", "materials": [{"name": "ceramic", "density_kg_m3": [2300, 2500]}], "pure_volume_m3": 0.00012})";

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

class VlmStage : public ::testing::Test {
 protected:
  void SetUp() override {
    SetVerbosity(Verbosity::kQuiet);
    scene_ = WriteScene(dir_ / "scene", {10, 20, 30});
  }
  void TearDown() override { SetVerbosity(Verbosity::kNormal); }

  VlmOptions Options(const LoopbackServer& server) const {
    VlmOptions options;
    options.client.endpoint = server.base_url();
    options.client.model = "test-model";
    options.client.api_key = kApiKey;
    options.client.request_timeout_s = 5.0;
    options.client.max_attempts = 3;
    options.client.initial_backoff_s = 0.01;
    options.client.max_backoff_s = 0.05;
    options.client.max_retry_after_s = 0.05;
    options.cache_dir = dir_ / "cache";
    return options;
  }

  static int SeedOf(const std::string& request) {
    return nlohmann::json::parse(request.substr(request.find("\r\n\r\n") + 4))["seed"].get<int>();
  }

  TempDir dir_{"stage"};
  fs::path scene_;
};

TEST_F(VlmStage, SuccessRecordsProvenanceAndCachesTheAnswer) {
  LoopbackServer server({Answer(kGoodAnswer)});
  const VlmOptions options = Options(server);
  const MaterialsDocument document = RunVlmStage(scene_, options);
  ASSERT_EQ(document.answer.materials.size(), 1u);
  EXPECT_EQ(document.answer.materials[0].name, "ceramic");
  EXPECT_DOUBLE_EQ(*document.answer.pure_volume_m3, 0.00012);
  const Provenance& p = document.provenance;
  EXPECT_EQ(p.source, "model");
  EXPECT_EQ(p.endpoint, server.base_url());
  EXPECT_EQ(p.model, "test-model");
  EXPECT_EQ(p.prompt_version, "materials_density_v1");
  EXPECT_EQ(p.view, "view_2.png");  // radii 10 20 30: rank round(0.75 * 2) = 2
  EXPECT_EQ(p.image_sha256.size(), 64u);
  EXPECT_EQ(*p.seed, 100);
  EXPECT_EQ(*p.temperature, 0.0);
  EXPECT_EQ(p.raw_answer, kGoodAnswer);
  EXPECT_FALSE(p.from_cache);
  EXPECT_EQ(server.request_count(), 1);

  // A rerun never asks the model again.
  const MaterialsDocument again = RunVlmStage(scene_, options);
  EXPECT_EQ(server.request_count(), 1);
  EXPECT_TRUE(again.provenance.from_cache);
  EXPECT_EQ(again.answer.materials[0].density_kg_m3, document.answer.materials[0].density_kg_m3);
  // Neither does --offline.
  VlmOptions offline = options;
  offline.offline = true;
  EXPECT_NO_THROW(RunVlmStage(scene_, offline));
  EXPECT_EQ(server.request_count(), 1);
}

TEST_F(VlmStage, DocumentRoundTripsThroughMaterialsJson) {
  LoopbackServer server({Answer(kGoodAnswer)});
  const MaterialsDocument document = RunVlmStage(scene_, Options(server));
  WriteMaterialsDocument(dir_ / "materials.json", document);
  const MaterialsDocument read = ReadMaterialsDocument(dir_ / "materials.json");
  EXPECT_EQ(read.answer.materials[0].density_kg_m3, (Range{2300, 2500}));
  EXPECT_EQ(read.provenance.image_sha256, document.provenance.image_sha256);
  const nlohmann::json json = nlohmann::json::parse(ReadAll(dir_ / "materials.json"));
  EXPECT_EQ(json["format"], "pugs.materials/1");
  EXPECT_EQ(json["provenance"]["seed"], 100);
}

TEST_F(VlmStage, InvalidUtf8InAnAnswerStillWritesValidJson) {
  MaterialsDocument document;
  document.answer.description = "mug \xFF\xFE";
  document.answer.materials.push_back({"ceramic", {2300, 2500}, {}, {}, {}, {}});
  document.provenance.source = "model";
  document.provenance.raw_answer = "bad \xC3 bytes";
  WriteMaterialsDocument(dir_ / "utf8.json", document);
  EXPECT_FALSE(nlohmann::json::parse(ReadAll(dir_ / "utf8.json"), nullptr, false).is_discarded());
}

TEST_F(VlmStage, FencedJsonIsAccepted) {
  LoopbackServer server({Answer("```json\n" + kGoodAnswer + "\n```")});
  EXPECT_EQ(RunVlmStage(scene_, Options(server)).answer.materials[0].name, "ceramic");
}

TEST_F(VlmStage, ProseAroundJsonIsAccepted) {
  LoopbackServer server({Answer("Looking at the photo, this is a mug.\n\n" + kGoodAnswer + "\n\nHope this helps!")});
  EXPECT_EQ(RunVlmStage(scene_, Options(server)).answer.materials[0].name, "ceramic");
}

TEST_F(VlmStage, MalformedJsonIsAskedAgainWithTheNextSeedThenRejected) {
  LoopbackServer server({Answer(R"({"description": "a mug", "materials": [{"name": "ceramic", "dens)")});
  const VlmOptions options = Options(server);
  try {
    RunVlmStage(scene_, options);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("rejected after 2 attempt(s)"), std::string::npos) << e.what();
  }
  ASSERT_EQ(server.request_count(), 2);
  EXPECT_EQ(SeedOf(server.requests()[0]), 100);
  EXPECT_EQ(SeedOf(server.requests()[1]), 101);
  EXPECT_TRUE(!fs::exists(options.cache_dir) || fs::is_empty(options.cache_dir));  // nothing cached
}

TEST_F(VlmStage, MalformedThenGoodAnswerRecordsTheSeedUsed) {
  LoopbackServer server({Answer("not json at all"), Answer(kGoodAnswer)});
  const MaterialsDocument document = RunVlmStage(scene_, Options(server));
  EXPECT_EQ(*document.provenance.seed, 101);
}

TEST_F(VlmStage, AnswerWithoutPureVolumeIsAskedAgain) {
  LoopbackServer server({Answer(R"({"description": "mug", "materials": [{"name": "ceramic", "density": "2300-2500"}]})"),
                         Answer(kGoodAnswer)});
  EXPECT_TRUE(RunVlmStage(scene_, Options(server)).answer.pure_volume_m3);
  EXPECT_EQ(server.request_count(), 2);
}

TEST_F(VlmStage, RateLimitThenSuccess) {
  LoopbackServer server({{429, R"({"error": {"message": "slow down"}})", {"Retry-After: 2"}, false}, Answer(kGoodAnswer)});
  EXPECT_EQ(RunVlmStage(scene_, Options(server)).answer.materials.size(), 1u);
  EXPECT_EQ(server.request_count(), 2);
}

TEST_F(VlmStage, ServerErrorThreeTimesFailsWithTheStatus) {
  LoopbackServer server({{500, R"({"error": {"message": "overloaded"}})", {}, false}});
  try {
    RunVlmStage(scene_, Options(server));
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("HTTP 500: overloaded (after 3 attempts)"), std::string::npos) << e.what();
  }
  EXPECT_EQ(server.request_count(), 3);
}

TEST_F(VlmStage, HangPastTheTimeoutFailsAsTimeout) {
  LoopbackServer server({{200, "", {}, true}});
  VlmOptions options = Options(server);
  options.client.request_timeout_s = 0.3;
  options.client.max_attempts = 2;
  try {
    RunVlmStage(scene_, options);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("timeout"), std::string::npos) << e.what();
  }
  EXPECT_EQ(server.request_count(), 2);
}

TEST_F(VlmStage, OfflineWithoutCacheFailsClearlyAndAsksNothing) {
  LoopbackServer server({Answer(kGoodAnswer)});
  VlmOptions options = Options(server);
  options.offline = true;
  try {
    RunVlmStage(scene_, options);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("--offline: no cached answer"), std::string::npos) << e.what();
  }
  EXPECT_EQ(server.request_count(), 0);
}

TEST_F(VlmStage, OfflineWithNoCacheIsAnOptionError) {
  LoopbackServer server({Answer(kGoodAnswer)});
  VlmOptions options = Options(server);
  options.offline = true;
  options.use_cache = false;
  {
    ::testing::internal::CaptureStderr();
    EXPECT_FALSE(options.Check());
    EXPECT_THROW(RunVlmStage(scene_, options), OptionError);
    ::testing::internal::GetCapturedStderr();
  }
  EXPECT_EQ(server.request_count(), 0);
}

TEST_F(VlmStage, CacheKeyDependsOnModelAndPrompt) {
  LoopbackServer server({Answer(kGoodAnswer)});
  VlmOptions options = Options(server);
  RunVlmStage(scene_, options);
  options.client.model = "other-model";
  RunVlmStage(scene_, options);
  options.prompt = "materials_full_v1";
  RunVlmStage(scene_, options);
  EXPECT_EQ(server.request_count(), 3);
  options.use_cache = false;  // --no-cache: asks even though an answer is cached
  RunVlmStage(scene_, options);
  EXPECT_EQ(server.request_count(), 4);
}

TEST_F(VlmStage, ResponseFileKeepsItsProvenanceAndNeedsNoModel) {
  std::ofstream(dir_ / "reference_answer.json")
      << R"({"provenance": "hand-written reference answer derived from ground_truth.json; NOT a model output", "description": "a wooden block", "materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": 0.00123})";
  VlmOptions options;
  options.response_file = dir_ / "reference_answer.json";
  options.client.endpoint = "";  // no endpoint needed
  const MaterialsDocument document = RunVlmStage(scene_, options);
  EXPECT_EQ(document.provenance.source, "response-file");
  EXPECT_EQ(document.provenance.response_provenance,
            "hand-written reference answer derived from ground_truth.json; NOT a model output");
  EXPECT_EQ(document.provenance.model, "");
  EXPECT_FALSE(document.provenance.seed);
  EXPECT_DOUBLE_EQ(*document.answer.pure_volume_m3, 0.00123);
  std::ofstream(dir_ / "bad.txt") << "no idea";
  options.response_file = dir_ / "bad.txt";
  EXPECT_THROW(RunVlmStage(scene_, options), DataError);
}

TEST_F(VlmStage, FromTableWithAndWithoutPureVolume) {
  VlmOptions options;
  options.from_table = {"wood", "Stainless Steel"};
  MaterialsDocument document = RunVlmStage("unused", options);
  EXPECT_EQ(document.provenance.source, "table");
  ASSERT_EQ(document.answer.materials.size(), 2u);
  EXPECT_EQ(document.answer.materials[1].name, "stainless steel");
  EXPECT_FALSE(document.answer.pure_volume_m3);
  ASSERT_FALSE(document.provenance.warnings.empty());
  EXPECT_NE(document.provenance.warnings.back().find("no pure volume"), std::string::npos);
  options.pure_volume_m3 = 0.002;
  document = RunVlmStage("unused", options);
  EXPECT_DOUBLE_EQ(*document.answer.pure_volume_m3, 0.002);
  options.from_table = {"unobtainium"};
  EXPECT_THROW(RunVlmStage("unused", options), OptionError);
}

TEST_F(VlmStage, PureVolumeOptionReplacesTheAnswersWithAWarning) {
  LoopbackServer server({Answer(kGoodAnswer)});
  VlmOptions options = Options(server);
  options.pure_volume_m3 = 0.0005;
  const MaterialsDocument document = RunVlmStage(scene_, options);
  EXPECT_DOUBLE_EQ(*document.answer.pure_volume_m3, 0.0005);
  ASSERT_FALSE(document.provenance.warnings.empty());
  EXPECT_NE(document.provenance.warnings[0].find("replaces"), std::string::npos);
}

TEST_F(VlmStage, ImplausibleDensityIsFlagged) {
  LoopbackServer server({Answer(
      R"({"description": "pan", "materials": [{"name": "steel", "density_kg_m3": [700, 800]}], "pure_volume_m3": 0.0003})")});
  const MaterialsDocument document = RunVlmStage(scene_, Options(server));
  ASSERT_EQ(document.provenance.warnings.size(), 1u);
  EXPECT_NE(document.provenance.warnings[0].find("implausible density"), std::string::npos);
}

// ---------------------------------------------------------------------------------------
// The API key appears in no file the stage writes and in none of its output.

// Redirects file descriptors 1 and 2 (everything: iostreams, stdio, libcurl) to a file.
class CapturedOutput {
 public:
  explicit CapturedOutput(const fs::path& path) {
    std::cout.flush();
    std::cerr.flush();
    std::fflush(nullptr);
    saved_out_ = ::dup(1);
    saved_err_ = ::dup(2);
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::close(fd);
  }
  ~CapturedOutput() {
    std::cout.flush();
    std::cerr.flush();
    std::fflush(nullptr);
    ::dup2(saved_out_, 1);
    ::dup2(saved_err_, 2);
    ::close(saved_out_);
    ::close(saved_err_);
  }

 private:
  int saved_out_ = -1, saved_err_ = -1;
};

void ExpectNoKeyUnder(const fs::path& root) {
  int files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (!entry.is_regular_file()) continue;
    ++files;
    EXPECT_EQ(ReadAll(entry.path()).find(kApiKey), std::string::npos) << "key found in " << entry.path();
  }
  EXPECT_GT(files, 0);
}

TEST_F(VlmStage, ApiKeyNeverWrittenOrPrinted) {
  // The error answer echoes the key, as some servers do for a wrong key.
  LoopbackServer server({{401, std::string(R"({"error": {"message": "Incorrect API key provided: )") + kApiKey + "\"}}", {}, false},
                         {429, "{}", {"Retry-After: 0"}, false},
                         Answer(kGoodAnswer)});
  VlmOptions options = Options(server);
  options.save_image = dir_ / "out" / "sent.png";
  const fs::path log = dir_ / "captured.log";
  {
    CapturedOutput capture(log);
    SetVerbosity(Verbosity::kVerbose);
    try {
      RunVlmStage(scene_, options);  // 401: fails, message printed below
    } catch (const DataError& e) {
      LogError(e.what());
    }
    const MaterialsDocument document = RunVlmStage(scene_, options);  // 429, then success
    WriteMaterialsDocument(dir_ / "out" / "materials.json", document);
    SetVerbosity(Verbosity::kQuiet);
  }
  ASSERT_EQ(server.request_count(), 3);
  for (const std::string& request : server.requests())  // the key did go where it belongs
    EXPECT_NE(request.find(std::string("Authorization: Bearer ") + kApiKey), std::string::npos);
  const std::string captured = ReadAll(log);
  EXPECT_NE(captured.find("HTTP 401"), std::string::npos) << captured;
  EXPECT_EQ(captured.find(kApiKey), std::string::npos) << captured;
  ExpectNoKeyUnder(dir_ / "out");
  ExpectNoKeyUnder(options.cache_dir);
}

// The built program, as a user runs it: key from the environment, verbose output.
TEST_F(VlmStage, AppNeverPrintsOrWritesTheKeyAndExitsWithTheDocumentedCodes) {
  const fs::path app = fs::path(PUGS_BINARY_DIR) / "bin" / "pugs_vlm";
  if (!fs::exists(app)) GTEST_SKIP() << app << " not built";
  LoopbackServer server({Answer(kGoodAnswer)});
  const fs::path out = dir_ / "app_out";
  fs::create_directories(out);
  const std::string common = app.string() + " " + scene_.string() + " " + (out / "materials.json").string() +
                             " --url " + server.base_url() + " --model test-model --cache " + (out / "cache").string();
  ::setenv("PUGS_VLM_API_KEY", kApiKey, 1);
  const int ok = std::system((common + " -v --save-image " + (out / "sent.png").string() + " > " +
                              (dir_ / "app.log").string() + " 2>&1").c_str());
  const int offline_miss = std::system((app.string() + " " + scene_.string() + " " + (out / "never.json").string() +
                                        " --offline --cache " + (out / "empty_cache").string() + " >> " +
                                        (dir_ / "app.log").string() + " 2>&1").c_str());
  const int bad_option = std::system((common + " --attempts 0 >> " + (dir_ / "app.log").string() + " 2>&1").c_str());
  ::unsetenv("PUGS_VLM_API_KEY");
  const std::string log = ReadAll(dir_ / "app.log");
  EXPECT_EQ(WEXITSTATUS(ok), 0) << log;
  EXPECT_EQ(WEXITSTATUS(offline_miss), 1) << log;
  EXPECT_EQ(WEXITSTATUS(bad_option), 2) << log;
  EXPECT_FALSE(fs::exists(out / "never.json"));  // no partial output
  EXPECT_EQ(server.request_count(), 1);
  EXPECT_NE(server.requests()[0].find(kApiKey), std::string::npos);
  EXPECT_EQ(log.find(kApiKey), std::string::npos) << log;
  ExpectNoKeyUnder(out);
}

}  // namespace
}  // namespace pugs::vlm
