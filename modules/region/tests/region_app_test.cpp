// bin/pugs_region_features and bin/pugs_segment end to end on the two-part object written to
// disk (scene, Gaussians, masks): outputs, geometry bit-identical, exit codes and messages, and
// no output on a refusal (masks of the wrong size, an empty mask set, bad options).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/mesh.h"
#include "pugs/io/scene.h"
#include "pugs/masks/mask_set.h"
#include "two_part_scene.h"

namespace pugs::region {
namespace {

const std::filesystem::path kBin = std::filesystem::path(PUGS_BINARY_DIR) / "bin";

struct RunResult {
  int code = -1;
  std::string output;
};

RunResult RunApp(const std::string& app, const std::string& args, const std::filesystem::path& log) {
  const std::string cmd = (kBin / app).string() + " " + args + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  r.output.assign(std::istreambuf_iterator<char>(in), {});
  return r;
}

class RegionApps : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kBin / "pugs_region_features") || !std::filesystem::exists(kBin / "pugs_segment"))
      GTEST_SKIP() << "apps not built";
    dir_ = std::filesystem::temp_directory_path() / ("pugs_region_app_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "scene/images");
    cloud_ = testing::TwoPartCloud(120, &parts_);
    io::SaveGaussianPcd(dir_ / "gaussians.pcd", cloud_);
    const std::vector<FeatureView> views = testing::TwoPartViews(cloud_, 6, 40);
    io::Scene scene;
    std::vector<masks::MaskSet> sets;
    for (const FeatureView& v : views) {
      io::View view;
      view.name = v.name;
      view.image_path = dir_ / "scene/images" / v.name;
      cv::imwrite(view.image_path.string(), cv::Mat(40, 40, CV_8UC4, cv::Scalar(80, 80, 80, 255)));
      view.camera = io::Camera::Pinhole(40, 40, v.camera.fx, v.camera.fy, v.camera.cx, v.camera.cy);
      Eigen::Matrix3d R;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) R(r, c) = v.camera.R[3 * r + c];
      view.cam_from_world = Rigid3d::Identity();
      view.cam_from_world.linear() = R;
      view.cam_from_world.translation() = Eigen::Vector3d(v.camera.t[0], v.camera.t[1], v.camera.t[2]);
      scene.views.push_back(view);
      masks::MaskSet set;
      set.image = v.name;
      set.width = set.height = 40;
      for (const auto& m : v.masks) set.masks.push_back(masks::MakeMask(m.Full()));
      sets.push_back(set);
    }
    io::WriteSceneAsTransforms(scene, dir_ / "scene/transforms.json");
    const nlohmann::json provenance = {{"provider", "test"}, {"options", nlohmann::json::object()}};
    masks::WriteMaskSets(dir_ / "masks", sets, provenance);
    // Wrong size: the same masks at 20x20.
    std::vector<masks::MaskSet> small = sets;
    for (auto& s : small) {
      s.width = s.height = 20;
      for (auto& m : s.masks) m = masks::MakeMask(cv::Mat1b(20, 20, uchar(255)));
    }
    masks::WriteMaskSets(dir_ / "masks_small", small, provenance);
    // An empty mask set: images listed, no masks.
    std::vector<masks::MaskSet> empty = sets;
    for (auto& s : empty) s.masks.clear();
    masks::WriteMaskSets(dir_ / "masks_empty", empty, provenance);
    // A mesh: one box per part (x < 0: part 1, x > 0: part 2).
    std::ofstream ply(dir_ / "mesh.ply");
    ply << "ply\nformat ascii 1.0\nelement vertex 16\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 4\nproperty list uchar int vertex_indices\nproperty uchar part_id\nend_header\n";
    for (int part = 0; part < 2; ++part) {
      const double cx = part == 0 ? -0.3 : 0.3;
      for (int k = 0; k < 8; ++k) ply << cx + ((k & 1) ? 0.2 : -0.2) << " " << ((k & 2) ? 0.25 : -0.25) << " " << ((k & 4) ? 0.25 : -0.25) << "\n";
    }
    ply << "3 0 1 2 1\n3 4 5 6 1\n3 8 9 10 2\n3 12 13 14 2\n";
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
  GaussianCloud cloud_;
  std::vector<int> parts_;
};

