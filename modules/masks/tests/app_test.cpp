// bin/pugs_masks end to end: each provider writes a readable mask folder; bad inputs exit 1 or 2
// with a one-line error and leave no output.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <sys/wait.h>
#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/masks/mask_set.h"
#include "pugs/masks/sam_import.h"

namespace pugs::masks {
namespace {

const std::filesystem::path kBinary = std::filesystem::path(PUGS_BINARY_DIR) / "bin/pugs_masks";
const std::filesystem::path kData = std::filesystem::path(PUGS_SOURCE_DIR) / "modules/masks/tests/data";

class MasksApp : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kBinary)) GTEST_SKIP() << "pugs_masks not built";
    dir_ = std::filesystem::temp_directory_path() / ("pugs_masks_app_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    // Two 64x48 views: a red and a blue half of a disc on a transparent background.
    nlohmann::json frames = nlohmann::json::array();
    for (int v = 0; v < 2; ++v) {
      cv::Mat image(48, 64, CV_8UC4, cv::Scalar(0, 255, 0, 0));
      cv::Mat1b disc = cv::Mat1b::zeros(48, 64);
      cv::circle(disc, {32, 24}, 20 - 2 * v, 255, -1);
      for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x)
          if (disc(y, x)) image.at<cv::Vec4b>(y, x) = x < 32 ? cv::Vec4b(40, 40, 220, 255) : cv::Vec4b(160, 60, 20, 255);
      const std::string name = "view_" + std::to_string(v) + ".png";
      std::filesystem::create_directories(dir_ / "scene/images");
      cv::imwrite((dir_ / "scene/images" / name).string(), image);
      frames.push_back({{"file_path", "images/" + name},
                        {"transform_matrix", {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 2.0 + v}, {0, 0, 0, 1}}}});
      // SAM amg.py outputs for the import provider: the two halves.
      std::vector<cv::Mat1b> halves = {disc.clone(), disc.clone()};
      halves[0](cv::Rect(32, 0, 32, 48)) = 0;
      halves[1](cv::Rect(0, 0, 32, 48)) = 0;
      const auto sam = dir_ / "sam" / ("view_" + std::to_string(v));
      std::filesystem::create_directories(sam);
      std::ofstream csv(sam / "metadata.csv");
      csv << "id,area,bbox_x0,bbox_y0,bbox_w,bbox_h,point_input_x,point_input_y,predicted_iou,stability_score,"
             "crop_box_x0,crop_box_y0,crop_box_w,crop_box_h";
      for (int i = 0; i < 2; ++i) {
        cv::imwrite((sam / (std::to_string(i) + ".png")).string(), halves[i]);
        const cv::Rect r = cv::boundingRect(halves[i]);
        csv << "\n" << i << "," << cv::countNonZero(halves[i]) << "," << r.x << "," << r.y << "," << r.width - 1 << ","
            << r.height - 1 << ",16,24,0.95,0.97,0,0,64,48";
      }
      csv.close();
      // A wrong-size variant and an empty variant.
      const auto bad = dir_ / "sam_bad" / ("view_" + std::to_string(v));
      std::filesystem::create_directories(bad);
      std::filesystem::copy(sam, bad, std::filesystem::copy_options::overwrite_existing | std::filesystem::copy_options::recursive);
      if (v == 1) cv::imwrite((bad / "1.png").string(), cv::Mat1b::zeros(48, 65));
      const auto empty = dir_ / "sam_empty" / ("view_" + std::to_string(v));
      std::filesystem::create_directories(empty);
      std::ofstream(empty / "metadata.csv") << "id,area,bbox_x0,bbox_y0,bbox_w,bbox_h,point_input_x,point_input_y,"
                                               "predicted_iou,stability_score,crop_box_x0,crop_box_y0,crop_box_w,crop_box_h";
    }
    WriteTextAtomically(dir_ / "scene/transforms.json",
                        nlohmann::json{{"fl_x", 50}, {"fl_y", 50}, {"cx", 32}, {"cy", 24}, {"w", 64}, {"h", 48}, {"frames", frames}}
                            .dump());
    std::ofstream(dir_ / "not_onnx.onnx") << "plain text";
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  int Run(const std::string& args, std::string* error = nullptr) {
    const std::string err = (dir_ / "stderr.txt").string();
    const int status = std::system((kBinary.string() + " " + (dir_ / "scene").string() + " " + args + " -q 2>" + err).c_str());
    if (error) *error = ReadTextFile(err);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Out(const char* name) const { return (dir_ / name).string(); }
  bool NothingAt(const char* name) const {
    if (std::filesystem::exists(dir_ / name)) return false;
    std::string prefix = ".";
    prefix += name;
    prefix += ".";
    for (const auto& entry : std::filesystem::directory_iterator(dir_))
      if (entry.path().filename().string().rfind(prefix, 0) == 0) return false;  // staging left
    return true;
  }
  std::filesystem::path dir_;
};

