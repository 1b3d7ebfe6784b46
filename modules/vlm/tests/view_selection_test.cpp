#include "pugs/vlm/view_selection.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <fstream>

#include "pugs/core/error.h"
#include "pugs/vlm/encoding.h"
#include "test_scene.h"

namespace pugs::vlm {
namespace {

using testing::TempDir;
using testing::WriteScene;

TEST(VlmChooseViewIndex, PicksThe75thPercentileByMaskArea) {
  const std::vector<ViewArea> views = {{"a", 10}, {"b", 50}, {"c", 30}, {"d", 20}, {"e", 40}};
  // Sorted areas 10 20 30 40 50; rank round(0.75 * 4) = 3 -> area 40 ("e").
  EXPECT_EQ(ChooseViewIndex(views), 4u);
  EXPECT_EQ(ChooseViewIndex(views, 0.0), 0u);
  EXPECT_EQ(ChooseViewIndex(views, 1.0), 1u);
}

TEST(VlmChooseViewIndex, BreaksTiesBySortedName) {
  const std::vector<ViewArea> views = {{"z", 5}, {"b", 5}, {"m", 5}, {"a", 5}, {"k", 5}};
  // Sorted by name: a b k m z; rank 3 -> "m".
  EXPECT_EQ(views[ChooseViewIndex(views)].name, "m");
}

TEST(VlmPrepareView, ChoosesByMaskAreaAndCompositesOnWhite) {
  const TempDir dir("view");
  const auto scene = WriteScene(dir / "scene", {8, 24, 12, 20, 16});
  const PreparedView view = PrepareView(scene, {});
  EXPECT_EQ(view.name, "view_3.png");  // radii sorted 8 12 16 20 24, rank 3 -> radius 20
  EXPECT_EQ(view.png_sha256, Sha256Hex(view.png));
  EXPECT_NE(view.selection.find("75th percentile of 5 views"), std::string::npos);
  const cv::Mat sent = cv::imdecode(std::vector<uchar>(view.png.begin(), view.png.end()), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(sent.channels(), 3);
  EXPECT_EQ(sent.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));  // transparent corner -> white
  EXPECT_EQ(sent.at<cv::Vec3b>(32, 32), cv::Vec3b(20, 120, 200)); // the object keeps its colour
  // Deterministic: the same scene gives the same bytes.
  EXPECT_EQ(PrepareView(scene, {}).png_sha256, view.png_sha256);
}

TEST(VlmPrepareView, NamedViewAndDownscaling) {
  const TempDir dir("view_named");
  const auto scene = WriteScene(dir / "scene", {8, 24, 12});
  ViewSelectionOptions options;
  options.view = "view_0";
  options.max_image_side = 32;
  const PreparedView view = PrepareView(scene, options);
  EXPECT_EQ(view.name, "view_0.png");
  EXPECT_EQ(view.width, 32);
  options.view = "missing.png";
  EXPECT_THROW(PrepareView(scene, options), OptionError);
}

TEST(VlmListSceneImages, ReadsTransformsFramesWithoutExtension) {
  const TempDir dir("transforms");
  const auto scene = WriteScene(dir / "scene", {8, 24});
  std::ofstream(scene / "transforms.json")
      << R"({"camera_angle_x": 0.7, "frames": [{"file_path": "./images/view_1"}, {"file_path": "images/view_0.png"}]})";
  const auto images = ListSceneImages(scene);
  ASSERT_EQ(images.size(), 2u);
  EXPECT_EQ(images[0].filename(), "view_1.png");
  std::ofstream(scene / "transforms.json") << R"({"frames": [{"file_path": "images/nope"}]})";
  EXPECT_THROW(ListSceneImages(scene), DataError);
}

TEST(VlmListSceneImages, OneImageFileAndMissingInput) {
  const TempDir dir("single");
  testing::WriteDiscImage(dir / "photo.png", 10);
  EXPECT_EQ(ListSceneImages(dir / "photo.png").size(), 1u);
  EXPECT_THROW(ListSceneImages(dir / "absent"), DataError);
  std::filesystem::create_directories(dir / "empty");
  EXPECT_THROW(ListSceneImages(dir / "empty"), DataError);
}

}  // namespace
}  // namespace pugs::vlm
