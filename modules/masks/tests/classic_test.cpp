// The classic provider on synthetic images with known regions.
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pugs/core/options.h"
#include "pugs/masks/classic.h"

namespace pugs::masks {
namespace {

// A 96x96 image: object = disc of radius 40; left half red with a brightness ramp (shading),
// right half dark blue; outside the disc a bright green background that must never appear.
void TwoPartDisc(cv::Mat& rgb, cv::Mat& alpha, cv::Mat1b& left, cv::Mat1b& right) {
  rgb = cv::Mat(96, 96, CV_32FC3, cv::Scalar(0, 1, 0));
  alpha = cv::Mat::zeros(96, 96, CV_32FC1);
  left = cv::Mat1b::zeros(96, 96);
  right = cv::Mat1b::zeros(96, 96);
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      if ((x - 48) * (x - 48) + (y - 48) * (y - 48) > 40 * 40) continue;
      alpha.at<float>(y, x) = 1.0f;
      const float shade = 0.6f + 0.4f * y / 96.0f;
      if (x < 48) {
        rgb.at<cv::Vec3f>(y, x) = {0.9f * shade, 0.25f * shade, 0.2f * shade};
        left(y, x) = 255;
      } else {
        rgb.at<cv::Vec3f>(y, x) = {0.1f, 0.12f, 0.35f};
        right(y, x) = 255;
      }
    }
}

double Purity(const Mask& mask, const cv::Mat1b& part) {
  return cv::countNonZero(mask.pixels & part) / static_cast<double>(mask.area);
}

TEST(ClassicMasks, SeparatesTwoColouredPartsInsideTheAlpha) {
  cv::Mat rgb, alpha;
  cv::Mat1b left, right;
  TwoPartDisc(rgb, alpha, left, right);
  ClassicOptions options;
  const auto masks = ClassicMasks(rgb, alpha, options);
  ASSERT_FALSE(masks.empty());
  const cv::Mat1b object = alpha > 0.5;
  bool left_found = false, right_found = false;
  for (const Mask& mask : masks) {
    EXPECT_EQ(cv::countNonZero(mask.pixels & ~object), 0);  // never outside the object
    EXPECT_GE(mask.area, options.min_area);
    EXPECT_GE(mask.level, 0);
    EXPECT_LT(mask.level, 3);
    EXPECT_GT(std::max(Purity(mask, left), Purity(mask, right)), 0.97);
    if (mask.level == 0) {
      left_found |= Purity(mask, left) > 0.97 && mask.area > 0.95 * cv::countNonZero(left);
      right_found |= Purity(mask, right) > 0.97 && mask.area > 0.95 * cv::countNonZero(right);
    }
  }
  // The coarsest level holds each part whole (the shading ramp does not split the red part).
  EXPECT_TRUE(left_found);
  EXPECT_TRUE(right_found);
}

TEST(ClassicMasks, ObjectMaskOptionAndEmptyAlpha) {
  cv::Mat rgb, alpha;
  cv::Mat1b left, right;
  TwoPartDisc(rgb, alpha, left, right);
  ClassicOptions options;
  options.object_mask = true;
  const auto masks = ClassicMasks(rgb, alpha, options);
  ASSERT_FALSE(masks.empty());
  EXPECT_EQ(masks[0].level, 0);
  EXPECT_EQ(masks[0].area, cv::countNonZero(alpha > 0.5));
  for (std::size_t i = 1; i < masks.size(); ++i) EXPECT_GE(masks[i].level, 1);
  EXPECT_TRUE(ClassicMasks(rgb, cv::Mat::zeros(96, 96, CV_32FC1), options).empty());
}

TEST(ClassicMasks, SuperpixelSizeAndMinAreaScaleWithTheImage) {
  // The two-part disc with per-pixel noise, then the same image 4x larger (nearest neighbour).
  cv::Mat rgb, alpha;
  cv::Mat1b left, right;
  TwoPartDisc(rgb, alpha, left, right);
  cv::Mat noise(rgb.size(), CV_32FC3);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.06);
  rgb += noise;
  cv::Mat big_rgb, big_alpha;
  cv::resize(rgb, big_rgb, cv::Size(), 4, 4, cv::INTER_NEAREST);
  cv::resize(alpha, big_alpha, cv::Size(), 4, 4, cv::INTER_NEAREST);
  ClassicOptions options;
  options.reference_side = 96;  // the small image is at the reference size: nothing scales
  const auto small = ClassicMasks(rgb, alpha, options);
  const auto big = ClassicMasks(big_rgb, big_alpha, options);
  ASSERT_FALSE(small.empty());
  for (const Mask& mask : big) EXPECT_GE(mask.area, 16 * options.min_area);
  EXPECT_NEAR(double(big.size()), double(small.size()), 0.25 * small.size())
      << small.size() << " vs " << big.size();
  options.reference_side = 0;  // never scale: the fixed superpixels resolve the noise blocks
  const auto unscaled = ClassicMasks(big_rgb, big_alpha, options);
  EXPECT_GT(unscaled.size(), 2 * big.size()) << unscaled.size() << " vs " << big.size();
}

TEST(ClassicMasks, OptionsAreChecked) {
  ClassicOptions options;
  EXPECT_NO_THROW(CheckOptions(options));
  options.levels = {};
  EXPECT_THROW(CheckOptions(options), OptionError);
  options.levels = {5, 5};
  EXPECT_THROW(CheckOptions(options), OptionError);
  options = {};
  options.superpixel_size = 1;
  EXPECT_THROW(CheckOptions(options), OptionError);
  options = {};
  options.reference_side = -1;
  EXPECT_THROW(CheckOptions(options), OptionError);
}

}  // namespace
}  // namespace pugs::masks
