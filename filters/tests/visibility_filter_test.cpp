// VisibilityFilter on hand-built scenes with known answers (frustum, mask, rendered-depth
// occlusion, the reference z-buffer quirk), against a brute-force reference, and with a depth
// map rendered from Gaussians by our rasterizer.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pugs/core/error.h"
#include "pugs/core/gaussian_point.h"
#include "pugs/filters/rendered_depth.h"
#include "pugs/filters/visibility_filter.h"

namespace pugs::filters {
namespace {

// 100 x 80 pinhole camera at the origin looking down +z, f = 100, principal point at the centre.
io::Camera TestCamera() { return io::Camera::Pinhole(100, 80, 100.0, 100.0, 50.0, 40.0); }

// A world point that projects to continuous pixel (u, v) at camera depth z.
pcl::PointXYZ AtPixel(double u, double v, double z) {
  return pcl::PointXYZ(static_cast<float>((u - 50.0) * z / 100.0), static_cast<float>((v - 40.0) * z / 100.0),
                       static_cast<float>(z));
}

DepthMap ConstantDepth(float depth) {
  DepthMap map;
  map.width = 100;
  map.height = 80;
  map.depth.assign(100 * 80, depth);
  map.alpha.assign(100 * 80, 1.f);
  return map;
}

pcl::Indices Visible(VisibilityFilter<pcl::PointXYZ>& filter, const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud) {
  filter.setInputCloud(cloud);
  pcl::Indices out;
  filter.filter(out);
  return out;
}

TEST(VisibilityFilter, FrustumMaskAndRenderedDepth) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->push_back(AtPixel(10.5, 10.5, 2.0));   // 0 visible
  cloud->push_back(pcl::PointXYZ(0, 0, -1));     // 1 behind the camera
  cloud->push_back(AtPixel(100.5, 10.5, 2.0));  // 2 right of the image
  cloud->push_back(AtPixel(-0.01, 10.5, 2.0));  // 3 just left of the image
  cloud->push_back(AtPixel(60.5, 70.5, 2.0));   // 4 masked out (mask zero at x >= 60, y >= 60)
  cloud->push_back(AtPixel(20.5, 30.5, 3.5));   // 5 behind the surface at 3 (tolerance 0.1)
  cloud->push_back(AtPixel(20.5, 31.5, 3.09));  // 6 within the tolerance
  cloud->push_back(AtPixel(99.99, 79.99, 1.0)); // 7 last pixel
  cloud->push_back(pcl::PointXYZ(std::nanf(""), 0, 1));  // 8 not finite
  cloud->push_back(AtPixel(30.5, 5.5, 9.0));    // 9 behind, but its pixel has no surface (NaN)
  DepthMap depth = ConstantDepth(3.f);
  depth.depth[5 * 100 + 30] = std::numeric_limits<float>::quiet_NaN();
  cv::Mat mask(80, 100, CV_32FC1, cv::Scalar(1.f));
  mask.colRange(60, 100).rowRange(60, 80).setTo(0.f);
  VisibilityFilter<pcl::PointXYZ> filter(true);
  filter.setCamera(TestCamera(), Rigid3d::Identity());
  filter.setMask(mask);
  filter.setDepthMap(depth);
  filter.setTolerance(0.1);
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{0, 6, 9}));  // 7 is in the masked corner
  EXPECT_EQ(*filter.getRemovedIndices(), (pcl::Indices{1, 2, 3, 4, 5, 7, 8}));
  filter.setNegative(true);
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{1, 2, 3, 4, 5, 7, 8}));
  filter.setNegative(false);
  filter.setOcclusionTest(OcclusionTest::kNone);
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{0, 5, 6, 9}));
  filter.setMask(cv::Mat());
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{0, 4, 5, 6, 7, 9}));
  // An 8-bit mask works the same as a float one.
  cv::Mat mask8(80, 100, CV_8UC1, cv::Scalar(255));
  mask8.colRange(60, 100).rowRange(60, 80).setTo(0);
  filter.setMask(mask8);
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{0, 5, 6, 9}));
}

