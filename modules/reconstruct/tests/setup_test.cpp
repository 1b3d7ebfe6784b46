// Scene setup: training views from image files, initialisation, bad input.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "pugs/core/error.h"
#include "pugs/reconstruct/setup.h"

namespace pugs::reconstruct {
namespace {

namespace fs = std::filesystem;
constexpr int kSize = 32;
constexpr double kFocal = 40;

// OpenCV-axes camera at `centre` looking at the origin (world Z up), or away from it.
Rigid3d LookAt(const Eigen::Vector3d& centre, bool away = false) {
  const Eigen::Vector3d z = (away ? centre : Eigen::Vector3d(-centre)).normalized();
  Eigen::Vector3d y = -(Eigen::Vector3d::UnitZ() - z.z() * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d R;
  R.row(0) = x;
  R.row(1) = y;
  R.row(2) = z;
  Rigid3d cam_from_world = Rigid3d::Identity();
  cam_from_world.linear() = R;
  cam_from_world.translation() = -R * centre;
  return cam_from_world;
}

class ReconstructSetup : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string name = "reconstruct_setup_";
    name += ::testing::UnitTest::GetInstance()->current_test_info()->name();
    folder_ = fs::path(PUGS_BINARY_DIR) / name;
    fs::remove_all(folder_);
    fs::create_directories(folder_);
    scene_.root = folder_;
  }
  void TearDown() override { fs::remove_all(folder_); }

  // A view of a sphere of radius 0.5 at the origin: mask = its silhouette, red inside.
  void AddView(const Eigen::Vector3d& centre, int image_size = kSize, bool away = false, bool empty_mask = false) {
    io::View v;
    v.name = std::to_string(scene_.views.size());
    v.name += ".png";
    v.image_path = folder_ / v.name;
    v.camera = io::Camera::Pinhole(kSize, kSize, kFocal, kFocal, kSize / 2.0, kSize / 2.0);
    v.cam_from_world = LookAt(centre, away);
    // Looking away: the camera sees a grey wall (full mask), none of the sphere.
    cv::Mat bgra(image_size, image_size, CV_8UC4, away ? cv::Scalar(128, 128, 128, 255) : cv::Scalar(0, 0, 0, 0));
    const double d = centre.norm(), radius_px = kFocal * 0.5 / std::sqrt(d * d - 0.25);
    for (int y = 0; y < image_size; ++y)
      for (int x = 0; x < image_size; ++x)
        if (!empty_mask && !away && std::hypot(x + 0.5 - image_size / 2.0, y + 0.5 - image_size / 2.0) < radius_px)
          bgra.at<cv::Vec4b>(y, x) = cv::Vec4b(0, 0, 255, 255);
    cv::imwrite(v.image_path.string(), bgra);
    scene_.views.push_back(v);
  }
  void AddRing() {
    for (int i = 0; i < 6; ++i) {
      const double a = i * M_PI / 3, e = (i % 2 ? 0.4 : -0.3);
      AddView(3.0 * Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)));
    }
    AddView({0, 0, 3});
  }

  fs::path folder_;
  io::Scene scene_;
  const float black_[3] = {0, 0, 0};
};

TEST_F(ReconstructSetup, NoViewsIsADataError) {
  EXPECT_THROW(LoadTrainingViews(scene_, 1, black_), DataError);
}

TEST_F(ReconstructSetup, ImageOfTheWrongSizeIsADataError) {
  AddRing();
  AddView({3, 0, 0.5}, kSize + 8);
  EXPECT_THROW(LoadTrainingViews(scene_, 1, black_), DataError);
}

TEST_F(ReconstructSetup, EmptyMaskIsADataError) {
  AddRing();
  AddView({3, 0, 0.5}, kSize, false, true);
  EXPECT_THROW(LoadTrainingViews(scene_, 1, black_), DataError);
}

