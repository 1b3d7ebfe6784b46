#include "pugs/io/scene.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pugs/core/error.h"
#include "pugs/io/colmap.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace pugs::io {
namespace {

using nlohmann::json;
using testing::TempDir;
using testing::WriteBytes;

std::vector<Eigen::Vector2d> ProjectAll(const Scene& scene, const std::string& view_name,
                                        const std::vector<Eigen::Vector3d>& points) {
  for (const View& view : scene.views) {
    if (view.name != view_name) continue;
    std::vector<Eigen::Vector2d> pixels;
    for (const auto& p : points)
      pixels.push_back(ProjectPinhole(view.cam_from_world * p, view.camera.fx(), view.camera.fy(), view.camera.cx(),
                                      view.camera.cy()));
    return pixels;
  }
  ADD_FAILURE() << "no view " << view_name;
  return {};
}

// One synthetic scene, written in every convention we read, projects every point to the
// same pixels after reloading.
TEST(Scene, EveryConventionProjectsToTheSamePixels) {
  TempDir dir("scene_conventions");
  Scene scene = testing::SyntheticScene(8, dir / "images");
  std::vector<Eigen::Vector3d> points;
  for (const auto& p : scene.points) points.push_back(p.xyz);

  WriteSceneAsColmap(scene, dir / "sparse" / "0", /*binary=*/true);
  WriteSceneAsColmap(scene, dir / "txt" / "sparse" / "0", /*binary=*/false);
  std::filesystem::create_directories(dir / "txt");
  std::filesystem::create_directory_symlink(dir / "images", dir / "txt" / "images");
  WriteSceneAsTransforms(scene, dir / "ns" / "transforms.json");

  const Scene from_bin = LoadScene(dir.path());
  const Scene from_txt = LoadScene(dir / "txt");
  const Scene from_json = LoadScene(dir / "ns");
  EXPECT_EQ(from_bin.source_format, "colmap-bin");
  EXPECT_EQ(from_txt.source_format, "colmap-txt");
  EXPECT_EQ(from_json.source_format, "transforms-nerfstudio");
  EXPECT_EQ(from_bin.points.size(), scene.points.size());
  for (const View& view : scene.views) {
    const auto expected = ProjectAll(scene, view.name, points);
    for (const Scene* loaded : {&from_bin, &from_txt, &from_json}) {
      const auto got = ProjectAll(*loaded, view.name, points);
      ASSERT_EQ(got.size(), expected.size());
      for (std::size_t i = 0; i < got.size(); ++i) EXPECT_LT((got[i] - expected[i]).norm(), 1e-6) << loaded->source_format;
    }
  }
}

TEST(Scene, ScaleIsMetricForTransformsScenesArbitraryForColmapAndTheUsersWordWins) {
  Scene scene;
  scene.source_format = "transforms-blender";
  EXPECT_TRUE(JudgeSceneScale(&scene).metric);
  EXPECT_FALSE(JudgeSceneScale(&scene, "no").metric);
  scene.source_format = "colmap-bin";
  EXPECT_FALSE(JudgeSceneScale(&scene).metric);
  EXPECT_NE(JudgeSceneScale(&scene).basis.find("colmap-bin"), std::string::npos);
  EXPECT_TRUE(JudgeSceneScale(&scene, "yes").metric);
  EXPECT_FALSE(JudgeSceneScale(nullptr).metric);
  EXPECT_TRUE(JudgeSceneScale(nullptr, "yes").metric);
}

TEST(Scene, BlenderFormUsesFieldOfViewImageSizeAndAddsPng) {
  TempDir dir("scene_blender");
  const Scene scene = testing::SyntheticScene(3, dir / "train", 80, 80);
  json doc;
  doc["camera_angle_x"] = 2 * std::atan(40.0 / 70.0);  // fx = 70 at 80 px
  for (const View& view : scene.views) {
    const Eigen::Matrix4d m = GlCamToWorldFromCamFromWorld(view.cam_from_world);
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
    doc["frames"].push_back({{"file_path", "./train/" + view.image_path.stem().string()}, {"transform_matrix", rows}});
  }
  WriteBytes(dir / "transforms_train.json", doc.dump());
  const Scene loaded = LoadScene(dir.path());
  EXPECT_EQ(loaded.source_format, "transforms-blender");
  ASSERT_EQ(loaded.views.size(), 3u);
  EXPECT_NEAR(loaded.views[0].camera.fx(), 70.0, 1e-9);
  EXPECT_EQ(loaded.views[0].camera.width, 80);
  EXPECT_EQ(loaded.views[0].camera.cx(), 40.0);
  EXPECT_EQ(loaded.views[1].image_path.extension(), ".png");
  EXPECT_TRUE(loaded.views[2].cam_from_world.matrix().isApprox(scene.views[2].cam_from_world.matrix(), 1e-9));
}

TEST(Scene, PerFrameIntrinsicsAndSortedPairingForAboLayout) {
  TempDir dir("scene_abo");
  const Scene scene = testing::SyntheticScene(4, dir / "images");
  WriteSceneAsTransforms(scene, dir / "transforms.json");
  json doc = json::parse(testing::ReadBytes(dir / "transforms.json"));
  ASSERT_TRUE(doc.contains("frames"));
  EXPECT_FALSE(doc.contains("fl_x"));  // focal differs per view -> per-frame intrinsics
  // ABO files name frames that need not resolve: pairing falls back to sorted images/.
  for (auto& frame : doc["frames"]) frame["file_path"] = "elsewhere/" + frame["file_path"].get<std::string>();
  WriteBytes(dir / "transforms.json", doc.dump());
  const Scene loaded = LoadScene(dir.path());
  ASSERT_EQ(loaded.views.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(loaded.views[i].name, scene.views[i].name);  // SyntheticScene names sort in order
    EXPECT_EQ(loaded.views[i].camera.fx(), scene.views[i].camera.fx());
  }
  SceneLoadOptions by_path;
  by_path.pairing = FramePairing::kFilePath;
  EXPECT_THROW(LoadScene(dir.path(), by_path), DataError);
}

TEST(Scene, DistortedColmapCamerasAreUndistortedOrRefusedWithTheCommand) {
  TempDir dir("scene_distorted");
  const Scene scene = testing::SyntheticScene(2, dir / "images");
  WriteSceneAsColmap(scene, dir / "sparse" / "0", false);
  ColmapModel model = ReadColmapModel(dir / "sparse" / "0");
  for (auto& [id, camera] : model.cameras) {
    camera.model = CameraModel::kOpenCv;
    camera.params = {50, 50, 32, 24, 0.1, -0.01, 0.001, 0.0};
  }
  WriteColmapModelText(model, dir / "sparse" / "0");
  const Scene undistorted = LoadScene(dir.path());
  ASSERT_TRUE(undistorted.views[0].distorted_camera.has_value());
  EXPECT_EQ(undistorted.views[0].camera.model, CameraModel::kPinhole);
  SceneLoadOptions refuse;
  refuse.distortion = DistortionPolicy::kRefuse;
  try {
    LoadScene(dir.path(), refuse);
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("colmap image_undistorter --image_path"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("OPENCV"), std::string::npos);
  }
  for (auto& [id, camera] : model.cameras) {
    camera.model = CameraModel::kFov;
    camera.params = {50, 50, 32, 24, 0.3};
  }
  WriteColmapModelText(model, dir / "sparse" / "0");
  EXPECT_THROW(LoadScene(dir.path()), DataError);  // FOV: OpenCV cannot undistort it
}

TEST(SceneBadInput, ColmapModelNamingAbsentImages) {
  TempDir dir("scene_absent");
  const Scene scene = testing::SyntheticScene(3, dir / "images");
  WriteSceneAsColmap(scene, dir / "sparse" / "0", true);
  std::filesystem::remove(scene.views[1].image_path);
  try {
    LoadScene(dir.path());
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("images.bin: image 2 names 'view_101.png', which does not exist"),
              std::string::npos)
        << e.what();
  }
}

