// Feature training end to end on a two-part synthetic object: the trained features separate
// the parts (cosines, and clustering recovers them); mask scales and the quantile transform.
#include "pugs/region/region_features.h"

#include <gtest/gtest.h>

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
    for (auto& m : v.masks) m.setTo(0), m(0, 0) = 255;  // one corner pixel: no depth there
  RegionFeatureOptions options;
  options.iterations = 1;
  EXPECT_THROW(TrainRegionFeatures(cloud, views, options), DataError);
  views[0].masks[0] = cv::Mat1b(10, 10, uchar(255));  // wrong size
  EXPECT_THROW(TrainRegionFeatures(cloud, views, options), DataError);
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
  const std::vector<float> s = MaskScales({mask}, depth, alpha, cam, 0.5, 5);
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
  EXPECT_TRUE(std::isnan(MaskScales({mask}, depth, low, cam, 0.5, 5)[0]));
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