TEST_F(ReconstructSetup, VisualHullPointsLieInTheSphere) {
  AddRing();
  const std::vector<TrainingView> views = LoadTrainingViews(scene_, 1, black_);
  ASSERT_EQ(views.size(), 7u);
  EXPECT_FLOAT_EQ(views[0].rgb[(kSize / 2) * kSize + kSize / 2], 1.f);  // red channel inside
  InitOptions options;
  options.num_points = 500;
  std::vector<float> xyz, rgb;
  EXPECT_EQ(InitialPoints(scene_, views, options, &xyz, &rgb), "hull");
  ASSERT_EQ(xyz.size(), 1500u);
  double max_r = 0;
  for (size_t i = 0; i < xyz.size(); i += 3) max_r = std::max(max_r, double(Eigen::Vector3f(xyz[i], xyz[i + 1], xyz[i + 2]).norm()));
  EXPECT_LT(max_r, 0.75);  // a 7-view hull of a 0.5 sphere is a little larger than the sphere
  EXPECT_GT(max_r, 0.4);
  EXPECT_NEAR(rgb[0], 1.f, 1e-3);  // coloured from the images (red)
  EXPECT_NEAR(rgb[1], 0.f, 1e-3);
  EXPECT_TRUE(ViewsSeeingNothing(views, xyz).empty());
}

TEST_F(ReconstructSetup, HullShellKeepsOnlyPointsNearTheSurface) {
  AddRing();
  const std::vector<TrainingView> views = LoadTrainingViews(scene_, 1, black_);
  InitOptions options;
  options.num_points = 500;
  auto radii = [&](double shell_px) {
    options.shell_px = shell_px;
    std::vector<float> xyz, rgb;
    EXPECT_EQ(InitialPoints(scene_, views, options, &xyz, &rgb), "hull");
    EXPECT_EQ(xyz.size(), 1500u);
    std::vector<double> r;
    for (size_t i = 0; i < xyz.size(); i += 3)
      r.push_back(Eigen::Vector3f(xyz[i], xyz[i + 1], xyz[i + 2]).norm());
    std::sort(r.begin(), r.end());
    return r;
  };
  // The sphere's silhouette has a radius of 6.8 px, so one pixel is about 0.074 of the 0.5
  // radius at the sphere: a 1.5 px shell holds nothing deeper than about 0.11 below the hull.
  const std::vector<double> whole = radii(0.0), shell = radii(1.5);
  EXPECT_LT(whole.front(), 0.15);  // uniform in the hull: some point near the centre
  EXPECT_GT(shell.front(), 0.3);
  EXPECT_LT(shell.back(), 0.75);  // still inside the hull
  EXPECT_GT(shell[shell.size() / 2], whole[whole.size() / 2]);
  options.shell_px = -1;
  std::vector<float> xyz, rgb;
  EXPECT_THROW(InitialPoints(scene_, views, options, &xyz, &rgb), OptionError);
}

TEST_F(ReconstructSetup, CameraLookingAwaySeesNothing) {
  AddRing();
  AddView({3, 3, 0}, kSize, /*away=*/true);
  std::vector<TrainingView> views = LoadTrainingViews(scene_, 1, black_);
  InitOptions options;
  options.num_points = 300;
  options.method = "volume";  // common view volume of all cameras: empty
  std::vector<float> xyz, rgb;
  EXPECT_THROW(InitialPoints(scene_, views, options, &xyz, &rgb), DataError);
  views.pop_back();
  ASSERT_NO_THROW(InitialPoints(scene_, views, options, &xyz, &rgb));
  std::vector<TrainingView> with_away = LoadTrainingViews(scene_, 1, black_);
  const std::vector<size_t> blind = ViewsSeeingNothing(with_away, xyz);
  ASSERT_EQ(blind.size(), 1u);
  EXPECT_EQ(blind[0], 7u);
}

}  // namespace
}  // namespace pugs::reconstruct