TEST(VisibilityFilter, PoseIsApplied) {
  // Camera moved to z = -1 (cam_from_world translation +1): a point at world z = 1 is at camera
  // depth 2, behind a surface at 1.5.
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->push_back(pcl::PointXYZ(0, 0, 1));
  cloud->push_back(pcl::PointXYZ(0, 0, 0.4f));
  Rigid3d cam_from_world = Rigid3d::Identity();
  cam_from_world.translation() = Eigen::Vector3d(0, 0, 1);
  VisibilityFilter<pcl::PointXYZ> filter;
  filter.setCamera(TestCamera(), cam_from_world);
  filter.setDepthMap(ConstantDepth(1.5f));
  filter.setTolerance(0.05);
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{1}));
}

TEST(VisibilityFilter, ReferenceZBufferDropsPointsWhoseRoundedPixelIsEmpty) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->push_back(AtPixel(10.2, 10.2, 2.0));  // 0 trunc = round = (10, 10): reads itself, visible
  cloud->push_back(AtPixel(20.7, 10.2, 2.0));  // 1 trunc 20, round 21 (empty, reads 0): dropped
  cloud->push_back(AtPixel(30.3, 20.3, 2.0));  // 2 in front ...
  cloud->push_back(AtPixel(30.4, 20.4, 3.0));  // 3 ... of this one: occluded
  cloud->push_back(AtPixel(40.3, 20.3, 2.0));  // 4 and a point 0.05 behind it: within tolerance
  cloud->push_back(AtPixel(40.4, 20.4, 2.05));
  VisibilityFilter<pcl::PointXYZ> filter;
  filter.setCamera(TestCamera(), Rigid3d::Identity());
  filter.setOcclusionTest(OcclusionTest::kZBuffer);
  filter.setTolerance(0.1);
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{0, 2, 4, 5}));
}

TEST(VisibilityFilter, PerPointToleranceAndRayStdDev) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->push_back(AtPixel(10.5, 10.5, 2.3));
  cloud->push_back(AtPixel(20.5, 10.5, 2.3));
  VisibilityFilter<pcl::PointXYZ> filter;
  filter.setCamera(TestCamera(), Rigid3d::Identity());
  filter.setDepthMap(ConstantDepth(2.f));
  filter.setTolerance(0.1);
  filter.setPointTolerances({0.25f, 0.f});  // 2.3 <= 2 + 0.1 + 0.25 only for point 0
  EXPECT_EQ(Visible(filter, cloud), (pcl::Indices{0}));
  filter.setPointTolerances({0.25f});
  EXPECT_THROW(Visible(filter, cloud), DataError);
  // Along the optical axis a Gaussian with standard deviations (0.1, 0.2, 0.3) has 0.3.
  GaussianPoint g;
  g.x = g.y = 0.f;
  g.z = 2.f;
  SetActivated(g, 0.9f, Eigen::Vector3f(0.1f, 0.2f, 0.3f), Eigen::Quaternionf::Identity());
  EXPECT_NEAR(RayStdDev(g, Rigid3d::Identity()), 0.3, 1e-6);
  g.x = 2.f;  // seen at 45 degrees in the x-z plane: sqrt((0.1^2 + 0.3^2) / 2)
  EXPECT_NEAR(RayStdDev(g, Rigid3d::Identity()), std::sqrt((0.01 + 0.09) / 2), 1e-6);
}

