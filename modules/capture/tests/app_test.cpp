// bin/pugs_capture and scripts/capture_to_scene.sh end to end: a good run on the rendered
// capture (with a COLMAP model made from the truth), and every refusal: marker not found, too
// few registered frames, an undecodable video, bad options; exit codes, one-line messages, no
// output left behind.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <random>
#include <sstream>

#include "pugs/capture/object.h"
#include "pugs/core/atomic_file.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "synthetic_capture.h"

namespace pugs::capture {
namespace {

const std::filesystem::path kBinary = std::filesystem::path(PUGS_BINARY_DIR) / "bin/pugs_capture";
const std::filesystem::path kScript = std::filesystem::path(PUGS_SOURCE_DIR) / "scripts/capture_to_scene.sh";

class CaptureApp : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() / ("pugs_capture_app_" + std::to_string(::getpid())));
    std::filesystem::remove_all(*dir_);
    test::SyntheticCaptureOptions options;
    options.views = 12;
    truth_ = new test::SyntheticCapture(test::RenderSyntheticCapture(*dir_ / "capture", options));
    test::WriteTruthAsColmap(*dir_ / "capture", *truth_, *dir_ / "colmap", 2.5, -0.4, Eigen::Vector3d(0.3, 0.2, -1.0));
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    delete truth_;
  }
  void SetUp() override {
    if (!std::filesystem::exists(kBinary)) GTEST_SKIP() << "pugs_capture not built";
  }
  // Runs a command; returns its exit status and keeps its stderr in err_.
  int Run(const std::string& command) {
    const std::filesystem::path err = *dir_ / "stderr.txt";
    const int status = std::system((command + " > /dev/null 2> " + err.string()).c_str());
    err_ = ReadTextFile(err);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string P(const std::string& name) const { return (*dir_ / name).string(); }
  static std::filesystem::path* dir_;
  static test::SyntheticCapture* truth_;
  std::string err_;
};
std::filesystem::path* CaptureApp::dir_ = nullptr;
test::SyntheticCapture* CaptureApp::truth_ = nullptr;

TEST_F(CaptureApp, BuildsAMetricSceneWithMasksFromTheMarker) {
  ASSERT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("scene") + " --marker-length 0.06 --frames " +
                P("capture/images") + " --object-height " + std::to_string(truth_->object_height_m)),
            0)
      << err_;
  const auto doc = nlohmann::json::parse(ReadTextFile(*dir_ / "scene/capture.json"));
  EXPECT_EQ(doc["format"], "pugs.capture/1");
  EXPECT_EQ(doc["registration"]["registered"], 12);
  EXPECT_EQ(doc["registration"]["frames"], 12);
  EXPECT_EQ(doc["scale"]["source"], "aruco");
  EXPECT_EQ(doc["scale"]["marker"]["id"], 7);
  const double scale = doc["scale"]["metres_per_unit"];
  EXPECT_NEAR(scale, 1 / 2.5, 0.03 / 2.5) << "marker scale off by " << 100 * std::abs(scale * 2.5 - 1) << " %";
  EXPECT_NEAR(doc["object"]["hull_height"].get<double>(), truth_->object_height_m, 0.05 * truth_->object_height_m);
  EXPECT_EQ(doc["masks"].size(), 12u);
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "scene/masks"));
  // The scene loads as transforms.json in metres, in the table frame: the true world.
  const io::Scene scene = io::LoadScene(*dir_ / "scene");
  EXPECT_EQ(scene.source_format, "transforms-nerfstudio");
  ASSERT_EQ(scene.views.size(), 12u);
  double iou = 0;
  for (std::size_t v = 0; v < scene.views.size(); ++v) {
    const auto& view = scene.views[v];
    const auto it = std::find(truth_->names.begin(), truth_->names.end(), view.name);
    ASSERT_NE(it, truth_->names.end()) << view.name;
    const std::size_t t = it - truth_->names.begin();
    // The table frame is the truth's up to a turn about z: compare heights and distances from the axis.
    const Eigen::Vector3d ours = CameraCentre(view.cam_from_world), theirs = CameraCentre(truth_->cam_from_world[t]);
    EXPECT_NEAR(ours.z(), theirs.z(), 0.01) << view.name;
    EXPECT_NEAR(ours.head<2>().norm(), theirs.head<2>().norm(), 0.01) << view.name;
    const io::Image image = io::LoadViewImage(view);
    ASSERT_TRUE(image.has_alpha());
    cv::Mat mask = image.alpha > 0.5f;
    iou += MaskIou(mask, cv::imread((*dir_ / "capture/gt_masks" / view.name).string(), cv::IMREAD_GRAYSCALE)) / 12;
  }
  EXPECT_GE(iou, 0.85);
  // COLMAP copy in the same frame.
  EXPECT_TRUE(std::filesystem::exists(*dir_ / "scene/colmap/sparse/0/images.bin"));
  for (const auto& e : std::filesystem::directory_iterator(*dir_))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

