// Reproducibility (issue 12, docs/reliability.md): the same inputs, seed and thread count give
// bit-identical outputs across two runs of every stage app that writes Gaussians, pictures or
// numbers (pugs_reconstruct, pugs_convert, pugs_volume, pugs_masks, pugs_region_features,
// pugs_segment, pugs_sources, pugs_clip, pugs_propagate); a different thread count changes
// nothing beyond the documented tolerance of each stage (kStageThreadTolerance below).
// Only timings may differ.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "../modules/io/tests/test_util.h"
#include "pugs/io/gaussian_io.h"

namespace {

namespace fs = std::filesystem;
using pugs::io::testing::ReadBytes;
using pugs::io::testing::TempDir;

// Largest difference a different --threads may make, per stage (docs/reliability.md).
constexpr float kReconstructThreadTolerance = 0.0f;

fs::path App(const std::string& name) { return fs::path(PUGS_BINARY_DIR) / "bin" / name; }

int RunCommand(const std::string& command) {
  const int status = std::system((command + " > /dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Keys whose values are measurements of time or the thread count itself.
const std::set<std::string>& VolatileKeys() {
  static const std::set<std::string> keys = {"timings_s", "timing", "seconds", "ms", "threads"};
  return keys;
}

nlohmann::json WithoutVolatile(nlohmann::json j) {
  if (j.is_object()) {
    nlohmann::json out = nlohmann::json::object();
    for (auto& [k, v] : j.items())
      if (!VolatileKeys().count(k)) out[k] = WithoutVolatile(v);
    return out;
  }
  if (j.is_array())
    for (auto& v : j) v = WithoutVolatile(v);
  return j;
}

nlohmann::json ReadJson(const fs::path& p) { return nlohmann::json::parse(ReadBytes(p)); }

// Same structure and strings, numbers equal within `relative` (recursive).
bool NearlyEqualJson(const nlohmann::json& a, const nlohmann::json& b, double relative) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    return std::abs(x - y) <= relative * std::max(std::abs(x), std::abs(y));
  }
  if (a.type() != b.type() || a.size() != b.size()) return false;
  if (a.is_object()) {
    for (auto& [k, v] : a.items())
      if (!b.contains(k) || !NearlyEqualJson(v, b[k], relative)) return false;
    return true;
  }
  if (a.is_array()) {
    for (std::size_t i = 0; i < a.size(); ++i)
      if (!NearlyEqualJson(a[i], b[i], relative)) return false;
    return true;
  }
  return a == b;
}

// The stored values of a Gaussian, without the struct's padding (PCL's data[3], data_n[3]
// and the tail: never written by the PCD reader, so they hold whatever the allocation held).
std::vector<float> FieldValues(const pugs::GaussianPoint& p) {
  std::vector<float> v = {p.x, p.y, p.z, p.normal_x, p.normal_y, p.normal_z, p.opacity,
                          static_cast<float>(p.material)};
  auto add = [&](const float* values, std::size_t n) { v.insert(v.end(), values, values + n); };
  add(p.f_dc, 3);
  add(p.f_rest, std::size(p.f_rest));
  add(p.scale, 3);
  add(p.rot, 4);
  add(p.feat, std::size(p.feat));
  add(p.mat_prob, std::size(p.mat_prob));
  for (const float* pair : {p.density, p.young, p.hardness, p.friction}) add(pair, 2);
  return v;
}

// Largest absolute difference over every field of two clouds (inf if sizes differ).
float MaxFieldDifference(const pugs::GaussianCloud& a, const pugs::GaussianCloud& b) {
  if (a.size() != b.size()) return INFINITY;
  float worst = 0.0f;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::vector<float> fa = FieldValues(a[i]), fb = FieldValues(b[i]);
    for (std::size_t k = 0; k < fa.size(); ++k) {
      if (std::isnan(fa[k]) && std::isnan(fb[k])) continue;
      if (std::isnan(fa[k]) != std::isnan(fb[k])) return INFINITY;
      worst = std::max(worst, std::fabs(fa[k] - fb[k]));
    }
  }
  return worst;
}

class Reproducibility : public ::testing::Test {
 protected:
  // Three tiny reconstructions of the mug (16x downscaled pixels, 60 iterations):
  // threads 1 twice, threads 2 once.
  static void SetUpTestSuite() {
    dir_ = new TempDir("reproducibility");
    if (!fs::exists(App("pugs_reconstruct"))) return;
    const std::string scene = std::string(PUGS_SOURCE_DIR) + "/samples/scenes/pugs_mug_0001";
    for (const auto& [name, threads] : {std::pair{"a", 1}, {"b", 1}, {"c", 2}}) {
      const std::string command = App("pugs_reconstruct").string() + " " + scene + " " + (*dir_ / name).string() +
                                  " --iterations 60 --downscale 4 --seed 5 --threads " + std::to_string(threads);
      codes_[name[0] - 'a'] = RunCommand(command);
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!fs::exists(App("pugs_reconstruct"))) GTEST_SKIP() << "pugs_reconstruct is not built";
    for (int code : codes_) ASSERT_EQ(code, 0) << "a reconstruction failed";
  }
  static fs::path Out(const char* run) { return *dir_ / run; }