TEST(VisibilityFilter, RelativeToleranceAndErrors) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->push_back(AtPixel(10.5, 10.5, 2.0));
  cloud->push_back(AtPixel(90.5, 70.5, 4.0));
  VisibilityFilter<pcl::PointXYZ> filter;
  filter.setInputCloud(cloud);
  pcl::Indices out;
  EXPECT_THROW(filter.filter(out), OptionError);  // no camera
  filter.setCamera(TestCamera(), Rigid3d::Identity());
  EXPECT_THROW(filter.filter(out), DataError);    // rendered-depth without a depth map
  filter.setDepthMap(ConstantDepth(1.f));
  filter.setRelativeTolerance(0.5);
  filter.filter(out);
  const double diagonal = std::sqrt(std::pow(cloud->at(1).x - cloud->at(0).x, 2) +
                                    std::pow(cloud->at(1).y - cloud->at(0).y, 2) + 4.0);
  EXPECT_NEAR(filter.getUsedTolerance(), 0.5 * diagonal, 1e-5);
  EXPECT_EQ(out, (pcl::Indices{0}));  // tolerance 1.81: 2.0 <= 1 + 1.81; 4.0 > 1 + 1.81
  filter.setMask(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.f)));
  EXPECT_THROW(filter.filter(out), DataError);  // mask size
  filter.setMask(cv::Mat());
  DepthMap small = ConstantDepth(1.f);
  small.width = 50;
  filter.setDepthMap(small);
  EXPECT_THROW(filter.filter(out), DataError);  // depth size
  io::Camera distorted = TestCamera();
  distorted.model = io::CameraModel::kOpenCv;
  distorted.params = {100, 100, 50, 40, 0.1, 0, 0, 0};
  filter.setCamera(distorted, Rigid3d::Identity());
  EXPECT_THROW(filter.filter(out), OptionError);
  filter.setCamera(TestCamera(), Rigid3d::Identity());
  filter.setRelativeTolerance(-1);
  EXPECT_THROW(filter.filter(out), OptionError);
}

TEST(VisibilityFilter, MatchesBruteForceReference) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-20, 120), v(-20, 100), z(0.5, 5.0);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (int i = 0; i < 5000; ++i) cloud->push_back(AtPixel(u(rng), v(rng), z(rng)));
  DepthMap depth = ConstantDepth(0.f);
  std::uniform_real_distribution<float> d(0.5f, 5.f);
  for (float& x : depth.depth) x = d(rng);
  for (const auto mode : {OcclusionTest::kRenderedDepth, OcclusionTest::kZBuffer}) {
    VisibilityFilter<pcl::PointXYZ> filter;
    filter.setCamera(TestCamera(), Rigid3d::Identity());
    filter.setDepthMap(depth);
    filter.setOcclusionTest(mode);
    filter.setTolerance(0.2);
    const pcl::Indices got = Visible(filter, cloud);
    // Reference, written from the description in visibility_filter.h.
    std::vector<double> buffer(100 * 80, 1e300);
    for (const auto& p : *cloud) {
      const double pu = 100.0 * p.x / p.z + 50.0, pv = 100.0 * p.y / p.z + 40.0;
      // Truncation toward zero, as Python's int(): (-1, 0) lands on pixel 0.
      const int tx = static_cast<int>(pu), ty = static_cast<int>(pv);
      if (tx < 0 || ty < 0 || tx >= 100 || ty >= 80) continue;
      double& b = buffer[ty * 100 + tx];
      b = std::min(b, std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z));
    }
    for (double& b : buffer)
      if (b == 1e300) b = 0.0;
    pcl::Indices expected;
    for (int i = 0; i < static_cast<int>(cloud->size()); ++i) {
      const auto& p = (*cloud)[i];
      const double pu = 100.0 * p.x / p.z + 50.0, pv = 100.0 * p.y / p.z + 40.0;
      const double x = mode == OcclusionTest::kZBuffer ? std::nearbyint(pu) : std::floor(pu);
      const double y = mode == OcclusionTest::kZBuffer ? std::nearbyint(pv) : std::floor(pv);
      if (x < 0 || y < 0 || x >= 100 || y >= 80) continue;
      const int k = static_cast<int>(y) * 100 + static_cast<int>(x);
      const bool ok = mode == OcclusionTest::kZBuffer
                          ? std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z) <= buffer[k] + 0.2
                          : p.z <= depth.depth[k] + 0.2;
      if (ok) expected.push_back(i);
    }
    EXPECT_EQ(got, expected) << OcclusionTestName(mode);
    EXPECT_GT(expected.size(), 100u);
  }
}

