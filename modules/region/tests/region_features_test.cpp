// Feature training end to end on a two-part synthetic object: the trained features separate
// the parts (cosines, and clustering recovers them); mask scales and the quantile transform.
#include "pugs/region/region_features.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>

#include "pugs/core/error.h"
#include "pugs/eval/adjusted_rand.h"
#include "pugs/region/segmentation.h"
#include "two_part_scene.h"

namespace pugs::region {
namespace {

struct PartStats {
  double within = 0, across = 0;
};

PartStats CosineStats(const GaussianCloud& cloud, const std::vector<int>& parts) {
  double sums[2] = {0, 0};
  long counts[2] = {0, 0};
  for (std::size_t i = 0; i < cloud.size(); i += 3)
    for (std::size_t j = i + 1; j < cloud.size(); j += 3) {
      const Eigen::Map<const Eigen::Matrix<float, kFeatureDim, 1>> a(cloud[i].feat), b(cloud[j].feat);
      const double c = a.normalized().dot(b.normalized());
      const int same = parts[i] == parts[j];
      sums[same] += c;
      ++counts[same];
    }
  return {sums[1] / counts[1], sums[0] / counts[0]};
}

void TrainAndCheck(LossForm form) {
  std::vector<int> parts;
  const GaussianCloud cloud = testing::TwoPartCloud(150, &parts);
  const std::vector<FeatureView> views = testing::TwoPartViews(cloud, 8, 48);
  RegionFeatureOptions options;
  options.loss.form = form;
  options.iterations = 160;
  options.pixels_per_iteration = 200;
  options.learning_rate = 1e-2;
  options.num_threads = 1;
  RegionFeatureReport report;
  const GaussianCloud trained = TrainRegionFeatures(cloud, views, options, &report);
  ASSERT_EQ(trained.size(), cloud.size());
  EXPECT_EQ(report.iterations_done, 160);
  EXPECT_EQ(report.views, 8);
  for (std::size_t i = 0; i < cloud.size(); ++i) {  // geometry untouched
    EXPECT_EQ(trained[i].x, cloud[i].x);
    EXPECT_EQ(trained[i].opacity, cloud[i].opacity);
    EXPECT_EQ(trained[i].scale[0], cloud[i].scale[0]);
    const Eigen::Map<const Eigen::Matrix<float, kFeatureDim, 1>> f(trained[i].feat);
    EXPECT_LE(f.norm(), 1.0f + 1e-5f);
  }
  const PartStats stats = CosineStats(trained, parts);
  EXPECT_GT(stats.within, 0.8) << "within-part cosine";
  EXPECT_LT(stats.across, 0.3) << "across-part cosine";
  // The loss went down.
  double first = 0, last = 0;
  for (int i = 0; i < 20; ++i) first += report.loss[i], last += report.loss[report.loss.size() - 1 - i];
  EXPECT_LT(last, first);
  SegmentOptions seg;
  const Segmentation s = SegmentGaussians(trained, seg);
  EXPECT_EQ(s.clusters, 2);
  EXPECT_GT(eval::AdjustedRandIndex(parts, s.labels), 0.95);
}

TEST(TrainRegionFeatures, SagaFeaturesSeparateTwoParts) { TrainAndCheck(LossForm::kSaga); }
TEST(TrainRegionFeatures, PaperFeaturesSeparateTwoParts) { TrainAndCheck(LossForm::kPaper); }

TEST(TrainRegionFeatures, RefusesViewsWithoutUsableMasks) {
  std::vector<int> parts;
  const GaussianCloud cloud = testing::TwoPartCloud(20, &parts);
  std::vector<FeatureView> views = testing::TwoPartViews(cloud, 2, 32);
  for (auto& v : views)
    for (auto& m : v.masks) {
      cv::Mat1b corner(v.camera.height, v.camera.width, uchar(0));
      corner(0, 0) = 255;  // one corner pixel: no depth there
      m = ViewMask::FromFull(corner);
    }
  RegionFeatureOptions options;
  options.iterations = 1;
  EXPECT_THROW(TrainRegionFeatures(cloud, views, options), DataError);
  views[0].masks[0] = ViewMask::FromFull(cv::Mat1b(10, 10, uchar(255)));  // of an image of the wrong size
  EXPECT_THROW(TrainRegionFeatures(cloud, views, options), DataError);
}

TEST(ViewMask, KeepsTheCropOfTheTightBox) {
  cv::Mat1b full(30, 40, uchar(0));
  cv::circle(full, {25, 12}, 5, 255, -1);
  full(2, 3) = 9;  // any non-zero value is inside
  const ViewMask mask = ViewMask::FromFull(full);
  EXPECT_EQ(mask.box, cv::boundingRect(full));
  EXPECT_EQ(mask.pixels.size(), mask.box.size());
  EXPECT_EQ(mask.Area(), cv::countNonZero(full));
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) ASSERT_EQ(mask.Contains(x, y), full(y, x) != 0) << x << "," << y;
  EXPECT_EQ(cv::countNonZero(mask.Full() != (full != 0)), 0);
  const ViewMask empty = ViewMask::FromFull(cv::Mat1b(30, 40, uchar(0)));
  EXPECT_EQ(empty.Area(), 0);
  EXPECT_FALSE(empty.Contains(0, 0));
  EXPECT_EQ(cv::countNonZero(empty.Full()), 0);
}

TEST(MaskScales, TwiceTheStdOfTheBackProjectedPoints) {
  // A fronto-parallel plane at z = 2 seen by a 40x40 camera; a 10x20 mask.
  raster::RasterCamera cam;
  cam.width = cam.height = 40;
  cam.fx = cam.fy = 40;
  cam.cx = cam.cy = 20;
  std::vector<float> depth(1600, 2.f * 0.8f), alpha(1600, 0.8f);
  cv::Mat1b mask(40, 40, uchar(0));
  mask(cv::Rect(5, 10, 10, 20)).setTo(255);
  const std::vector<float> s = MaskScales({ViewMask::FromFull(mask)}, depth, alpha, cam, 0.5, 5);
  // Erosion (3x3 count >= 5) keeps x 5..14 and y 10..29 except the four corners.
  double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0;
  for (int y = 10; y < 30; ++y)
    for (int x = 5; x < 15; ++x) {
      if ((y == 10 || y == 29) && (x == 5 || x == 14)) continue;
      const double px = (x + 0.5 - 20) / 40 * 2, py = (y + 0.5 - 20) / 40 * 2;
      n += 1, sx += px, sy += py, sxx += px * px, syy += py * py;
    }
  const double vx = sxx / n - (sx / n) * (sx / n), vy = syy / n - (sy / n) * (sy / n);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_NEAR(s[0], 2 * std::sqrt(vx + vy), 1e-5);
  // Where alpha is low there is no depth: too few points, NaN.
  std::vector<float> low(1600, 0.1f);
  EXPECT_TRUE(std::isnan(MaskScales({ViewMask::FromFull(mask)}, depth, low, cam, 0.5, 5)[0]));
}

// MaskScales on the full image, as it was computed before masks were kept as crops.
float FullImageScale(const cv::Mat1b& mask, const std::vector<float>& depth, const std::vector<float>& alpha,
                     const raster::RasterCamera& cam, double min_alpha, int min_points) {
  cv::Mat1f inside;
  mask.convertTo(inside, CV_32F, 1.0 / 255.0);
  cv::threshold(inside, inside, 0.0, 1.0, cv::THRESH_BINARY);
  cv::Mat1f count;
  cv::boxFilter(inside, count, CV_32F, cv::Size(3, 3), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  double n = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const float a = alpha[y * cam.width + x];
      if (inside(y, x) == 0 || count(y, x) < 4.5f || a < min_alpha) continue;
      const double z = depth[y * cam.width + x] / a;
      const Eigen::Vector3d p((x + 0.5 - cam.cx) / cam.fx * z, (y + 0.5 - cam.cy) / cam.fy * z, z);
      sum += p, sum2 += p.cwiseProduct(p), n += 1;
    }
  if (n < min_points) return std::numeric_limits<float>::quiet_NaN();
  const Eigen::Vector3d mean = sum / n;
  return static_cast<float>(2.0 * (sum2 / n - mean.cwiseProduct(mean)).cwiseMax(0.0).cwiseSqrt().norm());
}

TEST(MaskScales, CropsGiveTheFullImageAnswer) {
  raster::RasterCamera cam;
  cam.width = 48;
  cam.height = 36;
  cam.fx = cam.fy = 40;
  cam.cx = 24;
  cam.cy = 18;
  cv::RNG rng(3);
  std::vector<float> depth(48 * 36), alpha(48 * 36);
  for (std::size_t i = 0; i < depth.size(); ++i)
    alpha[i] = rng.uniform(0.3f, 1.f), depth[i] = alpha[i] * rng.uniform(1.f, 3.f);
  std::vector<cv::Mat1b> full(4, cv::Mat1b());
  for (auto& m : full) m = cv::Mat1b(36, 48, uchar(0));
  full[0](cv::Rect(0, 0, 7, 5)).setTo(255);     // on the image's corner
  full[1](cv::Rect(40, 10, 8, 26)).setTo(255);  // on the right and bottom edges
  cv::circle(full[2], {20, 18}, 9, 255, -1);    // inside
  for (int y = 0; y < 36; ++y)                  // a ragged blob
    for (int x = 0; x < 48; ++x)
      if (rng.uniform(0.f, 1.f) < 0.7f && (x - 30) * (x - 30) + (y - 10) * (y - 10) < 120)
        full[3](y, x) = 255;
  std::vector<ViewMask> crops;
  for (const auto& m : full) crops.push_back(ViewMask::FromFull(m));
  const std::vector<float> s = MaskScales(crops, depth, alpha, cam, 0.5, 3);
  ASSERT_EQ(s.size(), full.size());
  for (std::size_t m = 0; m < full.size(); ++m) {
    const float expected = FullImageScale(full[m], depth, alpha, cam, 0.5, 3);
    ASSERT_TRUE(std::isfinite(expected)) << m;
    EXPECT_NEAR(s[m], expected, 1e-5 * expected) << m;
  }
}

TEST(QuantileTransform, RanksAndInterpolation) {
  const QuantileTransform q({4.0, 1.0, 2.0, 3.0, 5.0});
  EXPECT_DOUBLE_EQ(q(1.0), 0.0);
  EXPECT_DOUBLE_EQ(q(3.0), 0.5);
  EXPECT_DOUBLE_EQ(q(5.0), 1.0);
  EXPECT_DOUBLE_EQ(q(2.5), 0.375);
  EXPECT_DOUBLE_EQ(q(-1.0), 0.0);
  EXPECT_DOUBLE_EQ(q(9.0), 1.0);
}

}  // namespace
}  // namespace pugs::region
