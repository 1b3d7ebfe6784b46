// bin/pugs_volume end to end: outputs, exit codes, and no partial output on a refusal.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/volume/occupancy.h"
#include "test_clouds.h"

namespace pugs::volume {
namespace {

const std::filesystem::path kBinary = std::filesystem::path(PUGS_BINARY_DIR) / "bin/pugs_volume";

int RunVolume(const std::string& args) {
  const int status = std::system((kBinary.string() + " " + args + " -q 2>/dev/null").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

class VolumeApp : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kBinary)) GTEST_SKIP() << "pugs_volume not built";
    dir_ = std::filesystem::temp_directory_path() / ("pugs_volume_app_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    GaussianCloud cloud = test::SolidSphere(0.05, 0.005);
    io::SaveGaussianPcd(dir_ / "sphere.pcd", cloud);
    for (auto& p : cloud) p.mat_prob[0] = 1.0f;
    io::SaveGaussianPcd(dir_ / "sphere_probs.pcd", cloud);
    WriteTextAtomically(dir_ / "materials.json",
                        R"({"materials": [{"name": "wood", "density_kg_m3": [600, 800], "thickness_m": [0.01, 0.02]}],
                            "pure_volume_m3": 0.0005})");
    std::filesystem::create_directories(dir_ / "maps");
    io::Image map;
    map.rgb = cv::Mat(32, 32, CV_32FC3, cv::Scalar(0.2f, 0.6f, 0.9f));
    io::SaveImagePng(dir_ / "maps/material_map_view_000.png", map);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const char* name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

TEST_F(VolumeApp, WritesVolumeJsonAndGrids) {
  ASSERT_EQ(RunVolume(Path("sphere_probs.pcd") + " " + Path("out") + " --materials " + Path("materials.json") +
                " --levels 2 --alpha-radius 0.01 --material-maps " + Path("maps")),
            0);
  const auto doc = nlohmann::json::parse(ReadTextFile(dir_ / "out/volume.json"));
  EXPECT_EQ(doc["format"], "pugs.volume/1");
  EXPECT_EQ(doc["convergence"].size(), 2u);
  EXPECT_EQ(doc["mass"][0]["name"], "paper");
  EXPECT_NEAR(doc["mass"][0]["mass_kg"]["mid"].get<double>(), 0.35, 1e-9);
  EXPECT_EQ(doc["volumes"].size(), 8u);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "out/occupancy.vdb"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "out/.pugs_volume_tmp"));
  // The report: pugs_eval reads id and mass_kg; the pipeline reads estimates.<name>.low_kg/high_kg.
  const auto report = nlohmann::json::parse(ReadTextFile(dir_ / "out/report.json"));
  EXPECT_EQ(report["format"], "pugs.report/1");
  EXPECT_EQ(report["id"], dir_.filename().string());  // the input's folder name
  EXPECT_NEAR(report["mass_kg"][0].get<double>(), 0.3, 1e-9);
  EXPECT_NEAR(report["mass_kg"][1].get<double>(), 0.4, 1e-9);
  for (const char* name : {"paper", "geometric", "thickness"}) {
    EXPECT_TRUE(report["estimates"][name]["low_kg"].is_number()) << name;
    EXPECT_TRUE(report["estimates"][name]["high_kg"].is_number()) << name;
  }
  EXPECT_EQ(report["inputs"][0]["sha256"].get<std::string>().size(), 64u);
  const std::string html = ReadTextFile(dir_ / "out/report.html");
  EXPECT_NE(html.find("material_map_view_000.png"), std::string::npos);
  // No scene: not capped by carving, and no known metric scale; both said.
  bool uncapped = false, scale = false;
  for (const auto& w : report["warnings"]) {
    uncapped |= w.get<std::string>().find("not capped") != std::string::npos;
    scale |= w.get<std::string>().find("metric scale") != std::string::npos;
  }
  EXPECT_TRUE(uncapped);
  EXPECT_TRUE(scale);
  // --id and --metric yes; --no-report writes only volume.json.
  ASSERT_EQ(RunVolume(Path("sphere_probs.pcd") + " " + Path("out2") + " --materials " + Path("materials.json") +
                " --levels 1 --no-hull --id ball_7 --metric yes --cap-up +z"),
            0);
  const auto second = nlohmann::json::parse(ReadTextFile(dir_ / "out2/report.json"));
  EXPECT_EQ(second["id"], "ball_7");
  EXPECT_TRUE(second["scale"]["metric"].get<bool>());
  EXPECT_EQ(second["occupancy"]["cap_up"], "+z");
  ASSERT_EQ(RunVolume(Path("sphere_probs.pcd") + " " + Path("out3") + " --levels 1 --no-report"), 0);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "out3/volume.json"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "out3/report.json"));
}

