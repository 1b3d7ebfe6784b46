// The promises every app makes, checked on the built binaries: exit codes (0 ok, 1 bad data,
// 2 bad options), one-line errors that name the file, and no output left behind on failure.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>

#include "../modules/io/tests/synthetic_scene.h"
#include "../modules/io/tests/test_util.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/scene.h"

namespace {

using pugs::io::testing::ReadBytes;
using pugs::io::testing::TempDir;
using pugs::io::testing::WriteBytes;

struct Result {
  int exit_code = -1;
  std::string out, err;
};

Result RunApp(const std::string& app, const std::string& args, const TempDir& dir) {
  const std::string out = (dir / "stdout.txt").string(), err = (dir / "stderr.txt").string();
  const std::string command = std::string(PUGS_BINARY_DIR) + "/bin/" + app + " " + args + " > " + out + " 2> " + err;
  const int status = std::system(command.c_str());
  Result result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = ReadBytes(out);
  result.err = ReadBytes(err);
  return result;
}

int Lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

// Runs a failing conversion and checks the contract.
void ExpectFailure(const std::string& app, const std::string& args, int code, const std::string& must_mention,
                   const std::filesystem::path& must_not_exist, const TempDir& dir) {
  const Result r = RunApp(app, "-q " + args, dir);
  EXPECT_EQ(r.exit_code, code) << args << "\n" << r.err;
  EXPECT_EQ(Lines(r.err), 1) << "expected a one-line error for " << args << ", got:\n" << r.err;
  EXPECT_NE(r.err.find(must_mention), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(must_not_exist)) << must_not_exist;
  // No temporary files left behind next to the output either.
  for (const auto& entry : std::filesystem::directory_iterator(must_not_exist.parent_path()))
    EXPECT_NE(entry.path().extension(), ".tmp") << "left " << entry.path();
}

TEST(Apps, HelpVersionAndMarkdown) {
  TempDir dir("apps_help");
  for (const char* app : {"pugs_info", "pugs_convert"}) {
    Result help = RunApp(app, "--help", dir);
    EXPECT_EQ(help.exit_code, 0);
    EXPECT_NE(help.out.find("Example:"), std::string::npos);
    EXPECT_NE(help.out.find("--threads"), std::string::npos);
    EXPECT_EQ(RunApp(app, "--version", dir).exit_code, 0);
    Result md = RunApp(app, "--help-md", dir);
    EXPECT_EQ(md.exit_code, 0);
    EXPECT_NE(md.out.find(std::string("### `") + app + "`"), std::string::npos);
  }
}

TEST(Apps, ConvertRoundTripsPlyPcdPlyAndWritesSplat) {
  TempDir dir("apps_convert");
  const pugs::GaussianCloud cloud = pugs::io::testing::RandomGaussians(64, 11, 2);
  pugs::io::SaveGaussianPly(dir / "in.ply", cloud);
  ASSERT_EQ(RunApp("pugs_convert", (dir / "in.ply").string() + " " + (dir / "mid.pcd").string(), dir).exit_code, 0);
  ASSERT_EQ(RunApp("pugs_convert", (dir / "mid.pcd").string() + " " + (dir / "out.ply").string(), dir).exit_code, 0);
  // Same properties and values; only the comment line (tool and version) is added.
  EXPECT_EQ(pugs::io::LoadGaussianPly(dir / "out.ply").size(), 64u);
  pugs::io::PlyWriteOptions plain;
  pugs::io::SaveGaussianPly(dir / "plain.ply", pugs::io::LoadGaussianPly(dir / "out.ply"), plain);
  EXPECT_EQ(ReadBytes(dir / "plain.ply"), ReadBytes(dir / "in.ply"));
  ASSERT_EQ(RunApp("pugs_convert", (dir / "mid.pcd").string() + " " + (dir / "c.splat").string(), dir).exit_code, 0);
  EXPECT_EQ(std::filesystem::file_size(dir / "c.splat"), 64u * 32u);
  const Result info = RunApp("pugs_info", (dir / "mid.pcd").string() + " --json", dir);
  EXPECT_EQ(info.exit_code, 0);
  EXPECT_NE(info.out.find("\"points\": 64"), std::string::npos) << info.out;
  EXPECT_NE(info.out.find("\"sh_degree_used\": 2"), std::string::npos) << info.out;
  const Result ply_info = RunApp("pugs_info", (dir / "in.ply").string() + " --json", dir);
  EXPECT_NE(ply_info.out.find("\"f_rest_23\""), std::string::npos) << ply_info.out;  // degree 2: 24 f_rest
}

// Large photos are trained downscaled, as 3DGS does above 1.6K: the factor is raised until the
// longer side fits --max-image-side, never lowered below --downscale.
TEST(Apps, ReconstructDownscalesImagesToFitTheLargestSide) {
  const std::string app = std::string(PUGS_BINARY_DIR) + "/bin/pugs_reconstruct";
  if (!std::filesystem::exists(app)) GTEST_SKIP() << "pugs_reconstruct is not built";
  TempDir dir("apps_max_side");
  const std::string mug = std::string(PUGS_SOURCE_DIR) + "/samples/scenes/pugs_mug_0001";  // 256 x 256
  auto used = [&](const std::string& name, const std::string& options) {
    const Result r = RunApp(
        "pugs_reconstruct",
        mug + " " + (dir / name).string() + " --iterations 2 --init-points 500 --threads 1 " + options, dir);
    EXPECT_EQ(r.exit_code, 0) << options << "\n" << r.err;
    const std::string json = ReadBytes(dir / name / "training.json");
    const auto at = json.find("\"downscale_used\": ");
    if (at == std::string::npos) return std::make_pair(-1, r.err);
    return std::make_pair(std::stoi(json.substr(at + 18)), r.err);
  };
  const auto [fit, fit_log] = used("fit", "--max-image-side 100");  // 256 / 3 = 85 <= 100 < 128
  EXPECT_EQ(fit, 3);
  EXPECT_NE(fit_log.find("--max-image-side 100"), std::string::npos) << fit_log;
  EXPECT_EQ(used("kept", "--downscale 4 --max-image-side 100").first, 4);
  EXPECT_EQ(used("default", "--downscale 2").first, 2);  // 1600 leaves the samples alone
  EXPECT_EQ(used("unlimited", "--max-image-side 0 -q").first, 1);
  const Result bad =
      RunApp("pugs_reconstruct", "-q " + mug + " " + (dir / "bad").string() + " --max-image-side -1", dir);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad"));
}

TEST(Apps, ConvertSceneToColmapAndTransforms) {
  TempDir dir("apps_scene");
  const pugs::io::Scene scene = pugs::io::testing::SyntheticScene(3, dir / "s" / "images");
  pugs::io::WriteSceneAsTransforms(scene, dir / "s" / "transforms.json");
  ASSERT_EQ(RunApp("pugs_convert", (dir / "s").string() + " " + (dir / "s" / "sparse" / "0").string() +
                                       " --colmap-format txt", dir).exit_code, 0);
  EXPECT_TRUE(std::filesystem::exists(dir / "s" / "sparse" / "0" / "images.txt"));
  std::filesystem::remove(dir / "s" / "transforms.json");
  ASSERT_EQ(RunApp("pugs_convert", (dir / "s").string() + " " + (dir / "back.json").string(), dir).exit_code, 0);
  EXPECT_EQ(pugs::io::LoadScene(dir / "back.json").views.size(), 3u);
}

TEST(Apps, BadDataExitsOneWithAOneLineErrorAndNoOutput) {
  TempDir dir("apps_bad");
  const pugs::GaussianCloud cloud = pugs::io::testing::RandomGaussians(50, 12);
  pugs::io::SaveGaussianPcd(dir / "good.pcd", cloud, pugs::io::PcdEncoding::kBinary);
  const std::string pcd = ReadBytes(dir / "good.pcd");
  WriteBytes(dir / "truncated.pcd", pcd.substr(0, pcd.size() / 2));
  std::string lying = pcd;
  lying.replace(lying.find("COUNT 1 1 1 1 1 1 3 45"), 22, "COUNT 1 1 1 1 1 1 3 44");
  WriteBytes(dir / "wrong_count.pcd", lying);
  pugs::GaussianCloud nan_cloud = cloud;
  pugs::io::SaveGaussianPly(dir / "good.ply", cloud);
  std::string ply = ReadBytes(dir / "good.ply");
  ply.replace(ply.find("element vertex 50"), 17, "element vertex 51");
  WriteBytes(dir / "lying.ply", ply);
  WriteBytes(dir / "nan.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                              "property float z\nproperty float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\n"
                              "property float opacity\nproperty float scale_0\nproperty float scale_1\n"
                              "property float scale_2\nproperty float rot_0\nproperty float rot_1\nproperty float rot_2\n"
                              "property float rot_3\nend_header\n0 nan 0 0 0 0 0 0 0 0 1 0 0 0\n");
  const auto out = dir / "out" / "result.ply";
  std::filesystem::create_directories(out.parent_path());
  ExpectFailure("pugs_convert", (dir / "truncated.pcd").string() + " " + out.string(), 1, "truncated.pcd", out, dir);
  ExpectFailure("pugs_convert", (dir / "wrong_count.pcd").string() + " " + out.string(), 1, "COUNT 44", out, dir);
  ExpectFailure("pugs_convert", (dir / "lying.ply").string() + " " + out.string(), 1, "lying.ply", out, dir);
  ExpectFailure("pugs_convert", (dir / "nan.ply").string() + " " + out.string(), 1, "non-finite", out, dir);
  ExpectFailure("pugs_convert", (dir / "absent.ply").string() + " " + out.string(), 1, "absent.ply", out, dir);

  // Scenes: missing image, COLMAP model naming absent files, malformed transforms.json.
  const auto json_out = dir / "out" / "scene.json";
  const pugs::io::Scene scene = pugs::io::testing::SyntheticScene(2, dir / "s1" / "images");
  pugs::io::WriteSceneAsColmap(scene, dir / "s1" / "sparse" / "0", true);
  std::filesystem::remove(scene.views[0].image_path);
  ExpectFailure("pugs_convert", (dir / "s1").string() + " " + json_out.string(), 1, "does not exist", json_out, dir);
  std::filesystem::create_directories(dir / "s2");
  WriteBytes(dir / "s2" / "transforms.json", "{\"frames\": [ {\"file_path\": 3} ]");
  ExpectFailure("pugs_convert", (dir / "s2").string() + " " + json_out.string(), 1, "transforms.json", json_out, dir);
  ExpectFailure("pugs_info", (dir / "s2").string(), 1, "invalid JSON", json_out, dir);
}

TEST(Apps, BadOptionsExitTwo) {
  TempDir dir("apps_options");
  pugs::io::SaveGaussianPly(dir / "in.ply", pugs::io::testing::RandomGaussians(5, 13));
  const auto out = dir / "o.pcd";
  ExpectFailure("pugs_convert", (dir / "in.ply").string() + " " + out.string() + " --pcd-encoding zip", 2,
                "--pcd-encoding", out, dir);
  ExpectFailure("pugs_convert", (dir / "in.ply").string() + " " + out.string() + " --no-such-option", 2,
                "no-such-option", out, dir);
  ExpectFailure("pugs_convert", (dir / "in.ply").string(), 2, "output", out, dir);
  ExpectFailure("pugs_convert", (dir / "in.ply").string() + " " + out.string() + " -sh-degree 7", 2, "sh_degree", out, dir);
  ExpectFailure("pugs_convert", (dir / "in.ply").string() + " " + (dir / "o.json").string(), 2, "o.json",
                dir / "o.json", dir);
}

TEST(Apps, UnwritableOutputIsADataError) {
  TempDir dir("apps_unwritable");
  pugs::io::SaveGaussianPly(dir / "in.ply", pugs::io::testing::RandomGaussians(5, 14));
  const Result r = RunApp("pugs_convert", "-q " + (dir / "in.ply").string() + " /proc/pugs_no_such_dir/out.pcd", dir);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(Lines(r.err), 1) << r.err;
}

}  // namespace