TEST(SceneBadInput, MalformedTransformsJson) {
  TempDir dir("scene_json");
  const Scene scene = testing::SyntheticScene(1, dir / "pics");
  const Eigen::Matrix4d m = GlCamToWorldFromCamFromWorld(scene.views[0].cam_from_world);
  json good_frame = {{"file_path", "pics/view_100.png"}, {"transform_matrix", json::array()}};
  for (int r = 0; r < 4; ++r) good_frame["transform_matrix"].push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  json good = {{"fl_x", 50}, {"w", 64}, {"h", 48}, {"frames", {good_frame}}};
  WriteBytes(dir / "transforms.json", good.dump());
  ASSERT_NO_THROW(LoadScene(dir.path()));

  std::vector<std::pair<std::string, std::string>> cases;
  cases.emplace_back("truncated JSON", good.dump().substr(0, 40));
  cases.emplace_back("array top level", "[1, 2]");
  json no_frames = good;
  no_frames.erase("frames");
  cases.emplace_back("no frames", no_frames.dump());
  json no_intrinsics = good;
  no_intrinsics.erase("fl_x");
  cases.emplace_back("no intrinsics", no_intrinsics.dump());
  json string_focal = good;
  string_focal["fl_x"] = "fifty";
  cases.emplace_back("string focal", string_focal.dump());
  json bad_matrix = good;
  bad_matrix["frames"][0]["transform_matrix"][0][0] = 3.0;
  cases.emplace_back("non-rigid matrix", bad_matrix.dump());
  json short_matrix = good;
  short_matrix["frames"][0]["transform_matrix"].erase(3);
  cases.emplace_back("3x4 matrix", short_matrix.dump());
  json missing_image = good;  // and no images/ folder to fall back on
  missing_image["frames"][0]["file_path"] = "pics/nope.png";
  cases.emplace_back("missing image", missing_image.dump());
  json negative_size = good;
  negative_size["w"] = -64;
  cases.emplace_back("negative width", negative_size.dump());
  for (const auto& [what, text] : cases) {
    WriteBytes(dir / "transforms.json", text);
    try {
      LoadScene(dir.path());
      ADD_FAILURE() << what << " was accepted";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find("transforms.json"), std::string::npos) << what << ": " << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << what << ": " << e.what();
    }
  }
  EXPECT_THROW(LoadScene(dir / "nothing_here"), DataError);
  std::filesystem::remove(dir / "transforms.json");
  EXPECT_THROW(LoadScene(dir.path()), DataError);  // a folder with no scene
}