TEST_F(VolumeApp, GraspSectionFollowsTheGripperOptions) {
  GaussianCloud cloud = test::SolidSphere(0.05, 0.005);
  for (auto& p : cloud) {
    p.mat_prob[0] = 1.0f;
    p.young[0] = 8.0f, p.young[1] = 12.0f;
  }
  io::SaveGaussianPcd(dir_ / "sphere_young.pcd", cloud);
  ASSERT_EQ(RunVolume(Path("sphere_young.pcd") + " " + Path("g") + " --materials " + Path("materials.json") +
                " --levels 1 --no-hull --metric yes --gripper-width 0.14 --gripper-max-force 40 --grasp-friction 0.5"),
            0);
  const auto report = nlohmann::json::parse(ReadTextFile(dir_ / "g/report.json"));
  EXPECT_EQ(report["scale"]["source"], "user");
  const auto& g = report["grasp"];
  ASSERT_TRUE(g["available"].get<bool>()) << g.dump(2);
  EXPECT_EQ(g["stiffness_class"], "stiff");
  EXPECT_NEAR(g["gripper"]["width_m"].get<double>(), 0.14, 1e-12);
  EXPECT_NEAR(g["force_max_n"].get<double>(), 40.0, 1e-12);  // stiff 60 N, capped by the gripper
  EXPECT_NEAR(g["force_min_n"].get<double>(), 2 * 0.4 * 9.81 / (2 * 0.5), 1e-9);
  EXPECT_TRUE(g["friction"].is_null());
  EXPECT_NE(ReadTextFile(dir_ / "g/report.html").find("Grasp (parallel gripper)"), std::string::npos);
  // The default 85 mm gripper: the 0.1 m ball does not fit; --no-grasp leaves the section out.
  ASSERT_EQ(RunVolume(Path("sphere_young.pcd") + " " + Path("h") + " --materials " + Path("materials.json") +
                " --levels 1 --no-hull --metric yes"),
            0);
  const auto h = nlohmann::json::parse(ReadTextFile(dir_ / "h/report.json"));
  EXPECT_FALSE(h["grasp"]["fits"].get<bool>());
  EXPECT_FALSE(h["grasp"]["safe"].get<bool>());
  ASSERT_EQ(RunVolume(Path("sphere_young.pcd") + " " + Path("i") + " --levels 1 --no-hull --no-grasp"), 0);
  EXPECT_FALSE(nlohmann::json::parse(ReadTextFile(dir_ / "i/report.json")).contains("grasp"));
  EXPECT_EQ(RunVolume(Path("sphere_young.pcd") + " " + Path("j") + " --gripper-width 0"), 2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "j"));
}

TEST_F(VolumeApp, DensityOccupancyMode) {
  ASSERT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("d") + " --levels 1 --no-hull --no-report --occupancy-mode density"),
            0);
  const auto v = nlohmann::json::parse(ReadTextFile(dir_ / "d/volume.json"));
  bool found = false;
  for (const auto& volume : v["volumes"])
    if (volume["name"] == "occupied_shell") {
      found = true;
      EXPECT_EQ(volume["parameters"]["mode"], "density");
      EXPECT_NEAR(volume["parameters"]["density_threshold"].get<double>(), 0.5, 1e-12);
      EXPECT_GT(volume["volume_m3"].get<double>(), 0.0);
    }
  EXPECT_TRUE(found);
  // The density field is in the .vdb beside the BoolGrids (a FloatGrid: not a BoolGrid).
  EXPECT_GT(ReadVdbGridSummary(dir_ / "d/occupancy.vdb", "occupied").active_voxels, 0u);
  EXPECT_THROW(ReadVdbGridSummary(dir_ / "d/occupancy.vdb", "density"), DataError);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("e") + " --occupancy-mode sum"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("e") + " --occupancy-mode density --density-threshold 0"), 2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "e"));
}

TEST_F(VolumeApp, RefusesWithoutLeavingOutputs) {
  // Mass asked, no probabilities: exit 1.
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("a") + " --materials " + Path("materials.json")), 1);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "a"));
  // Over the memory cap: exit 2.
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("b") + " --voxel-size 1e-5 --max-memory-mb 10"), 2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "b"));
  // No opaque Gaussian: exit 1.
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("c") + " --opacity-threshold 0.995"), 1);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "c"));
  // A bad option: exit 2; a missing input: exit 1.
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("d") + " --sigma-k -1"), 2);
  EXPECT_EQ(RunVolume(Path("missing.pcd") + " " + Path("e")), 1);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "d"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "e"));
  // Bad capping axis or support side, bad --metric: exit 2; a missing scene or material-map
  // folder: exit 1.
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --cap-up up"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --support-plane below"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --support-plane +z --support-offset nan"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --free-space-tolerance -0.01"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --free-space-tolerance inf"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --metric maybe"), 2);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --scene " + Path("no_scene")), 1);
  EXPECT_EQ(RunVolume(Path("sphere.pcd") + " " + Path("f") + " --material-maps " + Path("no_maps")), 1);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "f"));
}

}  // namespace
}  // namespace pugs::volume