  static inline TempDir* dir_ = nullptr;
  static inline int codes_[3] = {-1, -1, -1};
};

TEST_F(Reproducibility, ReconstructSameSeedAndThreadsIsBitIdentical) {
  for (const char* file : {"gaussians.pcd", "point_cloud.ply", "loss_curve.png"})
    EXPECT_EQ(ReadBytes(Out("a") / file), ReadBytes(Out("b") / file)) << file;
  EXPECT_EQ(WithoutVolatile(ReadJson(Out("a") / "training.json")),
            WithoutVolatile(ReadJson(Out("b") / "training.json")));
}

TEST_F(Reproducibility, ReconstructThreadCountStaysWithinTolerance) {
  const auto one = pugs::io::LoadGaussianPcd(Out("a") / "gaussians.pcd");
  const auto two = pugs::io::LoadGaussianPcd(Out("c") / "gaussians.pcd");
  ASSERT_FALSE(one.empty());
  EXPECT_LE(MaxFieldDifference(one, two), kReconstructThreadTolerance);
  if (kReconstructThreadTolerance == 0.0f) {
    EXPECT_EQ(ReadBytes(Out("a") / "gaussians.pcd"), ReadBytes(Out("c") / "gaussians.pcd"));
  }
  EXPECT_EQ(WithoutVolatile(ReadJson(Out("a") / "training.json")),
            WithoutVolatile(ReadJson(Out("c") / "training.json")));
}

TEST_F(Reproducibility, ConvertIsBitIdenticalInEveryEncoding) {
  if (!fs::exists(App("pugs_convert"))) GTEST_SKIP() << "pugs_convert is not built";
  const std::string in = (Out("a") / "point_cloud.ply").string();
  for (const char* encoding : {"ascii", "binary", "binary_compressed"}) {
    for (const char* run : {"1", "2"}) {
      const fs::path out = *dir_ / (std::string("convert_") + encoding + run + ".pcd");
      ASSERT_EQ(RunCommand(App("pugs_convert").string() + " " + in + " " + out.string() + " --pcd-encoding " + encoding), 0);
    }
    EXPECT_EQ(ReadBytes(*dir_ / (std::string("convert_") + encoding + "1.pcd")),
              ReadBytes(*dir_ / (std::string("convert_") + encoding + "2.pcd")))
        << encoding;
  }
}

TEST_F(Reproducibility, VolumeIsIdenticalAcrossRunsAndThreadCounts) {
  if (!fs::exists(App("pugs_volume"))) GTEST_SKIP() << "pugs_volume is not built";
  const std::string in = (Out("a") / "gaussians.pcd").string();
  for (const auto& [name, threads] : {std::pair{"v1", 1}, {"v1b", 1}, {"v2", 2}}) {
    ASSERT_EQ(RunCommand(App("pugs_volume").string() + " " + in + " " + (*dir_ / name).string() +
                  " --no-vdb --opacity-threshold 0.3 --occupancy-opacity 0.3 --threads " + std::to_string(threads)),
              0);
  }
  const auto reference = WithoutVolatile(ReadJson(*dir_ / "v1" / "volume.json"));
  EXPECT_EQ(reference, WithoutVolatile(ReadJson(*dir_ / "v1b" / "volume.json")));
  // Across thread counts the CGAL convex-hull volume can differ in its last bit (measured
  // 0.0028758748053204332 vs ...433 on the pan); everything else is identical.
  EXPECT_TRUE(NearlyEqualJson(reference, WithoutVolatile(ReadJson(*dir_ / "v2" / "volume.json")), 1e-12));
}

// ---------------------------------------------------------------------------------------
// The later stages (masks, region features, segment, sources, clip, propagate), each on tiny inputs (the mug with 2 or 4 views, 2000 of its mesh-sampled
// Gaussians): run a and b at 1 thread, run c at 2 threads. Every stage reads run a's upstream
// outputs, so a difference is the stage's own.

// Largest difference of any float in a stage's PCD between 1 and 2 threads (measured
// 2026-12-13, docs/reliability.md): zero, the bytes are compared too.
const std::map<std::string, float> kStageThreadTolerance = {
    {"masks", 0.0f}, {"features", 0.0f}, {"segments", 0.0f},
    {"sources", 0.0f}, {"clip", 0.0f}, {"propagate", 0.0f}};

// Relative paths of every file under `dir`.
std::set<std::string> FilesUnder(const fs::path& dir) {
  std::set<std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.insert(fs::relative(e.path(), dir).string());
  return out;
}

// The files of two output folders that differ (JSON compared without timings); empty = same.
std::vector<std::string> DifferingFiles(const fs::path& a, const fs::path& b) {
  std::vector<std::string> differing;
  const std::set<std::string> files = FilesUnder(a);
  if (files != FilesUnder(b)) return {"(the file lists differ)"};
  for (const std::string& f : files) {
    if (f.size() > 5 && f.compare(f.size() - 5, 5, ".json") == 0) {
      if (WithoutVolatile(ReadJson(a / f)) != WithoutVolatile(ReadJson(b / f))) differing.push_back(f);
    } else if (ReadBytes(a / f) != ReadBytes(b / f)) {
      differing.push_back(f);
    }
  }
  return differing;
}

class StageReproducibility : public ::testing::Test {
 protected:
  static bool Built() {
    for (const char* app : {"pugs_masks", "pugs_region_features", "pugs_segment", "pugs_vlm", "pugs_sources",
                            "pugs_clip", "pugs_propagate"})
      if (!fs::exists(App(app))) return false;
    return true;
  }
  static void SetUpTestSuite() {
    dir_ = new TempDir("stage_reproducibility");
    if (!Built()) return;
    const fs::path mug = fs::path(PUGS_SOURCE_DIR) / "samples/scenes/pugs_mug_0001";
    const fs::path& d = dir_->path();
    // Tiny scenes: every 24th / 12th view of the mug, its images and part labels linked.
    const nlohmann::json transforms = ReadJson(mug / "transforms.json");
    for (const auto& [name, step] : {std::pair{"tiny2", 24}, {"tiny4", 12}}) {
      nlohmann::json doc = transforms;
      doc["frames"] = nlohmann::json::array();
      for (std::size_t i = 0; i < transforms["frames"].size(); i += step) doc["frames"].push_back(transforms["frames"][i]);
      fs::create_directories(d / name);
      std::ofstream(d / name / "transforms.json") << doc.dump(1);
      for (const char* entry : {"images", "gt", "ground_truth.json"}) fs::create_symlink(mug / entry, d / name / entry);
    }
    const pugs::GaussianCloud all = pugs::io::LoadGaussianPly(mug / "gaussians_on_mesh.ply");
    pugs::GaussianCloud small;
    for (std::size_t i = 0; i < all.size(); i += 5) small.push_back(all[i]);
    pugs::io::SaveGaussianPcd(d / "small.pcd", small, pugs::io::PcdEncoding::kBinary);
    const std::string tiny2 = (d / "tiny2").string(), tiny4 = (d / "tiny4").string();
    const std::string a = (d / "a").string(), materials = (d / "materials.json").string();
    ok_ = RunCommand(App("pugs_vlm").string() + " " + mug.string() + " " + materials + " --response " +
                     (mug / "reference_answer.json").string() + " --no-cache") == 0;
    for (const auto& [run, threads] : {std::pair{"a", 1}, {"b", 1}, {"c", 2}}) {
      const std::string out = (d / run).string(), t = " --threads " + std::to_string(threads);
      // Run a makes the inputs of every later stage; b and c read them too.
      for (const std::string& command : {
               App("pugs_masks").string() + " " + tiny2 + " " + out + "/masks" + t,
               App("pugs_region_features").string() + " " + (d / "small.pcd").string() + " " + tiny2 + " " + a +
                   "/masks " + out + "/features --iterations 20 --feature-images 1 --seed 3" + t,
               App("pugs_segment").string() + " " + a + "/features/gaussians.pcd " + out + "/segments --clusters 3" + t,
               App("pugs_sources").string() + " " + a + "/features/gaussians.pcd " + tiny4 + " " + out + "/sources" + t,
               App("pugs_clip").string() + " " + a + "/sources/sources.pcd " + tiny4 + " " + materials + " " + out +
                   "/clip --part-labels" + t,
               App("pugs_propagate").string() + " " + a + "/features/gaussians.pcd " + a + "/clip/sources.pcd " +
                   materials + " " + out + "/propagate --render-views 1 --scene " + tiny4 + t}) {
        if (RunCommand(command) != 0) {
          ok_ = false;
          failed_ = command;
          return;
        }
      }
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!Built()) GTEST_SKIP() << "the stage apps are not built";
    ASSERT_TRUE(ok_) << "a stage run failed: " << failed_;
  }
  static fs::path Out(const char* run, const std::string& stage) { return dir_->path() / run / stage; }