TEST(Dataset, AboLayoutWeightsSplitsAndAsinLookup) {
  TempDir dir("dataset");
  std::filesystem::create_directories(dir / "scenes" / "B075YQXRBS_ATVPDKIKX0DER");
  std::filesystem::create_directories(dir / "scenes" / "pugs_mug_0001");
  WriteBytes(dir / "filtered_product_weights.json", R"({"B075YQXRBS": 12.5, "pugs_mug_0001": 0.35})");
  WriteBytes(dir / "splits.json", R"({"train": [], "val": [], "test": ["pugs_mug_0001"]})");
  const Dataset dataset = LoadDataset(dir.path());
  ASSERT_EQ(dataset.scene_ids.size(), 2u);
  EXPECT_EQ(dataset.scene_ids[0], "B075YQXRBS_ATVPDKIKX0DER");
  EXPECT_EQ(dataset.MassKg("B075YQXRBS_ATVPDKIKX0DER").value(), 12.5);  // ASIN prefix, as the reference
  EXPECT_EQ(dataset.MassKg("pugs_mug_0001").value(), 0.35);              // whole id first
  EXPECT_FALSE(dataset.MassKg("unknown_scene"));
  EXPECT_EQ(dataset.splits.at("test").size(), 1u);
  WriteBytes(dir / "filtered_product_weights.json", R"({"B075YQXRBS": -1})");
  EXPECT_THROW(LoadDataset(dir.path()), DataError);
  EXPECT_THROW(LoadDataset(dir / "scenes"), DataError);
}

}  // namespace
}  // namespace pugs::io
