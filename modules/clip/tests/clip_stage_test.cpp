// The stage on the stool sample: part labels through the common path give the true
// materials; the tiny CLIP models run the whole patch path; the fallbacks and refusals.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include "clip_test_scene.h"
#include "pugs/clip/clip_stage.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::clip {
namespace {

const std::filesystem::path kData = std::filesystem::path(PUGS_SOURCE_DIR) / "modules/clip/tests/data";

class ClipStage : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new io::Scene(io::LoadScene(test::kStool));
    sources_ = new test::LabelledSources(test::MakeStoolSources(*scene_, 6));
  }
  static void TearDownTestSuite() {
    delete sources_;
    delete scene_;
  }
  ClipStageInputs Inputs() const { return {&sources_->cloud, &sources_->visibility, scene_, &materials_.answer, "m.json"}; }
  static io::Scene* scene_;
  static test::LabelledSources* sources_;
  vlm::MaterialsDocument materials_ = test::StoolMaterials();
};
io::Scene* ClipStage::scene_ = nullptr;
test::LabelledSources* ClipStage::sources_ = nullptr;

TEST_F(ClipStage, FixtureHasAllThreePartsAndVisibleViews) {
  ASSERT_EQ(sources_->cloud.size(), 18u);
  for (const auto& views : sources_->visibility.views_of_point) EXPECT_GE(views.size(), 1u);
}

TEST_F(ClipStage, PartLabelsGiveTheTrueMaterials) {
  ClipStageOptions options;
  options.part_labels = true;
  const ClipStageResult r = RunClipStage(Inputs(), options);
  EXPECT_EQ(r.mode, ClipMode::kPartLabels);
  EXPECT_GT(r.pairs.used, sources_->cloud.size());
  const std::map<int, std::size_t> truth = {{1, 0}, {2, 1}, {3, 2}};  // seat wood, legs steel, feet rubber
  const GaussianCloud out = ApplyClipResult(sources_->cloud, r, materials_.answer);
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].material, truth.at(sources_->part[i])) << i;
    EXPECT_GT(out[i].mat_prob[out[i].material], 0.9f);
    float sum = 0;
    for (float v : out[i].mat_prob) sum += v;
    EXPECT_NEAR(sum, 1.0f, 1e-5);
  }
  // Density range = P . [low, high]; a fully wooden point gets the wood range.
  for (std::size_t i = 0; i < out.size(); ++i)
    if (out[i].mat_prob[0] == 1.0f) {
      EXPECT_FLOAT_EQ(out[i].density[0], 650.0f);
      EXPECT_FLOAT_EQ(out[i].density[1], 900.0f);
      EXPECT_EQ(out[i].young[0], 0.0f);  // no candidate gives Young's modulus
    }
}

TEST_F(ClipStage, NoViewPointsGetTheObjectAverage) {
  filters::SourceVisibility vis = sources_->visibility;
  vis.views_of_point[0].clear();
  ClipStageOptions options;
  options.part_labels = true;
  ClipStageInputs in = Inputs();
  in.visibility = &vis;
  const ClipStageResult r = RunClipStage(in, options);
  ASSERT_EQ(r.no_view_points, (std::vector<std::size_t>{0}));
  EXPECT_EQ(r.no_view_fallback, "object-average");
  std::vector<double> mean(3, 0.0);
  for (std::size_t i = 1; i < r.probabilities.size(); ++i)
    for (int k = 0; k < 3; ++k) mean[k] += r.probabilities[i][k] / (r.probabilities.size() - 1.0);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.probabilities[0][k], mean[k], 1e-6);
  // No point with a view at all: uniform.
  for (auto& v : vis.views_of_point) v.clear();
  const ClipStageResult u = RunClipStage(in, options);
  EXPECT_EQ(u.no_view_fallback, "uniform");
  EXPECT_FLOAT_EQ(u.probabilities[5][1], 1.0f / 3.0f);
}

TEST_F(ClipStage, CandidateMissingFromPartsIsSkippedAndCounted) {
  vlm::MaterialsDocument two = materials_;
  two.answer.materials.pop_back();  // no rubber
  ClipStageInputs in = Inputs();
  in.materials = &two.answer;
  ClipStageOptions options;
  options.part_labels = true;
  const ClipStageResult r = RunClipStage(in, options);
  EXPECT_GT(r.pairs.not_a_candidate, 0u);
  EXPECT_EQ(r.not_candidate_materials, (std::vector<std::string>{"rubber"}));
  EXPECT_EQ(r.no_view_points.size(), 6u);  // the six rubber points
}

