// Small synthetic scenes for the view-selection and stage tests: RGBA PNGs whose alpha
// masks are discs of chosen radii on a transparent background.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace pugs::vlm::testing {

/// A fresh folder under the temp dir, removed again when the test ends.
class TempDir {
 public:
  explicit TempDir(const std::string& name) {
    std::random_device random;
    path_ = std::filesystem::temp_directory_path() / ("pugs_vlm_" + name + "_" + std::to_string(random()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

inline void WriteDiscImage(const std::filesystem::path& path, int radius, int size = 64) {
  cv::Mat image(size, size, CV_8UC4, cv::Scalar(0, 0, 255, 0));  // red, fully transparent
  cv::circle(image, {size / 2, size / 2}, radius, cv::Scalar(20, 120, 200, 255), cv::FILLED);
  std::filesystem::create_directories(path.parent_path());
  cv::imwrite(path.string(), image);
}

/// scene/images/view_<i>.png with the given disc radii.
inline std::filesystem::path WriteScene(const std::filesystem::path& scene, const std::vector<int>& radii) {
  for (std::size_t i = 0; i < radii.size(); ++i)
    WriteDiscImage(scene / "images" / ("view_" + std::to_string(i) + ".png"), radii[i]);
  return scene;
}

}  // namespace pugs::vlm::testing
