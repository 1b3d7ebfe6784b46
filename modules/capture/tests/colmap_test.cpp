// The whole capture path with the real colmap (CPU) on the rendered capture: 30 frames of a
// textured object with an ArUco marker on a textured table -> scripts/capture_to_scene.sh ->
// scene -> scripts/pugs_run.sh -> report. Checks what issue 11 asks: masks IoU >= 0.85 against
// the truth, metric scale within 3 %, a full capture.json and a full report (scale source,
// mass, grasp). Prints the measured numbers (docs/capture.md quotes them).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cstdlib>

#include "pugs/capture/object.h"
#include "pugs/core/atomic_file.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "synthetic_capture.h"

namespace pugs::capture {
namespace {

TEST(CaptureColmap, RenderedCaptureGivesMasksMetricScaleAndAFullReport) {
  const std::filesystem::path binary = std::filesystem::path(PUGS_BINARY_DIR) / "bin/pugs_capture";
  if (!std::filesystem::exists(binary)) GTEST_SKIP() << "pugs_capture not built";
  ASSERT_EQ(std::system("command -v colmap > /dev/null 2>&1"), 0) << "colmap is not installed (scripts/setup.sh)";
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("pugs_capture_colmap_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const test::SyntheticCapture truth = test::RenderSyntheticCapture(dir / "capture");
  const std::string command = "bash " + std::string(PUGS_SOURCE_DIR) + "/scripts/capture_to_scene.sh --bin " +
                              binary.parent_path().string() + " " + (dir / "capture/images").string() + " " +
                              (dir / "scene").string() +
                              " --camera-model PINHOLE --threads 2 --marker-length 0.06 2> " +
                              (dir / "log.txt").string();
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadTextFile(dir / "log.txt");

  const auto doc = nlohmann::json::parse(ReadTextFile(dir / "scene/capture.json"));
  EXPECT_EQ(doc["scale"]["source"], "aruco");
  const io::Scene scene = io::LoadScene(dir / "scene");
  EXPECT_EQ(scene.source_format, "transforms-nerfstudio");
  EXPECT_GE(scene.views.size(), 25u) << "registered " << scene.views.size() << " of 30";  // 27 measured
  // Scale error: the similarity from our (metric) camera centres to the true ones.
  Eigen::Matrix3Xd ours(3, scene.views.size()), theirs(3, scene.views.size());
  double iou_sum = 0, iou_min = 1;
  for (std::size_t v = 0; v < scene.views.size(); ++v) {
    const auto& view = scene.views[v];
    const auto it = std::find(truth.names.begin(), truth.names.end(), view.name);
    ASSERT_NE(it, truth.names.end()) << view.name;
    ours.col(v) = CameraCentre(view.cam_from_world);
    theirs.col(v) = CameraCentre(truth.cam_from_world[it - truth.names.begin()]);
    const io::Image image = io::LoadViewImage(view);
    ASSERT_TRUE(image.has_alpha());
    const double iou = MaskIou(image.alpha > 0.5f, cv::imread((dir / "capture/gt_masks" / view.name).string(), cv::IMREAD_GRAYSCALE));
    iou_sum += iou;
    iou_min = std::min(iou_min, iou);
  }
  const Eigen::Matrix4d truth_from_ours = Eigen::umeyama(ours, theirs, true);
  const double scale = std::cbrt(truth_from_ours.topLeftCorner<3, 3>().determinant());
  const double iou_mean = iou_sum / scene.views.size();
  // The output frame is the table's (origin at the object's foot, z up): close to the truth's.
  const double offset = truth_from_ours.topRightCorner<3, 1>().norm();
  std::cout << "registered " << scene.views.size() << "/30, scale error " << 100 * (scale - 1) << " %, mask IoU mean "
            << iou_mean << " min " << iou_min << ", frame offset " << offset << " m, marker reprojection "
            << doc["scale"]["marker"]["reprojection_rms_px"] << " px\n";
  EXPECT_NEAR(scale, 1.0, 0.03);
  EXPECT_GE(iou_mean, 0.85);
  EXPECT_LT(offset, 0.02);
  EXPECT_NEAR(doc["object"]["hull_height"].get<double>(), truth.object_height_m, 0.05 * truth.object_height_m);

  // The full report from that scene: every stage through scripts/pugs_run.sh, the fixture's
  // hand-written answer standing in for the language model (scripts/capture_demo.sh runs the same).
  const std::string answer = std::string(PUGS_SOURCE_DIR) + "/modules/capture/tests/data/capture_answer.json";
  const std::string run = "bash " + std::string(PUGS_SOURCE_DIR) + "/scripts/pugs_run.sh " + (dir / "scene").string() +
                          " " + (dir / "results").string() + " --bin " + binary.parent_path().string() + " --answer " +
                          answer + " --iterations 1500 --threads 2 --gripper-width 0.12 > " +
                          (dir / "run.txt").string() + " 2>&1";
  const int run_status = std::system(run.c_str());
  ASSERT_TRUE(WIFEXITED(run_status) && WEXITSTATUS(run_status) == 0) << ReadTextFile(dir / "run.txt");
  ASSERT_TRUE(std::filesystem::exists(dir / "results/volume/report.html"));
  const auto report = nlohmann::json::parse(ReadTextFile(dir / "results/volume/report.json"));
  EXPECT_EQ(report["scale"]["source"], "aruco");
  EXPECT_TRUE(report["scale"]["metric"].get<bool>());
  // Paper mass = the answer's pure volume (7.5e-4 m^3) x its density range (550-750 kg/m^3).
  EXPECT_EQ(report["mass_estimate"], "paper");
  EXPECT_NEAR(report["mass_kg"][0].get<double>(), 7.5e-4 * 550, 0.01 * 7.5e-4 * 550);
  EXPECT_NEAR(report["mass_kg"][1].get<double>(), 7.5e-4 * 750, 0.01 * 7.5e-4 * 750);
  // The geometric estimate comes from the reconstruction in metres: the object's true volume
  // (7.71e-4 m^3) x the same densities, within 30 % (measured 2026-12-18: -8 %, the unseen
  // bottom closed by the table, which pugs_run.sh passes as the support plane).
  EXPECT_EQ(report["occupancy"]["support_plane"]["side"], "+z");
  const double geometric_mid = report["estimates"]["geometric"]["mid_kg"].get<double>();
  EXPECT_GT(geometric_mid, 0.7 * 7.71e-4 * 650);
  EXPECT_LT(geometric_mid, 1.3 * 7.71e-4 * 650);
  EXPECT_GT(report["occupancy"]["free_space"]["views"].get<int>(), 0);
  // Without the table plane the views' free space alone keeps the exterior out of the unseen
  // bottom (measured 2026-12-18: -6.5 %; -38 % with neither).
  const std::string volume = (binary.parent_path() / "pugs_volume").string() + " " +
                             (dir / "results/reconstruct/gaussians.pcd").string() + " " +
                             (dir / "volume_no_table").string() + " --scene " + (dir / "scene").string() +
                             " --no-report --no-vdb -q > " + (dir / "volume.txt").string() + " 2>&1";
  ASSERT_EQ(std::system(volume.c_str()), 0) << ReadTextFile(dir / "volume.txt");
  const auto no_table = nlohmann::json::parse(ReadTextFile(dir / "volume_no_table/volume.json"));
  double enclosed = 0.0;
  for (const auto& v : no_table["volumes"])
    if (v["name"] == "enclosed") enclosed = v["volume_m3"].get<double>();
  EXPECT_GT(enclosed, 0.8 * 7.71e-4);
  EXPECT_LT(enclosed, 1.2 * 7.71e-4);
  ASSERT_TRUE(report["grasp"]["available"].get<bool>()) << report["grasp"].dump();
  EXPECT_TRUE(report["grasp"]["fits"].get<bool>());
  std::cout << "report: mass " << report["mass_kg"].dump() << " kg, geometric mid " << geometric_mid << " kg, grasp "
            << report["grasp"]["stiffness_class"] << "\n";
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs::capture