TEST_F(CaptureApp, WithoutScaleWritesOnlyAColmapModel) {
  ASSERT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("scene_units")), 0) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "scene_units/transforms.json"));
  EXPECT_EQ(io::LoadScene(*dir_ / "scene_units").source_format, "colmap-bin");
  const auto doc = nlohmann::json::parse(ReadTextFile(*dir_ / "scene_units/capture.json"));
  EXPECT_EQ(doc["scale"]["source"], "none");
  EXPECT_FALSE(doc["scale"]["metric"].get<bool>());
  // --object-height alone gives the scale.
  ASSERT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("scene_height") + " --object-height 0.16"), 0) << err_;
  const auto by_height = nlohmann::json::parse(ReadTextFile(*dir_ / "scene_height/capture.json"));
  EXPECT_EQ(by_height["scale"]["source"], "known_dimension");
  EXPECT_NEAR(by_height["scale"]["metres_per_unit"].get<double>(), 1 / 2.5, 0.05 / 2.5);
}

TEST_F(CaptureApp, ScaleFromTheLanguageModelsSizeEstimate) {
  // The fixture answer (a model's raw answer: materials and object_size_m, the rendered object
  // is 0.16 m tall and 0.09 m wide) gives the scale without marker or height.
  const std::string answer = (std::filesystem::path(PUGS_SOURCE_DIR) / "modules/capture/tests/data/capture_answer.json").string();
  ASSERT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("scene_lm") + " --scale-from-answer " + answer), 0)
      << err_;
  const auto doc = nlohmann::json::parse(ReadTextFile(*dir_ / "scene_lm/capture.json"));
  EXPECT_EQ(doc["scale"]["source"], "language_model");
  EXPECT_TRUE(doc["scale"]["metric"].get<bool>());
  const double scale = doc["scale"]["metres_per_unit"];
  // Truth 1/2.5; the answer's ranges are the truth +-6 %, the hull's extent a few % over.
  EXPECT_NEAR(scale * 2.5, 1.0, 0.06) << "language-model scale off by " << 100 * (scale * 2.5 - 1) << " %";
  const double u = doc["scale"]["relative_uncertainty"];
  EXPECT_GE(u, 0.05);
  EXPECT_LE(u, 0.15);
  EXPECT_EQ(doc["scale"]["language_model"]["terms"].size(), 3u);
  EXPECT_NE(doc["scale"]["detail"].get<std::string>().find("language model"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(*dir_ / "scene_lm/transforms.json"));
  EXPECT_NEAR(doc["object"]["hull_width"].get<double>(), 0.09, 0.1 * 0.09);
  // With the marker the answer is only compared.
  ASSERT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("scene_lm2") + " --marker-length 0.06 --scale-from-answer " +
                answer), 0) << err_;
  const auto both = nlohmann::json::parse(ReadTextFile(*dir_ / "scene_lm2/capture.json"));
  EXPECT_EQ(both["scale"]["source"], "aruco");
  EXPECT_FALSE(both["scale"]["language_model"]["used"].get<bool>());
  EXPECT_NEAR(both["scale"]["language_model"]["ratio_to_used"].get<double>(), 1.0, 0.08);
  // An answer without object_size_m: a clear error when it is the scale, no output.
  WriteTextAtomically(*dir_ / "no_size.json",
                      R"({"description": "a cup", "materials": [{"name": "ceramic", "density_kg_m3": [2000, 2400]}],
                          "pure_volume_m3": 0.0002})");
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out_lm") + " --scale-from-answer " + P("no_size.json")), 1);
  EXPECT_NE(err_.find("no_size.json: the answer gives no object size (object_size_m)"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "out_lm"));
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out_lm") + " --scale-from-answer " + P("absent.json")), 1);
  EXPECT_NE(err_.find("absent.json"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "out_lm"));
}

