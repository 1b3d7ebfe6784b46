// bin/pugs_volume end to end: outputs, exit codes, and no partial output on a refusal.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/io/gaussian_io.h"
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
                        R"({"materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": 0.0005})");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const char* name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

TEST_F(VolumeApp, WritesVolumeJsonAndGrids) {
  ASSERT_EQ(RunVolume(Path("sphere_probs.pcd") + " " + Path("out") + " --materials " + Path("materials.json") +
                " --levels 2 --alpha-radius 0.01"),
            0);
  const auto doc = nlohmann::json::parse(ReadTextFile(dir_ / "out/volume.json"));
  EXPECT_EQ(doc["format"], "pugs.volume/1");
  EXPECT_EQ(doc["convergence"].size(), 2u);
  EXPECT_EQ(doc["mass"][0]["name"], "paper");
  EXPECT_NEAR(doc["mass"][0]["mass_kg"]["mid"].get<double>(), 0.35, 1e-9);
  EXPECT_EQ(doc["volumes"].size(), 8u);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "out/occupancy.vdb"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "out/.pugs_volume_tmp"));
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
}

}  // namespace
}  // namespace pugs::volume
