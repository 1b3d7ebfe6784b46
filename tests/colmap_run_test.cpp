// Runs the installed `colmap` binary (CPU) on the shipped fixture tests/data/colmap_cube and
// checks that our reader loads what it wrote: every image registered, poses matching the
// true ones after a similarity alignment, focal length recovered.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "pugs/io/scene.h"

namespace {

int RunQuietly(const std::string& command) { return std::system((command + " > /dev/null 2>&1").c_str()); }

TEST(ColmapRun, RealColmapReconstructionLoadsWithSensiblePoses) {
  ASSERT_EQ(RunQuietly("command -v colmap"), 0) << "colmap is not installed (scripts/setup.sh installs it)";
  const std::filesystem::path fixture = std::filesystem::path(PUGS_SOURCE_DIR) / "tests/data/colmap_cube";
  const std::filesystem::path work = std::filesystem::temp_directory_path() / ("pugs_colmap_run_" + std::to_string(::getpid()));
  std::filesystem::remove_all(work);
  std::filesystem::create_directories(work / "sparse");
  std::filesystem::copy(fixture / "images", work / "images");
  const std::string db = (work / "database.db").string(), images = (work / "images").string();
  ASSERT_EQ(RunQuietly("colmap feature_extractor --database_path " + db + " --image_path " + images +
                " --ImageReader.camera_model PINHOLE --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0"
                " --SiftExtraction.num_threads 2"),
            0);
  ASSERT_EQ(RunQuietly("colmap exhaustive_matcher --database_path " + db + " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2"), 0);
  ASSERT_EQ(RunQuietly("colmap mapper --database_path " + db + " --image_path " + images + " --output_path " +
                (work / "sparse").string() + " --Mapper.num_threads 2"),
            0);

  const pugs::io::Scene reconstructed = pugs::io::LoadScene(work);  // finds sparse/0
  const pugs::io::Scene truth = pugs::io::LoadScene(fixture);       // transforms.json beside the images
  EXPECT_EQ(reconstructed.source_format, "colmap-bin");
  ASSERT_EQ(reconstructed.views.size(), truth.views.size()) << "not every image registered";
  EXPECT_GT(reconstructed.points.size(), 500u);

  Eigen::Matrix3Xd estimated(3, truth.views.size()), expected(3, truth.views.size());
  for (std::size_t i = 0; i < truth.views.size(); ++i) {
    const auto& view = truth.views[i];
    const auto it = std::find_if(reconstructed.views.begin(), reconstructed.views.end(),
                                 [&](const pugs::io::View& v) { return v.name == view.name; });
    ASSERT_NE(it, reconstructed.views.end()) << view.name;
    estimated.col(i) = pugs::CameraCentre(it->cam_from_world);
    expected.col(i) = pugs::CameraCentre(view.cam_from_world);
    EXPECT_NEAR(it->camera.fx(), 420.0, 0.03 * 420.0);
    EXPECT_NEAR(it->camera.cx(), 240.0, 1e-6);
  }
  // COLMAP's frame is arbitrary up to a similarity: align, then compare.
  const Eigen::Matrix4d world_from_colmap = Eigen::umeyama(estimated, expected, true);
  const Eigen::Matrix3Xd aligned = (world_from_colmap * estimated.colwise().homogeneous()).topRows<3>();
  const double rms = std::sqrt((aligned - expected).colwise().squaredNorm().mean());
  EXPECT_LT(rms, 0.01 * 3.2) << "camera centres off by " << rms << " (cameras 3.2 units from the object)";
  // Rotations agree too: compare optical axes after alignment.
  const Eigen::Matrix3d rotation = world_from_colmap.topLeftCorner<3, 3>() / std::cbrt(world_from_colmap.topLeftCorner<3, 3>().determinant());
  for (std::size_t i = 0; i < truth.views.size(); ++i) {
    const auto& view = truth.views[i];
    const auto it = std::find_if(reconstructed.views.begin(), reconstructed.views.end(),
                                 [&](const pugs::io::View& v) { return v.name == view.name; });
    const Eigen::Vector3d axis_est = rotation * (it->cam_from_world.linear().transpose() * Eigen::Vector3d::UnitZ());
    const Eigen::Vector3d axis_true = view.cam_from_world.linear().transpose() * Eigen::Vector3d::UnitZ();
    EXPECT_GT(axis_est.dot(axis_true), std::cos(1.0 * M_PI / 180.0)) << view.name;
  }
  std::filesystem::remove_all(work);
}

}  // namespace
