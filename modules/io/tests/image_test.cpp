#include "pugs/io/image.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pugs/core/error.h"
#include "test_util.h"

namespace pugs::io {
namespace {

using testing::TempDir;

TEST(Image, RgbaKeepsAlphaAsMaskAndConvertsToRgbOrder) {
  TempDir dir("image_rgba");
  cv::Mat bgra(4, 6, CV_8UC4, cv::Scalar(255, 0, 0, 0));  // blue, transparent
  bgra.at<cv::Vec4b>(1, 2) = cv::Vec4b(0, 0, 255, 255);    // red, opaque
  cv::imwrite((dir / "a.png").string(), bgra);
  Image image = LoadImage(dir / "a.png");
  ASSERT_TRUE(image.has_alpha());
  EXPECT_EQ(image.rgb.at<cv::Vec3f>(1, 2), cv::Vec3f(1, 0, 0));
  EXPECT_EQ(image.rgb.at<cv::Vec3f>(0, 0), cv::Vec3f(0, 0, 1));
  EXPECT_EQ(image.alpha.at<float>(1, 2), 1.0f);
  EXPECT_EQ(image.alpha.at<float>(0, 0), 0.0f);
  CompositeOnBackground(image, cv::Vec3f(1, 1, 1));
  EXPECT_EQ(image.rgb.at<cv::Vec3f>(0, 0), cv::Vec3f(1, 1, 1));
  EXPECT_EQ(image.rgb.at<cv::Vec3f>(1, 2), cv::Vec3f(1, 0, 0));
}

TEST(Image, SixteenBitGreyAndAreaDownscale) {
  TempDir dir("image_16");
  cv::Mat grey(4, 4, CV_16UC1, cv::Scalar(0));
  grey(cv::Rect(0, 0, 2, 2)).setTo(65535);
  cv::imwrite((dir / "g.png").string(), grey);
  const Image half = LoadImage(dir / "g.png", 2);
  ASSERT_EQ(half.rgb.cols, 2);
  EXPECT_FALSE(half.has_alpha());
  EXPECT_NEAR(half.rgb.at<cv::Vec3f>(0, 0)[1], 1.0f, 1e-6);
  EXPECT_NEAR(half.rgb.at<cv::Vec3f>(1, 1)[1], 0.0f, 1e-6);
  EXPECT_THROW(LoadImage(dir / "g.png", 0), OptionError);
}

TEST(Image, DownscaleToFitTheLongerSide) {
  EXPECT_EQ(DownscaleToFit(256, 256, 1600), 1);
  EXPECT_EQ(DownscaleToFit(1600, 900, 1600), 1);
  EXPECT_EQ(DownscaleToFit(1601, 900, 1600), 2);
  EXPECT_EQ(DownscaleToFit(900, 4000, 1600), 3);      // the longer side, whichever it is
  EXPECT_EQ(DownscaleToFit(6000, 4000, 1600, 2), 4);  // raised above the requested factor
  EXPECT_EQ(DownscaleToFit(6000, 4000, 1600, 8), 8);  // never lowered
  EXPECT_EQ(DownscaleToFit(6000, 4000, 0, 2), 2);     // 0: no limit
  for (int side = 1; side < 5000; side += 37)
    for (int max_side : {1, 16, 100, 1024}) {
      const int f = DownscaleToFit(side, 1, max_side);
      EXPECT_LE(side / f, max_side);  // fits, as LoadImage rounds the size down
      if (f > 1) {
        EXPECT_GT(side / (f - 1), max_side);  // and is the smallest factor that does
      }
    }
  EXPECT_THROW(DownscaleToFit(10, 10, 5, 0), OptionError);
  EXPECT_THROW(DownscaleToFit(10, 10, -1), OptionError);
}

TEST(Image, MissingCorruptAndMismatchedImages) {
  TempDir dir("image_bad");
  EXPECT_THROW(LoadImage(dir / "none.png"), DataError);
  testing::WriteBytes(dir / "bad.png", "\x89PNG garbage");
  EXPECT_THROW(LoadImage(dir / "bad.png"), DataError);
  cv::imwrite((dir / "small.png").string(), cv::Mat(10, 10, CV_8UC3, cv::Scalar::all(0)));
  View view;
  view.image_path = dir / "small.png";
  view.camera = Camera::Pinhole(20, 10, 10, 10, 10, 5);
  try {
    LoadViewImage(view);
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("image is 10x10 but its camera says 20x10"), std::string::npos) << e.what();
  }
}

// A dot imaged through a distorting lens lands, after undistortion, where the pinhole camera
// puts it.
TEST(Image, UndistortionMovesPointsToTheirPinholePositions) {
  TempDir dir("image_undistort");
  Camera distorted;
  distorted.model = CameraModel::kOpenCv;
  distorted.width = 200;
  distorted.height = 160;
  distorted.params = {150, 150, 100, 80, -0.25, 0.05, 0.0, 0.0};
  const Eigen::Vector2d ideal_pixel(170.5, 30.5);
  // Normalised ideal coordinates, distorted by the OPENCV model, then to pixels.
  const double x = (ideal_pixel.x() - 100) / 150, y = (ideal_pixel.y() - 80) / 150, r2 = x * x + y * y;
  const double radial = 1 - 0.25 * r2 + 0.05 * r2 * r2;
  const Eigen::Vector2d distorted_pixel(150 * x * radial + 100, 150 * y * radial + 80);
  cv::Mat image(160, 200, CV_8UC3, cv::Scalar::all(0));
  // Continuous (u, v) centre of pixel (i, j) is (i + 0.5, j + 0.5).
  cv::circle(image, cv::Point(static_cast<int>(distorted_pixel.x()), static_cast<int>(distorted_pixel.y())), 1,
             cv::Scalar::all(255), cv::FILLED);
  cv::imwrite((dir / "d.png").string(), image);
  View view;
  view.image_path = dir / "d.png";
  view.distorted_camera = distorted;
  view.camera = distorted.PinholePart();
  const Image undistorted = LoadViewImage(view);
  cv::Mat grey;
  cv::cvtColor(undistorted.rgb, grey, cv::COLOR_RGB2GRAY);
  cv::Point peak;
  cv::minMaxLoc(grey, nullptr, nullptr, nullptr, &peak);
  EXPECT_LT((Eigen::Vector2d(peak.x + 0.5, peak.y + 0.5) - ideal_pixel).norm(), 1.6)
      << "peak at " << peak << ", distorted at " << distorted_pixel.transpose();
  EXPECT_GT((distorted_pixel - ideal_pixel).norm(), 5.0);  // the test is not trivial
}

}  // namespace
}  // namespace pugs::io