TEST(EvenlySpacedSubset, MiddlesOfEqualRuns) {
  EXPECT_EQ(EvenlySpacedSubset(5, 2), (std::vector<std::size_t>{1, 3}));
  EXPECT_EQ(EvenlySpacedSubset(10, 3), (std::vector<std::size_t>{1, 5, 8}));
  EXPECT_EQ(EvenlySpacedSubset(4, 4), (std::vector<std::size_t>{0, 1, 2, 3}));
  EXPECT_EQ(EvenlySpacedSubset(3, 7), (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_EQ(EvenlySpacedSubset(9, 1), (std::vector<std::size_t>{4}));
  for (std::size_t count = 1; count < 40; ++count)
    for (std::size_t cap = 1; cap <= count; ++cap) {
      const auto picked = EvenlySpacedSubset(count, cap);
      ASSERT_EQ(picked.size(), cap);
      for (std::size_t j = 0; j < cap; ++j) {
        EXPECT_GE(picked[j], j * count / cap);        // not before run j's start, rounded down
        EXPECT_LT(picked[j] * cap, (j + 1) * count);  // before run j's end
        if (j > 0) {
          EXPECT_GT(picked[j], picked[j - 1]);
        }
      }
    }
}

TEST_F(ClipStage, ViewCapUsesAtMostThatManyViewsPerPoint) {
  ClipStageOptions options;
  options.part_labels = true;
  const ClipStageResult all = RunClipStage(Inputs(), options);
  options.max_views_per_point = 2;
  const ClipStageResult capped = RunClipStage(Inputs(), options);
  EXPECT_GT(capped.pairs.over_cap, 0u);
  EXPECT_EQ(capped.pairs.listed, all.pairs.listed);
  EXPECT_EQ(capped.pairs.behind_camera, all.pairs.behind_camera);  // unusable pairs counted as before
  EXPECT_EQ(capped.pairs.patch_outside, all.pairs.patch_outside);
  EXPECT_EQ(capped.pairs.used + capped.pairs.over_cap + capped.pairs.background_label,
            all.pairs.used + all.pairs.background_label);
  for (std::size_t i = 0; i < capped.used_views.size(); ++i) {
    EXPECT_LE(capped.used_views[i], 2) << i;
    EXPECT_GE(capped.used_views[i], std::min(1, all.used_views[i])) << i;
  }
  // The fixture's points lie well inside their parts: two views still name the right material.
  const GaussianCloud out = ApplyClipResult(sources_->cloud, capped, materials_.answer);
  const std::map<int, std::size_t> truth = {{1, 0}, {2, 1}, {3, 2}};
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].material, truth.at(sources_->part[i])) << i;
  // A cap no point reaches changes nothing.
  options.max_views_per_point = 1000;
  const ClipStageResult loose = RunClipStage(Inputs(), options);
  EXPECT_EQ(loose.pairs.over_cap, 0u);
  EXPECT_EQ(loose.used_views, all.used_views);
  EXPECT_EQ(loose.probabilities, all.probabilities);
  const auto doc = nlohmann::json::parse(ClipReportJson(capped, ClipStageOptions{}, {}));
  EXPECT_EQ(doc["pairs"]["over_view_cap"], capped.pairs.over_cap);
  options.max_views_per_point = -1;
  EXPECT_THROW(RunClipStage(Inputs(), options), OptionError);
}

TEST_F(ClipStage, UniformFallbackWithoutModel) {
  const ClipStageResult r = RunClipStage(Inputs(), ClipStageOptions{});
  EXPECT_EQ(r.mode, ClipMode::kUniformFallback);
  for (const auto& P : r.probabilities)
    for (float v : P) EXPECT_FLOAT_EQ(v, 1.0f / 3.0f);
  const auto doc = nlohmann::json::parse(ClipReportJson(r, ClipStageOptions{}, {}));
  EXPECT_EQ(doc["mode"], "uniform-fallback");
  EXPECT_EQ(doc["no_view"]["fallback"], "uniform");
}

