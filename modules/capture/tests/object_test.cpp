// Object extraction: optical axes, the RANSAC table plane among distractors, and the whole
// mask pipeline (GrabCut + visual hull + table removal) on the rendered capture with sparse
// points made from the truth, scored against the true masks.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <random>

#include "pugs/capture/object.h"
#include "pugs/core/error.h"
#include "pugs/io/colmap.h"
#include "synthetic_capture.h"

namespace pugs::capture {
namespace {

using Points = std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>;

Rigid3d LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d forward = (target - centre).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;
  Rigid3d pose = Rigid3d::Identity();
  pose.linear() = world_from_cam.transpose();
  pose.translation() = -world_from_cam.transpose() * centre;
  return pose;
}

TEST(OpticalAxes, IntersectionIsTheCommonTarget) {
  const Eigen::Vector3d target(0.2, -0.1, 0.3);
  std::vector<Rigid3d, Eigen::aligned_allocator<Rigid3d>> poses;
  for (int i = 0; i < 7; ++i)
    poses.push_back(LookAt(target + Eigen::Vector3d(std::cos(i), std::sin(i), 0.3 + 0.1 * i), target));
  EXPECT_LT((OpticalAxesIntersection(poses) - target).norm(), 1e-9);
  // Two skew axes: the midpoint of their common perpendicular.
  poses.clear();
  poses.push_back(LookAt(Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(0, 0, 0)));   // along +x through origin
  poses.push_back(LookAt(Eigen::Vector3d(0, -1, 0.2), Eigen::Vector3d(0, 0, 0.2)));  // along +y at z = 0.2
  EXPECT_LT((OpticalAxesIntersection(poses) - Eigen::Vector3d(0, 0, 0.1)).norm(), 1e-9);
}

TEST(TablePlane, PicksThePlaneUnderTheTargetNotTheBiggerWall) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.002);
  Points points;
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, 1.0).normalized();
  for (int i = 0; i < 400; ++i) {  // table through (0, 0, 0.5), tilted
    Eigen::Vector3d p(0.4 * u(rng), 0.4 * u(rng), 0);
    p.z() = 0.5 - (n.x() * p.x() + n.y() * p.y()) / n.z() + noise(rng);
    points.push_back(p);
  }
  for (int i = 0; i < 900; ++i) points.push_back(Eigen::Vector3d(3.0 + noise(rng), 2 * u(rng), 2 * u(rng)));  // wall
  for (int i = 0; i < 100; ++i) points.push_back(Eigen::Vector3d(0.05 * u(rng), 0.05 * u(rng), 0.5 + 0.1 + 0.1 * u(rng)));
  Plane plane;
  ASSERT_TRUE(FitPlaneNear(points, 0.006, Eigen::Vector3d(0, 0, 0.55), 0.2, 4, &plane));
  EXPECT_GT(std::abs(plane.normal.dot(n)), 0.999);
  EXPECT_NEAR(std::abs(plane.SignedDistance(Eigen::Vector3d(0, 0, 0.5))), 0.0, 0.003);
  EXPECT_GE(plane.inliers, 380);
  EXPECT_FALSE(FitPlaneNear(points, 0.006, Eigen::Vector3d(0, 0, 20), 0.2, 2, &plane));  // nothing near
}

TEST(MaskIou, CountsPixels) {
  cv::Mat a(10, 10, CV_8UC1, cv::Scalar(0)), b = a.clone();
  a(cv::Rect(0, 0, 5, 10)).setTo(255);  // 50 px
  b(cv::Rect(3, 0, 5, 10)).setTo(255);  // 50 px, 20 shared
  EXPECT_NEAR(MaskIou(a, b), 20.0 / 80.0, 1e-12);
  EXPECT_EQ(MaskIou(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)), cv::Mat(4, 4, CV_8UC1, cv::Scalar(0))), 1.0);
}

class ObjectFromCapture : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() / ("pugs_object_test_" + std::to_string(::getpid())));
    test::SyntheticCaptureOptions options;
    options.views = 16;
    truth_ = new test::SyntheticCapture(test::RenderSyntheticCapture(*dir_ / "capture", options));
    test::WriteTruthAsColmap(*dir_ / "capture", *truth_, *dir_ / "colmap", 3.0, 0.7, Eigen::Vector3d(1, -2, 0.5));
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    delete truth_;
  }
  static std::vector<CaptureView, Eigen::aligned_allocator<CaptureView>> Views(const io::ColmapModel& model) {
    std::vector<CaptureView, Eigen::aligned_allocator<CaptureView>> views;
    for (const auto& [id, image] : model.images) {
      CaptureView view;
      view.name = image.name;
      view.posed.camera = model.cameras.at(image.camera_id);
      view.posed.cam_from_world = image.CamFromWorld();
      view.image = cv::imread((*dir_ / "colmap/images" / image.name).string());
      for (std::size_t k = 0; k < image.points2D.size(); ++k)
        if (image.point3D_ids[k] != io::kInvalidPoint3DId) view.observations.emplace_back(image.points2D[k], image.point3D_ids[k]);
      views.push_back(view);
    }
    return views;
  }
  static std::filesystem::path* dir_;
  static test::SyntheticCapture* truth_;
};
std::filesystem::path* ObjectFromCapture::dir_ = nullptr;
test::SyntheticCapture* ObjectFromCapture::truth_ = nullptr;

TEST_F(ObjectFromCapture, MasksMatchTheTruthAndTheTableIsFound) {
  const io::ColmapModel model = io::ReadColmapModel(*dir_ / "colmap/sparse");
  const auto views = Views(model);
  PointMap points;
  for (const auto& [id, p] : model.points3D) points[id] = p.xyz;
  const ObjectExtraction object = ExtractObject(views, points, ObjectOptions{}, "test");
  // The model frame is 3 x the world rotated about z: the table normal is +z, the object's foot
  // point is the model image of the origin, its height 3 x 0.16 m.
  EXPECT_GT(object.table.normal.z(), 0.999);
  EXPECT_NEAR(object.table.SignedDistance(Eigen::Vector3d(1, -2, 0.5)), 0.0, 0.01);
  EXPECT_LT((object.base_centre - Eigen::Vector3d(1, -2, 0.5)).norm(), 0.03);
  EXPECT_NEAR(object.hull_height, 3.0 * truth_->object_height_m, 0.03 * 3.0 * truth_->object_height_m);
  ASSERT_EQ(object.masks.size(), views.size());
  double sum = 0, worst = 1;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const cv::Mat gt = cv::imread((*dir_ / "capture/gt_masks" / views[v].name).string(), cv::IMREAD_GRAYSCALE);
    const double iou = MaskIou(object.masks[v], gt);
    sum += iou;
    worst = std::min(worst, iou);
  }
  const double mean = sum / views.size();
  std::cout << "mask IoU mean " << mean << " worst " << worst << "\n";
  EXPECT_GE(mean, 0.85);
  EXPECT_GE(worst, 0.75);
}

TEST_F(ObjectFromCapture, RefusesWhenNoObjectPointsAreThere) {
  const io::ColmapModel model = io::ReadColmapModel(*dir_ / "colmap/sparse");
  PointMap table_only;
  for (const auto& [id, p] : model.points3D)
    if (std::abs(p.xyz.z() - 0.5) < 0.003) table_only[id] = p.xyz;
  try {
    ExtractObject(Views(model), table_only, ObjectOptions{}, "scene/");
    FAIL() << "no error";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("sparse points above the table"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pugs::capture