TEST_F(CaptureApp, RefusesMissingMarkerTooFewRegisteredAndBadInput) {
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out1") + " --marker-length 0.06 --marker-id 11"), 1);
  EXPECT_NE(err_.find("ArUco marker id 11"), std::string::npos) << err_;
  EXPECT_NE(err_.find("found in 0 of 12 views"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "out1"));
  // 12 registered of 30 frames.
  std::filesystem::create_directories(*dir_ / "frames30");
  for (int i = 0; i < 30; ++i)
    std::filesystem::copy_file(*dir_ / "capture/images" / truth_->names[i % 12], *dir_ / "frames30" / cv::format("f%02d.png", i));
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out2") + " --frames " + P("frames30")), 1);
  EXPECT_NE(err_.find("COLMAP registered only 12 of 30 frames (need 18)"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "out2"));
  // An OUTDIR holding a subfolder the scene does not write: refused before the masks are made
  // (the message is the whole-folder writer's), and left as it was.
  std::filesystem::create_directories(*dir_ / "out4/notes");
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out4") + " --object-height 0.2"), 1);
  EXPECT_NE(err_.find("out4"), std::string::npos) << err_;
  EXPECT_EQ(err_.find("Loading images"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "out4/capture.json"));
  EXPECT_TRUE(std::filesystem::is_directory(*dir_ / "out4/notes"));
  // Options: exit 2.
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out3") + " --hull-tolerance 0.7"), 2);
  EXPECT_NE(err_.find("hull_tolerance"), std::string::npos) << err_;
  EXPECT_EQ(Run(kBinary.string() + " carve " + P("colmap") + " " + P("out3")), 2);
  EXPECT_EQ(Run(kBinary.string() + " scene " + P("colmap") + " " + P("out3") + " --every 3"), 2);
  EXPECT_NE(err_.find("--every is not an option of pugs_capture scene"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "out3"));
  // An undecodable video: exit 1 naming the file.
  WriteTextAtomically(*dir_ / "broken.mp4", "not a video at all");
  EXPECT_EQ(Run(kBinary.string() + " frames " + P("broken.mp4") + " " + P("frames_out")), 1);
  EXPECT_NE(err_.find("broken.mp4: cannot decode this video"), std::string::npos) << err_;
  // ... and nothing else on stderr but the stage's progress line ("> ..."): the failing
  // backends' own warnings (FFmpeg, GStreamer) are silenced.
  {
    std::istringstream lines(err_);
    int other_lines = 0;
    for (std::string line; std::getline(lines, line);) other_lines += !line.empty() && line.rfind("> ", 0) != 0;
    EXPECT_EQ(other_lines, 1) << err_;
  }
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "frames_out"));
  // The script refuses the same video with the same message, and bad arguments with 2.
  EXPECT_EQ(Run("bash " + kScript.string() + " --bin " + kBinary.parent_path().string() + " " + P("broken.mp4") + " " +
                P("script_out")),
            1);
  EXPECT_NE(err_.find("cannot decode this video"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "script_out"));
  EXPECT_EQ(Run("bash " + kScript.string() + " only_one_argument"), 2);
  EXPECT_EQ(Run("bash " + kScript.string() + " --help"), 0);
}

TEST_F(CaptureApp, ScriptReportsARegistrationFailure) {
  if (std::system("command -v colmap > /dev/null 2>&1") != 0) GTEST_SKIP() << "colmap not installed";
  // Six unrelated noise images: nothing matches, nothing registers.
  std::filesystem::create_directories(*dir_ / "noise");
  for (int i = 0; i < 6; ++i) {
    cv::Mat image(96, 128, CV_8UC3);
    cv::RNG rng(100 + i);
    rng.fill(image, cv::RNG::UNIFORM, 0, 255);
    cv::imwrite((*dir_ / "noise" / cv::format("n%d.png", i)).string(), image);
  }
  EXPECT_EQ(Run("bash " + kScript.string() + " --bin " + kBinary.parent_path().string() + " --threads 1 " + P("noise") +
                " " + P("noise_scene") + " --work " + P("noise_work")),
            1);
  EXPECT_NE(err_.find("registered 0 of 6 frames"), std::string::npos) << err_;
  EXPECT_FALSE(std::filesystem::exists(*dir_ / "noise_scene"));
}

}  // namespace
}  // namespace pugs::capture
