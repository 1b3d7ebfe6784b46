// Marker scale: triangulation against exact synthetic projections, ArUco detection on a
// rendered view with its corners where the true geometry puts them, and the scale it gives.
#include <gtest/gtest.h>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <random>

#include "pugs/capture/marker.h"
#include "pugs/core/error.h"
#include "synthetic_capture.h"

namespace pugs::capture {
namespace {

using Cameras = std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>>;
using Pixels = std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>>;

PosedCamera LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d forward = (target - centre).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;
  PosedCamera c;
  c.camera = io::Camera::Pinhole(320, 240, 300, 310, 161, 119);
  c.cam_from_world.linear() = world_from_cam.transpose();
  c.cam_from_world.translation() = -world_from_cam.transpose() * centre;
  return c;
}

Eigen::Vector2d ProjectTo(const PosedCamera& c, const Eigen::Vector3d& x) {
  return ProjectPinhole(c.cam_from_world * x, c.camera.fx(), c.camera.fy(), c.camera.cx(), c.camera.cy());
}

TEST(Triangulate, RecoversAPointFromNoisyViews) {
  const Eigen::Vector3d truth(0.03, -0.02, 0.05);
  Cameras cameras;
  Pixels exact, noisy;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int i = 0; i < 6; ++i) {
    const double a = 0.5 * i;
    cameras.push_back(LookAt(Eigen::Vector3d(0.5 * std::cos(a), 0.5 * std::sin(a), 0.3), Eigen::Vector3d::Zero()));
    exact.push_back(ProjectTo(cameras.back(), truth));
    noisy.push_back(exact.back() + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  double rms = -1;
  EXPECT_LT((TriangulatePoint(cameras, exact, &rms) - truth).norm(), 1e-9);
  EXPECT_LT(rms, 1e-6);
  const Eigen::Vector3d estimate = TriangulatePoint(cameras, noisy, &rms);
  EXPECT_LT((estimate - truth).norm(), 2e-3);  // 0.3 px at 300 px focal and 0.5 m
  EXPECT_GT(rms, 0.05);
  EXPECT_LT(rms, 0.6);
}

TEST(MarkerScale, TriangulatedSquareGivesTheScale) {
  // A 0.08 m square (model units) seen by 5 cameras; the user says it is 0.04 m: 0.5 m per unit.
  const std::array<Eigen::Vector3d, 4> square = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.08, 0, 0),
                                                 Eigen::Vector3d(0.08, -0.08, 0), Eigen::Vector3d(0, -0.08, 0)};
  Cameras cameras;
  std::vector<MarkerObservation> observations;
  for (int i = 0; i < 5; ++i) {
    cameras.push_back(LookAt(Eigen::Vector3d(0.4 * std::cos(i), 0.4 * std::sin(i), 0.35), Eigen::Vector3d(0.04, -0.04, 0)));
    MarkerObservation o;
    o.view = i;
    o.id = 3;
    for (int k = 0; k < 4; ++k) o.corners[k] = ProjectTo(cameras.back(), square[k]);
    observations.push_back(o);
  }
  MarkerObservation other = observations[0];  // another id in one view only
  other.id = 9;
  observations.push_back(other);
  MarkerOptions options;
  options.length_m = 0.04;
  const MarkerScale scale = ScaleFromMarker(observations, cameras, options, "test");
  EXPECT_EQ(scale.id, 3);
  EXPECT_EQ(scale.views, 5);
  EXPECT_NEAR(scale.side_model, 0.08, 1e-9);
  EXPECT_NEAR(scale.scale, 0.5, 1e-7);
  EXPECT_NEAR(scale.diagonal_ratio, std::sqrt(2.0), 1e-7);
  EXPECT_LT(scale.side_spread, 1e-7);
  options.id = 9;  // only in one view
  try {
    ScaleFromMarker(observations, cameras, options, "images/");
    FAIL() << "no error";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("found in 1 of 5 views, need 3"), std::string::npos) << what;
    EXPECT_EQ(what.rfind("images/", 0), 0u) << what;
  }
  EXPECT_THROW(ScaleFromMarker({}, cameras, MarkerOptions{0.04}, "x"), DataError);
}

TEST(MarkerDetection, FindsTheRenderedMarkerAtItsTrueCorners) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("pugs_marker_test_" + std::to_string(::getpid()));
  test::SyntheticCaptureOptions options;
  options.views = 3;
  const test::SyntheticCapture truth = test::RenderSyntheticCapture(dir, options);
  // The marker's true corners (renderer geometry: centre (0.13, -0.06), side 0.06, axis-aligned,
  // image row 0 at +y): top-left is (-x, +y).
  const Eigen::Vector3d c(0.13, -0.06, 0.0);
  const double h = 0.03;
  const std::array<Eigen::Vector3d, 4> corners = {c + Eigen::Vector3d(-h, h, 0), c + Eigen::Vector3d(h, h, 0),
                                                  c + Eigen::Vector3d(h, -h, 0), c + Eigen::Vector3d(-h, -h, 0)};
  int found = 0;
  double error_sum = 0;
  for (int v = 0; v < options.views; ++v) {
    const cv::Mat image = cv::imread((dir / "images" / truth.names[v]).string());
    const auto markers = DetectMarkers(image, "DICT_4X4_50", v);
    if (markers.empty()) continue;
    ASSERT_EQ(markers.size(), 1u);
    EXPECT_EQ(markers[0].id, 7);
    PosedCamera camera;
    camera.camera = io::Camera::Pinhole(options.width, options.height, options.focal_px, options.focal_px,
                                        options.width / 2.0, options.height / 2.0);
    camera.cam_from_world = truth.cam_from_world[v];
    // The marker is 25-45 px wide here: sub-pixel corners land within about a pixel.
    for (int k = 0; k < 4; ++k) {
      const double error = (markers[0].corners[k] - ProjectTo(camera, corners[k])).norm();
      EXPECT_LT(error, 1.5) << v << " " << k;
      error_sum += error;
    }
    ++found;
  }
  EXPECT_GE(found, 2);
  EXPECT_LT(error_sum / (4 * found), 0.8);
  EXPECT_EQ(ArucoDictionaryId("DICT_NOPE"), -1);
  EXPECT_THROW(DetectMarkers(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), "DICT_NOPE", 0), OptionError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs::capture
