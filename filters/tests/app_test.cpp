// bin/pugs_sources and bin/pugs_propagate end to end on a tiny synthetic scene: outputs,
// exit codes, one-line errors, and nothing left behind on a refusal.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/filters/material_map.h"
#include "pugs/filters/source_visibility.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "pugs/vlm/materials.h"

namespace pugs::filters {
namespace {

namespace fs = std::filesystem;
const fs::path kBin = fs::path(PUGS_BINARY_DIR) / "bin";

int RunApp(const std::string& program, const std::string& args, std::string* stderr_text = nullptr) {
  const fs::path err = fs::temp_directory_path() / ("pugs_filters_app_err_" + std::to_string(::getpid()));
  const int status = std::system(((kBin / program).string() + " " + args + " -q 2>" + err.string()).c_str());
  if (stderr_text) *stderr_text = ReadTextFile(err);
  fs::remove(err);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A sphere of opaque Gaussians: upper half (z > 0) "wood" with feature e0, lower half
// "steel" with feature e1.
GaussianCloud Sphere() {
  GaussianCloud cloud;
  const int n = 1200;
  for (int i = 0; i < n; ++i) {
    // Fibonacci sphere, radius 0.1.
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z), phi = i * 2.399963229728653;
    GaussianPoint p;
    p.x = static_cast<float>(0.1 * r * std::cos(phi));
    p.y = static_cast<float>(0.1 * r * std::sin(phi));
    p.z = static_cast<float>(0.1 * z);
    SetActivated(p, 0.99f, Eigen::Vector3f::Constant(0.008f), Eigen::Quaternionf::Identity());
    p.feat[z > 0 ? 0 : 1] = 1.f;
    cloud.push_back(p);
  }
  return cloud;
}

std::string MaterialsJson(int count) {
  vlm::MaterialsDocument doc;
  const char* names[] = {"wood", "steel", "rubber", "glass", "foam", "cotton", "paper", "clay", "gold"};
  for (int i = 0; i < count; ++i) {
    vlm::Material m;
    m.name = names[i];
    m.density_kg_m3 = {100.0 * (i + 1), 100.0 * (i + 2)};
    doc.answer.materials.push_back(m);
  }
  doc.provenance.source = "response-file";
  return vlm::MaterialsDocumentToJson(doc);
}

class FiltersApps : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* app : {"pugs_sources", "pugs_propagate"})
      if (!fs::exists(kBin / app)) GTEST_SKIP() << app << " not built";
    dir_ = fs::temp_directory_path() / ("pugs_filters_app_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "scene/images");
    const GaussianCloud cloud = Sphere();
    io::SaveGaussianPcd(dir_ / "gaussians.pcd", cloud);
    GaussianCloud no_features = cloud;
    for (auto& p : no_features) std::fill(std::begin(p.feat), std::end(p.feat), 0.f);
    io::SaveGaussianPcd(dir_ / "no_features.pcd", no_features);
    // Six views around the sphere, all-object masks.
    io::Scene scene;
    for (const auto& c : OrbitCameras(cloud, 6, 48)) {
      io::View view;
      view.name = c.name + ".png";
      view.image_path = dir_ / "scene/images" / view.name;
      view.camera = c.camera;
      view.cam_from_world = c.cam_from_world;
      io::Image image;
      image.rgb = cv::Mat(48, 48, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
      image.alpha = cv::Mat(48, 48, CV_32FC1, cv::Scalar(1.f));
      io::SaveImagePng(view.image_path, image);
      scene.views.push_back(view);
    }
    io::WriteSceneAsTransforms(scene, dir_ / "scene/transforms.json");
    // The same cameras moved far away looking elsewhere: nothing visible.
    for (auto& v : scene.views) v.cam_from_world.translation() += Eigen::Vector3d(0, 0, -100);
    fs::create_directories(dir_ / "away");
    io::WriteSceneAsTransforms(scene, dir_ / "away/transforms.json");
    for (int k : {0, 2, 9}) WriteTextAtomically(dir_ / ("materials_" + std::to_string(k) + ".json"), MaterialsJson(k));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  // Runs pugs_sources, labels the sources by height (z > 0 wood) and saves them as clip/sources.pcd.
  void MakeLabelledSources() {
    ASSERT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("scene") + " " + P("src") + " --voxel 0.15"), 0);
    GaussianCloud sources = io::LoadGaussianPcd(dir_ / "src/sources.pcd");
    for (auto& s : sources) s.mat_prob[s.z > 0 ? 0 : 1] = 1.f;
    io::SaveGaussianPcd(dir_ / "clip/sources.pcd", sources);
  }
  fs::path dir_;
};