TEST(RenderDepth, WallOfGaussiansOccludesWhatIsBehindIt) {
  // A wall of small opaque Gaussians at z = 2 covering the view.
  GaussianCloud::Ptr wall(new GaussianCloud);
  for (int i = -40; i <= 40; ++i)
    for (int j = -40; j <= 40; ++j) {
      GaussianPoint p;
      p.x = 0.025f * i;
      p.y = 0.025f * j;
      p.z = 2.f;
      SetActivated(p, 0.99f, Eigen::Vector3f(0.02f, 0.02f, 0.002f), Eigen::Quaternionf::Identity());
      wall->push_back(p);
    }
  const DepthMap depth = RenderDepth(*wall, TestCamera(), Rigid3d::Identity());
  ASSERT_EQ(depth.width, 100);
  EXPECT_NEAR(depth.At(50, 40), 2.0, 0.01);
  EXPECT_GT(depth.alpha[40 * 100 + 50], 0.9f);
  DepthRenderOptions plane;
  plane.estimator = DepthEstimator::kPlane;
  EXPECT_NEAR(RenderDepth(*wall, TestCamera(), Rigid3d::Identity(), plane).At(50, 40), 2.0, 0.01);
  DepthRenderOptions median;
  ASSERT_TRUE(ParseDepthEstimator("median", &median.estimator));
  EXPECT_STREQ(DepthEstimatorName(median.estimator), "median");
  EXPECT_NEAR(RenderDepth(*wall, TestCamera(), Rigid3d::Identity(), median).At(50, 40), 2.0, 0.01);
  {
    // A veil that lets 70 % through in front of the wall pulls the expected depth towards it
    // but leaves the median on the wall; a veil that lets 30 % through is the median surface.
    for (const float veil_opacity : {0.3f, 0.7f}) {
      GaussianCloud::Ptr veiled(new GaussianCloud(*wall));
      GaussianPoint v;
      v.z = 1.5f;
      SetActivated(v, veil_opacity, Eigen::Vector3f(2.f, 2.f, 0.002f), Eigen::Quaternionf::Identity());
      veiled->push_back(v);
      const double expected_depth = RenderDepth(*veiled, TestCamera(), Rigid3d::Identity()).At(50, 40);
      const double median_depth = RenderDepth(*veiled, TestCamera(), Rigid3d::Identity(), median).At(50, 40);
      if (veil_opacity < 0.5f) {
        EXPECT_NEAR(median_depth, 2.0, 0.01);
        EXPECT_LT(expected_depth, 1.9);
      } else {
        EXPECT_NEAR(median_depth, 1.5, 0.01);
        EXPECT_GT(expected_depth, 1.55);
      }
    }
  }
  DepthEstimator unknown;
  EXPECT_FALSE(ParseDepthEstimator("mean", &unknown));

  pcl::PointCloud<pcl::PointXYZ>::Ptr points(new pcl::PointCloud<pcl::PointXYZ>);
  points->push_back(AtPixel(50.5, 40.5, 1.5));   // in front: visible
  points->push_back(AtPixel(50.5, 40.5, 2.0));   // on the wall: visible
  points->push_back(AtPixel(50.5, 40.5, 3.0));   // behind: occluded
  VisibilityFilter<pcl::PointXYZ> filter;
  filter.setCamera(TestCamera(), Rigid3d::Identity());
  filter.setDepthMap(depth);
  filter.setTolerance(0.05);
  EXPECT_EQ(Visible(filter, points), (pcl::Indices{0, 1}));

  // Nothing rendered where there are no Gaussians: depth NaN, nothing occludes.
  const DepthMap empty = RenderDepth(GaussianCloud(), TestCamera(), Rigid3d::Identity());
  EXPECT_TRUE(std::isnan(empty.At(50, 40)));
  io::Camera distorted = TestCamera();
  distorted.model = io::CameraModel::kOpenCv;
  distorted.params = {100, 100, 50, 40, 0.1, 0, 0, 0};
  EXPECT_THROW(RenderDepth(*wall, distorted, Rigid3d::Identity()), DataError);
}

}  // namespace
}  // namespace pugs::filters