TEST_F(RegionApps, TrainsSegmentsAndScores) {
  const RunResult r = RunApp("pugs_region_features",
                          P("gaussians.pcd") + " " + P("scene") + " " + P("masks") + " " + P("out") +
                              " --iterations 120 --pixels 200 --lr 0.01 --feature-images -1 --threads 1",
                          dir_ / "log1.txt");
  ASSERT_EQ(r.code, 0) << r.output;
  const GaussianCloud trained = io::LoadGaussianPcd(dir_ / "out/gaussians.pcd");
  ASSERT_EQ(trained.size(), cloud_.size());
  bool any_feature = false;
  for (std::size_t i = 0; i < cloud_.size(); ++i) {
    EXPECT_EQ(std::memcmp(&trained[i].x, &cloud_[i].x, 3 * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(trained[i].rot, cloud_[i].rot, sizeof cloud_[i].rot), 0);
    EXPECT_EQ(std::memcmp(trained[i].scale, cloud_[i].scale, sizeof cloud_[i].scale), 0);
    EXPECT_EQ(trained[i].opacity, cloud_[i].opacity);
    EXPECT_EQ(std::memcmp(trained[i].f_dc, cloud_[i].f_dc, sizeof cloud_[i].f_dc), 0);
    any_feature |= trained[i].feat[0] != 0;
  }
  EXPECT_TRUE(any_feature);
  const auto doc = nlohmann::json::parse(ReadTextFile(dir_ / "out/region_features.json"));
  EXPECT_EQ(doc["format"], "pugs.region_features/1");
  EXPECT_EQ(doc["iterations_done"], 120);
  EXPECT_EQ(doc["loss"].size(), 120u);
  EXPECT_EQ(doc["feature_images"].size(), 6u);
  const cv::Mat png = cv::imread((dir_ / "out/features/view_0.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(png.cols, 40);
  EXPECT_EQ(png.channels(), 3);

  const RunResult s = RunApp("pugs_segment", P("out/gaussians.pcd") + " " + P("seg") + " --mesh " + P("mesh.ply"), dir_ / "log2.txt");
  ASSERT_EQ(s.code, 0) << s.output;
  const auto seg = nlohmann::json::parse(ReadTextFile(dir_ / "seg/segments.json"));
  EXPECT_EQ(seg["format"], "pugs.segments/1");
  EXPECT_EQ(seg["clusters"], 2);
  EXPECT_EQ(seg["labels"].size(), cloud_.size());
  EXPECT_GT(seg["ground_truth"]["ari"].get<double>(), 0.9);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "seg/segments.ply"));
  const std::vector<std::string> props = io::PlyVertexProperties(dir_ / "seg/segments.ply");
  EXPECT_EQ(props.back(), "part");
  // Position only, fixed k.
  const RunResult b = RunApp("pugs_segment", P("gaussians.pcd") + " " + P("seg_pos") + " --position-only --clusters 2", dir_ / "log3.txt");
  ASSERT_EQ(b.code, 0) << b.output;
  EXPECT_EQ(nlohmann::json::parse(ReadTextFile(dir_ / "seg_pos/segments.json"))["space"], "position");
}

TEST_F(RegionApps, RefusesBadInputsWithoutOutputs) {
  const std::string base = P("gaussians.pcd") + " " + P("scene") + " ";
  RunResult r = RunApp("pugs_region_features", base + P("masks_small") + " " + P("o1") + " --iterations 2", dir_ / "l1");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("masks are 20x20 but image view_0.png is 40x40"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "o1"));
  r = RunApp("pugs_region_features", base + P("masks_empty") + " " + P("o2") + " --iterations 2", dir_ / "l2");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("no non-empty mask"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "o2"));
  r = RunApp("pugs_region_features", base + P("no_masks_here") + " " + P("o3"), dir_ / "l3");
  EXPECT_EQ(r.code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "o3"));
  r = RunApp("pugs_region_features", base + P("masks") + " " + P("o4") + " --loss nonsense", dir_ / "l4");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--loss"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "o4"));
  r = RunApp("pugs_region_features", base + P("masks") + " " + P("o5") + " --dropout 20", dir_ / "l5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("dropout_neighbours must be <= neighbours"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "o5"));
  // pugs_segment: untrained features, bad --clusters, missing mesh.
  r = RunApp("pugs_segment", P("gaussians.pcd") + " " + P("s1"), dir_ / "l6");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("feat all zero or not finite"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "s1"));
  r = RunApp("pugs_segment", P("gaussians.pcd") + " " + P("s2") + " --position-only --clusters two", dir_ / "l7");
  EXPECT_EQ(r.code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "s2"));
  r = RunApp("pugs_segment", P("gaussians.pcd") + " " + P("s3") + " --position-only --mesh " + P("none.ply"), dir_ / "l8");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("none.ply"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "s3"));
}

}  // namespace
}  // namespace pugs::region