TEST_F(FiltersApps, SourcesWritesCloudAndVisibility) {
  ASSERT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("scene") + " " + P("out") + " --voxel 0.15"), 0);
  const GaussianCloud sources = io::LoadGaussianPcd(dir_ / "out/sources.pcd");
  const SourceVisibility visibility = ReadSourceVisibility(dir_ / "out/visibility.json");
  ASSERT_GT(sources.size(), 20u);
  EXPECT_EQ(visibility.views_of_point.size(), sources.size());
  EXPECT_EQ(visibility.views.size(), 6u);
  EXPECT_EQ(visibility.mode, "rendered-depth");
  EXPECT_GT(visibility.tolerance_m, 0.0);
  // Every kept source is seen, and no view sees the whole sphere (the far side is occluded).
  std::size_t pairs = 0;
  for (const auto& views : visibility.views_of_point) {
    EXPECT_FALSE(views.empty());
    pairs += views.size();
  }
  EXPECT_LT(pairs, 6 * sources.size());
  for (const std::size_t count : PerViewCounts(visibility)) EXPECT_LT(count, sources.size());
  // Sources are real Gaussians of the input.
  const GaussianCloud input = io::LoadGaussianPcd(dir_ / "gaussians.pcd");
  for (const auto& s : sources) {
    bool found = false;
    for (const auto& p : input) found |= p.x == s.x && p.y == s.y && p.z == s.z && p.feat[0] == s.feat[0];
    EXPECT_TRUE(found);
  }
  // Reference mode runs and is labelled.
  ASSERT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("scene") + " " + P("z") + " --voxel 0.15 --occlusion zbuffer"), 0);
  EXPECT_EQ(ReadSourceVisibility(dir_ / "z/visibility.json").mode, "zbuffer");
}

TEST_F(FiltersApps, SourcesRefusesWithoutLeavingOutputs) {
  std::string err;
  EXPECT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("away") + " " + P("a"), &err), 1);
  EXPECT_NE(err.find("no source point is visible"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "a"));
  EXPECT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("scene") + " " + P("b") + " --occlusion magic"), 2);
  EXPECT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("scene") + " " + P("b") + " --voxel 0"), 2);
  EXPECT_EQ(RunApp("pugs_sources", P("missing.pcd") + " " + P("scene") + " " + P("b"), &err), 1);
  EXPECT_NE(err.find("missing.pcd"), std::string::npos) << err;
  EXPECT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("nowhere") + " " + P("b")), 1);
  EXPECT_FALSE(fs::exists(dir_ / "b"));
}

TEST_F(FiltersApps, PropagateLabelsEveryOpaqueGaussian) {
  MakeLabelledSources();
  for (const std::string method : {"softmax", "argmax", "knn"}) {
    const std::string out = P("prop_" + method);
    ASSERT_EQ(RunApp("pugs_propagate", P("gaussians.pcd") + " " + P("clip/sources.pcd") + " " + P("materials_2.json") +
                                        " " + out + " --method " + method + " --scene " + P("scene") +
                                        " --render-views 2"),
              0)
        << method;
    const GaussianCloud result = io::LoadGaussianPcd(fs::path(out) / "gaussians.pcd");
    ASSERT_EQ(result.size(), 1200u);
    std::size_t correct = 0;
    for (const auto& p : result) correct += p.material == (p.z > 0 ? 0u : 1u);
    // Features separate the halves exactly; xyz 1-NN errs in a band around the equator
    // (sources are one per voxel of 0.05 m on a sphere of radius 0.1: measured 908 of 1200).
    EXPECT_GE(correct, method == "knn" ? 720u : 1200u) << method;
    const auto report = nlohmann::json::parse(ReadTextFile(fs::path(out) / "propagate.json"));
    EXPECT_EQ(report["format"], "pugs.propagate/1");
    EXPECT_EQ(report["method"], method);
    EXPECT_EQ(report["targets"], 1200);
    EXPECT_EQ(report["materials"].size(), 2u);
    ASSERT_EQ(report["material_maps"].size(), 2u);
    for (const auto& name : report["material_maps"]) {
      const io::Image map = io::LoadImage(fs::path(out) / name.get<std::string>());
      EXPECT_GT(map.rgb.cols, 48);  // image + legend panel
    }
  }
  // Orbit cameras when no scene is given.
  ASSERT_EQ(RunApp("pugs_propagate", P("gaussians.pcd") + " " + P("clip/sources.pcd") + " " + P("materials_2.json") + " " +
                                      P("orbit") + " --render-views 1 --render-size 64"),
            0);
  EXPECT_TRUE(fs::exists(dir_ / "orbit/material_map_orbit_00.png"));
  // A rerun with fewer pictures leaves only its own.
  ASSERT_EQ(RunApp("pugs_propagate", P("gaussians.pcd") + " " + P("clip/sources.pcd") + " " + P("materials_2.json") +
                                         " " + P("orbit") + " --render-views 0"),
            0);
  EXPECT_FALSE(fs::exists(dir_ / "orbit/material_map_orbit_00.png"));
  EXPECT_TRUE(fs::exists(dir_ / "orbit/propagate.json"));
}