TEST_F(MasksApp, ClassicWritesAReadableMaskFolder) {
  ASSERT_EQ(Run(Out("classic")), 0);
  const auto sets = ReadMaskSets(dir_ / "classic");
  ASSERT_EQ(sets.size(), 2u);
  EXPECT_EQ(sets[0].image, "view_0.png");
  EXPECT_EQ(sets[0].width, 64);
  EXPECT_GE(sets[0].masks.size(), 2u);
  const auto index = nlohmann::json::parse(ReadTextFile(dir_ / "classic/masks.json"));
  EXPECT_EQ(index["provider"], "classic");
  EXPECT_EQ(index["options"]["levels"].size(), 3u);
  // Rerunnable: a second run replaces the folder.
  ASSERT_EQ(Run(Out("classic") + " --levels 30"), 0);
  EXPECT_EQ(nlohmann::json::parse(ReadTextFile(dir_ / "classic/masks.json"))["options"]["levels"].size(), 1u);
  EXPECT_TRUE(NothingAt("classic") == false);
}

TEST_F(MasksApp, ImportTakesSamOutputsExactly) {
  ASSERT_EQ(Run(Out("imported") + " --provider import --import " + Out("sam")), 0);
  const auto sets = ReadMaskSets(dir_ / "imported");
  ASSERT_EQ(sets.size(), 2u);
  for (int v = 0; v < 2; ++v) {
    const MaskSet direct = ImportSamMasks(dir_ / "sam", "view_" + std::to_string(v) + ".png", 64, 48);
    ASSERT_EQ(sets[v].masks.size(), 2u);
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(cv::countNonZero(sets[v].masks[i].pixels != direct.masks[i].pixels), 0);
      EXPECT_EQ(sets[v].masks[i].predicted_iou, 0.95f);
    }
  }
}

TEST_F(MasksApp, OnnxRunsOnTheTinyModels) {
  ASSERT_EQ(Run(Out("onnx") + " --provider onnx --encoder " + (kData / "tiny_sam_encoder.onnx").string() + " --decoder " +
                (kData / "tiny_sam_decoder.onnx").string() + " --image-size 64 --points-per-side 4 --stability-score-thresh 0.9"),
            0);
  const auto sets = ReadMaskSets(dir_ / "onnx");
  ASSERT_EQ(sets.size(), 2u);
  EXPECT_FALSE(sets[0].masks.empty());
  const auto options = nlohmann::json::parse(ReadTextFile(dir_ / "onnx/masks.json"))["options"];
  EXPECT_EQ(options["points_per_side"], 4);
  const nlohmann::json& layers = options["onnx_layers"];  // what SAM ran through
  EXPECT_TRUE(layers["kernels"] == "avx512" || layers["kernels"] == "avx2" || layers["kernels"] == "opencv")
      << layers;
  EXPECT_TRUE(layers["matmul_precision"] == "fp32" || layers["matmul_precision"] == "bf16") << layers;
}

TEST_F(MasksApp, BadInputsExitNonZeroWithoutOutputs) {
  std::string error;
  // Masks of the wrong size: exit 1, the message names the file.
  EXPECT_EQ(Run(Out("a") + " --provider import --import " + Out("sam_bad"), &error), 1);
  EXPECT_NE(error.find("view_1/1.png: mask is 65x48"), std::string::npos) << error;
  EXPECT_TRUE(NothingAt("a"));
  // An empty mask set.
  EXPECT_EQ(Run(Out("b") + " --provider import --import " + Out("sam_empty"), &error), 1);
  EXPECT_NE(error.find("empty mask set"), std::string::npos) << error;
  EXPECT_TRUE(NothingAt("b"));
  // A model file that is not ONNX, and one with the wrong inputs.
  EXPECT_EQ(Run(Out("c") + " --provider onnx --encoder " + Out("not_onnx.onnx") + " --decoder " +
                    (kData / "tiny_sam_decoder.onnx").string() + " --image-size 64",
                &error),
            1);
  EXPECT_NE(error.find("not_onnx.onnx: OpenCV " CV_VERSION " cannot import this SAM encoder model"),
            std::string::npos)
      << error;
  EXPECT_EQ(Run(Out("c") + " --provider onnx --encoder " + (kData / "tiny_sam_encoder.onnx").string() + " --decoder " +
                    (kData / "tiny_sam_encoder.onnx").string() + " --image-size 64",
                &error),
            1);
  EXPECT_NE(error.find("decoder needs inputs"), std::string::npos) << error;
  EXPECT_TRUE(NothingAt("c"));
  // No masks at all (every region below the minimum area).
  EXPECT_EQ(Run(Out("d") + " --min-area 100000", &error), 1);
  EXPECT_NE(error.find("no masks for any image"), std::string::npos) << error;
  EXPECT_TRUE(NothingAt("d"));
  // Bad options: exit 2.
  EXPECT_EQ(Run(Out("e") + " --provider sam"), 2);
  EXPECT_EQ(Run(Out("e") + " --provider import"), 2);
  EXPECT_EQ(Run(Out("e") + " --provider onnx --encoder x.onnx"), 2);
  EXPECT_EQ(Run(Out("e") + " --levels -3"), 2);
  EXPECT_EQ(Run(Out("e") + " --import " + Out("sam")), 2);
  EXPECT_TRUE(NothingAt("e"));
  // A missing scene: exit 1.
  const int status = std::system((kBinary.string() + " " + Out("no_scene") + " " + Out("f") + " -q 2>/dev/null").c_str());
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 1);
  EXPECT_TRUE(NothingAt("f"));
}

}  // namespace
}  // namespace pugs::masks