  // Same seed and threads: bit-identical. 1 vs 2 threads: every PCD within the stage's
  // tolerance (bit-identical when it is zero), everything else identical.
  static void CheckStage(const std::string& stage, const std::string& pcd) {
    ASSERT_FALSE(FilesUnder(Out("a", stage)).empty()) << stage;
    EXPECT_EQ(DifferingFiles(Out("a", stage), Out("b", stage)), std::vector<std::string>{})
        << stage << ": two runs at 1 thread differ";
    const float tolerance = kStageThreadTolerance.at(stage);
    if (!pcd.empty()) {
      EXPECT_LE(MaxFieldDifference(pugs::io::LoadGaussianPcd(Out("a", stage) / pcd),
                                   pugs::io::LoadGaussianPcd(Out("c", stage) / pcd)),
                tolerance)
          << stage;
    }
    if (tolerance == 0.0f) {
      EXPECT_EQ(DifferingFiles(Out("a", stage), Out("c", stage)), std::vector<std::string>{})
          << stage << ": 1 and 2 threads differ";
    }
  }

  static inline TempDir* dir_ = nullptr;
  static inline bool ok_ = false;
  static inline std::string failed_;
};

// One test for the six stages: ctest runs every test in its own process, so separate tests
// would each run the whole chain again.
TEST_F(StageReproducibility, EveryLaterStageIsBitIdenticalAcrossRunsAndThreadCounts) {
  for (const auto& [stage, pcd] : std::vector<std::pair<std::string, std::string>>{
           {"masks", ""}, {"features", "gaussians.pcd"}, {"segments", ""}, {"sources", "sources.pcd"},
           {"clip", "sources.pcd"}, {"propagate", "gaussians.pcd"}}) {
    SCOPED_TRACE(stage);
    CheckStage(stage, pcd);
  }
}

}  // namespace