TEST_F(FiltersApps, PropagateCountsUniformSourcesAsTiedNotAsTheFirstMaterial) {
  // As after pugs_clip's uniform fallback: every source 1/2, 1/2.
  ASSERT_EQ(RunApp("pugs_sources", P("gaussians.pcd") + " " + P("scene") + " " + P("src") + " --voxel 0.15"),
            0);
  GaussianCloud sources = io::LoadGaussianPcd(dir_ / "src/sources.pcd");
  for (auto& s : sources) s.mat_prob[0] = s.mat_prob[1] = 0.5f;
  io::SaveGaussianPcd(dir_ / "clip/sources.pcd", sources);
  ASSERT_EQ(RunApp("pugs_propagate", P("gaussians.pcd") + " " + P("clip/sources.pcd") + " " +
                                         P("materials_2.json") + " " + P("tied") + " --scene " + P("scene") +
                                         " --render-views 1"),
            0);
  const auto report = nlohmann::json::parse(ReadTextFile(dir_ / "tied/propagate.json"));
  EXPECT_EQ(report["tied_targets"], 1200);
  for (const auto& m : report["materials"]) EXPECT_EQ(m["targets"], 0) << m["name"];
  // The map draws them grey (the tied colour), not in material 0's colour.
  const io::Image map = io::LoadImage(dir_ / "tied" / report["material_maps"][0].get<std::string>());
  const Eigen::Vector3f grey = MaterialColour(kNoMaterial), first = MaterialColour(0);
  std::size_t grey_pixels = 0, first_pixels = 0;
  for (int y = 0; y < map.rgb.rows; ++y)
    for (int x = 0; x < map.rgb.cols - 190; ++x) {  // the image, not the legend panel
      const cv::Vec3f c = map.rgb.at<cv::Vec3f>(y, x);
      const auto near = [&](const Eigen::Vector3f& want) {
        return std::abs(c[0] - want[0]) < 0.02f && std::abs(c[1] - want[1]) < 0.02f &&
               std::abs(c[2] - want[2]) < 0.02f;
      };
      grey_pixels += near(grey);
      first_pixels += near(first);
    }
  EXPECT_GT(grey_pixels, 100u);
  EXPECT_EQ(first_pixels, 0u);
  // Labelled sources give no tie.
  MakeLabelledSources();
  ASSERT_EQ(RunApp("pugs_propagate", P("gaussians.pcd") + " " + P("clip/sources.pcd") + " " +
                                         P("materials_2.json") + " " + P("won") + " --render-views 0"),
            0);
  EXPECT_EQ(nlohmann::json::parse(ReadTextFile(dir_ / "won/propagate.json"))["tied_targets"], 0);
}

TEST_F(FiltersApps, PropagateRefusesBadInputs) {
  MakeLabelledSources();
  const std::string g = P("gaussians.pcd"), s = P("clip/sources.pcd");
  std::string err;
  EXPECT_EQ(RunApp("pugs_propagate", g + " " + s + " " + P("materials_0.json") + " " + P("a"), &err), 1);
  EXPECT_NE(err.find("\"materials\" is empty"), std::string::npos) << err;
  EXPECT_EQ(RunApp("pugs_propagate", g + " " + s + " " + P("materials_9.json") + " " + P("a"), &err), 1);
  EXPECT_NE(err.find("at most 8"), std::string::npos) << err;
  // Unlabelled sources (pugs_sources output straight in).
  EXPECT_EQ(RunApp("pugs_propagate", g + " " + P("src/sources.pcd") + " " + P("materials_2.json") + " " + P("a"), &err), 1);
  EXPECT_NE(err.find("material probabilities"), std::string::npos) << err;
  // Features all zero: the feature methods refuse; knn works.
  EXPECT_EQ(RunApp("pugs_propagate", P("no_features.pcd") + " " + s + " " + P("materials_2.json") + " " + P("a"), &err), 1);
  EXPECT_NE(err.find("region feature"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "a"));
  EXPECT_EQ(RunApp("pugs_propagate", g + " " + s + " " + P("materials_2.json") + " " + P("b") + " --method magic"), 2);
  EXPECT_EQ(RunApp("pugs_propagate", g + " " + s + " " + P("materials_2.json") + " " + P("b") + " --temperature 0"), 2);
  EXPECT_EQ(RunApp("pugs_propagate", g + " " + s + " " + P("materials_2.json") + " " + P("b") + " --opacity-threshold 1"), 2);
  EXPECT_EQ(RunApp("pugs_propagate", P("missing.pcd") + " " + s + " " + P("materials_2.json") + " " + P("b")), 1);
  EXPECT_FALSE(fs::exists(dir_ / "b"));
  EXPECT_EQ(RunApp("pugs_propagate", P("no_features.pcd") + " " + s + " " + P("materials_2.json") + " " + P("c") +
                                      " --method knn --render-views 0"),
            0);
}

}  // namespace
}  // namespace pugs::filters
