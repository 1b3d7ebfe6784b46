// bin/pugs_clip end to end: outputs of each mode, exit codes, one-line errors, and no
// output on a refusal.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "clip_test_scene.h"
#include "pugs/clip/encoders.h"
#include "pugs/core/atomic_file.h"
#include "pugs/io/gaussian_io.h"

namespace pugs::clip {
namespace {

const std::filesystem::path kBinary = std::filesystem::path(PUGS_BINARY_DIR) / "bin/pugs_clip";
const std::filesystem::path kData = std::filesystem::path(PUGS_SOURCE_DIR) / "modules/clip/tests/data";

class ClipApp : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kBinary)) GTEST_SKIP() << "pugs_clip not built";
    dir_ = std::filesystem::temp_directory_path() / ("pugs_clip_app_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "in");
    const io::Scene scene = io::LoadScene(test::kStool);
    const test::LabelledSources s = test::MakeStoolSources(scene, 4);
    io::SaveGaussianPcd(dir_ / "in/sources.pcd", s.cloud);
    filters::WriteSourceVisibility(dir_ / "in/visibility.json", s.visibility);
    filters::SourceVisibility short_vis = s.visibility;
    short_vis.views_of_point.pop_back();
    filters::WriteSourceVisibility(dir_ / "short_visibility.json", short_vis);
    WriteTextAtomically(dir_ / "materials.json", vlm::MaterialsDocumentToJson(test::StoolMaterials()));
    vlm::MaterialsDocument none = test::StoolMaterials();
    none.answer.materials.clear();
    WriteTextAtomically(dir_ / "no_materials.json", vlm::MaterialsDocumentToJson(none));
    sources_ = s.cloud.size();
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  // Runs with stderr captured in dir_/stderr.txt.
  int Run(const std::string& args) {
    const std::string cmd = kBinary.string() + " " + (dir_ / "in/sources.pcd").string() + " " + test::kStool.string() +
                            " " + args + " 2>" + (dir_ / "stderr.txt").string();
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Err() const { return ReadTextFile(dir_ / "stderr.txt"); }
  std::string P(const char* name) const { return (dir_ / name).string(); }
  nlohmann::json Report(const char* out) const { return nlohmann::json::parse(ReadTextFile(dir_ / out / "clip.json")); }
  std::filesystem::path dir_;
  std::size_t sources_ = 0;
};

TEST_F(ClipApp, PartLabelsRunWritesCloudAndReport) {
  ASSERT_EQ(Run(P("materials.json") + " " + P("out") + " --part-labels"), 0) << Err();
  const auto doc = Report("out");
  EXPECT_EQ(doc["format"], "pugs.clip/1");
  EXPECT_EQ(doc["mode"], "part-labels");
  EXPECT_EQ(doc["points"], sources_);
  EXPECT_EQ(doc["part_labels"]["sha256"].get<std::string>().size(), 64u);
  const GaussianCloud out = io::LoadGaussianPcd(dir_ / "out/sources.pcd");
  ASSERT_EQ(out.size(), sources_);
  for (const auto& p : out) EXPECT_LT(p.material, 3u);
  // Rerunnable into the same folder.
  EXPECT_EQ(Run(P("materials.json") + " " + P("out") + " --part-labels"), 0) << Err();
}

TEST_F(ClipApp, NoModelWarnsLoudlyAndWritesUniform) {
  ASSERT_EQ(Run(P("materials.json") + " " + P("out")), 0) << Err();
  EXPECT_NE(Err().find("NO CLIP MODEL CONFIGURED"), std::string::npos) << Err();
  EXPECT_EQ(Report("out")["mode"], "uniform-fallback");
  const GaussianCloud out = io::LoadGaussianPcd(dir_ / "out/sources.pcd");
  EXPECT_FLOAT_EQ(out[0].mat_prob[2], 1.0f / 3.0f);
  EXPECT_NEAR(out[0].density[0], (650 + 7500 + 900) / 3.0, 1e-2);
}

TEST_F(ClipApp, TinyOnnxModelsRun) {
  ASSERT_EQ(Run(P("materials.json") + " " + P("out") + " --image-encoder " + (kData / "tiny_image_encoder.onnx").string() +
                " --text-encoder " + (kData / "tiny_text_encoder.onnx").string() + " --vocab " +
                (kData / "tiny_bpe_vocab.txt.gz").string() + " --token-embedding " +
                (kData / "tiny_token_embedding.npy").string() + " --batch 8 --patch 48 --temperature 0.05"),
            0)
      << Err();
  const auto doc = Report("out");
  EXPECT_EQ(doc["mode"], "onnx");
  EXPECT_EQ(doc["models"]["feature_dim"], 8);
  EXPECT_EQ(doc["models"]["image_encoder"]["sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(doc["models"]["vocab"]["sha256"].get<std::string>().size(), 64u);
  const nlohmann::json& layers = doc["models"]["onnx_layers"];  // what the encoders ran through
  EXPECT_TRUE(layers["kernels"] == "avx512" || layers["kernels"] == "avx2" || layers["kernels"] == "opencv")
      << layers;
  EXPECT_TRUE(layers["matmul_precision"] == "fp32" || layers["matmul_precision"] == "bf16") << layers;
  EXPECT_EQ(doc["options"]["patch"], 48);
  EXPECT_GT(doc["timing"]["batches"].get<int>(), 0);
  // The text encoder's features as it gave them, in the --text-features form: one row per
  // candidate, and read back by --text-features they give the same cloud to the bit.
  const TextFeatures written = ReadTextFeatures(dir_ / "out/text_features.json");
  EXPECT_EQ(written.names, (std::vector<std::string>{"wood", "steel", "rubber"}));
  ASSERT_EQ(written.features.rows, 3);
  ASSERT_EQ(written.features.cols, 8);
  ASSERT_EQ(Run(P("materials.json") + " " + P("again") + " --image-encoder " +
                (kData / "tiny_image_encoder.onnx").string() + " --text-features " +
                P("out/text_features.json") + " --batch 8 --patch 48 --temperature 0.05"),
            0)
      << Err();
  EXPECT_EQ(ReadTextFile(dir_ / "again/sources.pcd"), ReadTextFile(dir_ / "out/sources.pcd"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "again/text_features.json"));  // it was the input
}

TEST_F(ClipApp, RefusalsLeaveNothing) {
  struct Case {
    std::string args;
    int code;
    std::string message;
  };
  const std::vector<Case> cases = {
      {P("no_materials.json") + " " + P("a"), 1, "\"materials\" is empty"},
      {P("materials.json") + " " + P("b") + " --visibility " + P("short_visibility.json"), 1,
       "the sources have"},
      {P("materials.json") + " " + P("c") + " --visibility " + P("missing.json"), 1, "missing.json"},
      {P("materials.json") + " " + P("d") + " --temperature 0", 2, "temperature"},
      {P("materials.json") + " " + P("e") + " --image-encoder " +
           (kData / "tiny_image_encoder.onnx").string(),
       2, "text side"},
      {P("materials.json") + " " + P("f") + " --image-encoder " + P("missing.onnx") + " --text-features " +
           P("missing.json"),
       1, "missing"},
      {P("materials.json") + " " + P("g") + " --part-labels --image-encoder x.onnx", 2, "part-labels"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(Run(c.args), c.code) << c.args << "\n" << Err();
    EXPECT_NE(Err().find(c.message), std::string::npos) << c.args << "\n" << Err();
  }
  for (const char* out : {"a", "b", "c", "d", "e", "f", "g"}) EXPECT_FALSE(std::filesystem::exists(dir_ / out)) << out;
}

}  // namespace
}  // namespace pugs::clip