TEST_F(ClipStage, TinyClipModelsRunThePatchPath) {
  // Text features for the three names from the tiny text encoder, through a file, and the
  // tiny image encoder on real 56-pixel patches of the sample's images.
  ClipStageOptions options;
  options.image.model = (kData / "tiny_image_encoder.onnx").string();
  options.image.batch = 4;
  options.text.model = (kData / "tiny_text_encoder.onnx").string();
  options.text.vocab = (kData / "tiny_bpe_vocab.txt.gz").string();
  options.text.token_embedding = (kData / "tiny_token_embedding.npy").string();
  const ClipStageResult r = RunClipStage(Inputs(), options);
  EXPECT_EQ(r.mode, ClipMode::kOnnx);
  EXPECT_EQ(r.feature_dim, 8);
  EXPECT_EQ(r.batch_used, 4);
  EXPECT_EQ(r.pairs.used + r.pairs.patch_outside + r.pairs.behind_camera, r.pairs.listed);
  EXPECT_GT(r.pairs.used, 0u);
  EXPECT_GE(r.batches, (r.pairs.used + 3) / 4);
  for (const auto& P : r.probabilities) {
    double sum = 0;
    for (float v : P) {
      EXPECT_GE(v, 0.0f);
      sum += v;
    }
    EXPECT_NEAR(sum, 1.0, 1e-5);
  }
  // The same through a text-features file of those features: identical probabilities.
  const cv::Mat text = CandidateTextFeatures({"wood", "steel", "rubber"}, options);
  nlohmann::json tf = {{"names", {"Rubber", "wood", "steel"}}, {"features", nlohmann::json::array()}};
  for (int k : {2, 0, 1}) {
    std::vector<float> row(text.ptr<float>(k), text.ptr<float>(k) + text.cols);
    tf["features"].push_back(row);
  }
  const auto path = std::filesystem::temp_directory_path() / ("pugs_clip_text_" + std::to_string(::getpid()) + ".json");
  WriteTextAtomically(path, tf.dump());
  ClipStageOptions file_options = options;
  file_options.text = {};
  file_options.text_features = path.string();
  file_options.image.batch = 7;  // batching must not change the result
  const ClipStageResult f = RunClipStage(Inputs(), file_options);
  for (std::size_t i = 0; i < r.probabilities.size(); ++i)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(f.probabilities[i][k], r.probabilities[i][k], 1e-5);
  // A candidate the file lacks is an error naming the file.
  vlm::MaterialsDocument more = materials_;
  more.answer.materials.push_back(more.answer.materials[0]);
  more.answer.materials.back().name = "glass";
  ClipStageInputs in = Inputs();
  in.materials = &more.answer;
  try {
    RunClipStage(in, file_options);
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("no features for candidate material 'glass'"), std::string::npos);
  }
  std::filesystem::remove(path);
}

TEST_F(ClipStage, InputChecksAndOptionChecks) {
  vlm::MaterialsDocument none;
  ClipStageInputs in = Inputs();
  in.materials = &none.answer;
  EXPECT_THROW(CheckClipInputs(in, "v.json"), DataError);
  vlm::MaterialsDocument nine = materials_;
  while (nine.answer.materials.size() < 9) nine.answer.materials.push_back(nine.answer.materials[0]);
  in.materials = &nine.answer;
  EXPECT_THROW(CheckClipInputs(in, "v.json"), DataError);
  filters::SourceVisibility short_vis = sources_->visibility;
  short_vis.views_of_point.pop_back();
  in = Inputs();
  in.visibility = &short_vis;
  EXPECT_THROW(CheckClipInputs(in, "v.json"), DataError);
  filters::SourceVisibility renamed = sources_->visibility;
  renamed.views[0] = "elsewhere.png";
  in.visibility = &renamed;
  EXPECT_THROW(CheckClipInputs(in, "v.json"), DataError);
  EXPECT_NO_THROW(CheckClipInputs(Inputs(), "v.json"));

  ClipStageOptions o;
  o.temperature = 0;
  EXPECT_FALSE(o.Check());
  o = {};
  o.image.model = "a.onnx";  // no text side
  EXPECT_FALSE(o.Check());
  o.text_features = "t.json";
  EXPECT_TRUE(o.Check());
  o.part_labels = true;  // part labels exclude models
  EXPECT_FALSE(o.Check());
  o = {};
  o.text_features = "t.json";  // text without image
  EXPECT_FALSE(o.Check());
  o = {};
  o.image.model = "a.onnx";
  o.text.model = "t.onnx";  // no vocab
  EXPECT_FALSE(o.Check());
}

}  // namespace
}  // namespace pugs::clip
