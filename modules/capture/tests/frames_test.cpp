// Frame selection: the sharpness measure against a slow reference, window selection, blur
// dropping, video decoding through OpenCV, and the refusals.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <unistd.h>

#include <random>

#include "pugs/capture/frames.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::capture {
namespace {

cv::Mat Textured(int seed, int w = 96, int h = 72) {
  cv::Mat image(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(image, image, cv::Size(3, 3), 0.8);
  return image;
}

class FramesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("pugs_frames_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "photos");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST(Sharpness, IsTheVarianceOfTheLaplacian) {
  const cv::Mat image = Textured(3);
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  // Slow reference: 4-neighbour Laplacian with OpenCV's default border (reflect 101).
  auto at = [&](int r, int c) {
    r = r < 0 ? -r : (r >= grey.rows ? 2 * grey.rows - 2 - r : r);
    c = c < 0 ? -c : (c >= grey.cols ? 2 * grey.cols - 2 - c : c);
    return static_cast<double>(grey.at<std::uint8_t>(r, c));
  };
  double sum = 0, sum2 = 0;
  for (int r = 0; r < grey.rows; ++r)
    for (int c = 0; c < grey.cols; ++c) {
      const double l = at(r - 1, c) + at(r + 1, c) + at(r, c - 1) + at(r, c + 1) - 4 * at(r, c);
      sum += l;
      sum2 += l * l;
    }
  const double n = grey.total(), variance = sum2 / n - (sum / n) * (sum / n);
  EXPECT_NEAR(Sharpness(image), variance, 1e-6 * variance);
  cv::Mat blurred;
  cv::GaussianBlur(image, blurred, cv::Size(9, 9), 3.0);
  EXPECT_LT(Sharpness(blurred), 0.1 * Sharpness(image));
  EXPECT_EQ(Sharpness(cv::Mat(20, 20, CV_8UC1, cv::Scalar(7))), 0.0);
}

TEST_F(FramesTest, PicksTheSharpestOfEachWindowAndDropsBlurredOnes) {
  // 12 photos in windows of 2: in each the second is blurred, except window 4 where both are.
  for (int i = 0; i < 12; ++i) {
    cv::Mat image = Textured(i);
    if (i % 2 == 1 || i == 8) cv::GaussianBlur(image, image, cv::Size(9, 9), 3.0);
    cv::imwrite((dir_ / "photos" / cv::format("img_%02d.jpg", i)).string(), image, {cv::IMWRITE_JPEG_QUALITY, 95});
  }
  FrameOptions options;
  options.every = 2;
  const FrameReport report = ExtractFrames(dir_ / "photos", dir_ / "frames", options);
  EXPECT_FALSE(report.video);
  EXPECT_EQ(report.frames_read, 12);
  ASSERT_EQ(report.candidates.size(), 6u);
  EXPECT_EQ(report.KeptCount(), 5);
  for (int w = 0; w < 6; ++w) {
    if (w == 4) {
      EXPECT_FALSE(report.candidates[w].kept);
      EXPECT_EQ(report.candidates[w].reason, "blurred");
    } else {
      EXPECT_TRUE(report.candidates[w].kept) << w;
      EXPECT_EQ(report.candidates[w].index, 2 * w);  // the sharp one of the pair
      EXPECT_EQ(report.candidates[w].name, cv::format("img_%02d.png", 2 * w));
      EXPECT_TRUE(std::filesystem::exists(dir_ / "frames" / report.candidates[w].name));
    }
  }
  EXPECT_FALSE(std::filesystem::exists(dir_ / "frames/img_08.png"));
  const auto doc = nlohmann::json::parse(ReadTextFile(dir_ / "frames/frames.json"));
  EXPECT_EQ(doc["format"], "pugs.frames/1");
  EXPECT_EQ(doc["kept"], 5);
  // Rerun with a cap: replaces the folder as a whole.
  options.max_frames = 3;
  const FrameReport capped = ExtractFrames(dir_ / "photos", dir_ / "frames", options);
  EXPECT_EQ(capped.KeptCount(), 3);
  int pngs = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir_ / "frames")) pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, 3);
}

TEST_F(FramesTest, DecodesAVideoAndDownscales) {
  const std::filesystem::path video = dir_ / "clip.avi";
  cv::VideoWriter writer(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(160, 120));
  ASSERT_TRUE(writer.isOpened());
  for (int i = 0; i < 9; ++i) writer.write(Textured(i, 160, 120));
  writer.release();
  FrameOptions options;
  options.every = 3;
  options.max_size = 80;
  options.blur_ratio = 0.0;
  const FrameReport report = ExtractFrames(video, dir_ / "frames", options);
  EXPECT_TRUE(report.video);
  EXPECT_EQ(report.frames_read, 9);
  EXPECT_EQ(report.KeptCount(), 3);
  EXPECT_EQ(report.width, 80);
  EXPECT_EQ(report.height, 60);
  EXPECT_EQ(cv::imread((dir_ / "frames" / report.candidates[0].name).string()).cols, 80);
}

TEST_F(FramesTest, RefusesUndecodableVideoEmptyFolderAndMixedSizes) {
  WriteTextAtomically(dir_ / "broken.mp4", "this is not a video");
  try {
    ExtractFrames(dir_ / "broken.mp4", dir_ / "frames", {});
    FAIL() << "no error";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot decode this video"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("broken.mp4"), std::string::npos);
  }
  EXPECT_THROW(ExtractFrames(dir_ / "photos", dir_ / "frames", {}), DataError);  // empty folder
  cv::imwrite((dir_ / "photos/a.png").string(), Textured(1, 64, 48));
  cv::imwrite((dir_ / "photos/b.png").string(), Textured(2, 64, 40));
  cv::imwrite((dir_ / "photos/c.png").string(), Textured(3, 64, 48));
  EXPECT_THROW(ExtractFrames(dir_ / "photos", dir_ / "frames", {}), DataError);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "frames"));
  for (const auto& e : std::filesystem::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find("frames.tmp"), std::string::npos) << "staging folder left behind";
  FrameOptions bad;
  bad.every = 0;
  EXPECT_THROW(ExtractFrames(dir_ / "photos", dir_ / "frames", bad), OptionError);
}

}  // namespace
}  // namespace pugs::capture
