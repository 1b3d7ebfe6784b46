// The shipped samples agree with themselves: cameras, conventions, renders and ground truth.
// (1) Ground-truth depth of each view, back-projected and re-projected into other views,
//     lands inside their alpha masks for >= 99% of mask pixels.
// (Volumes: samples_volume_test.cpp.)
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>


#include "pugs/core/atomic_file.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"

namespace {

const std::filesystem::path kSamples = std::filesystem::path(PUGS_SOURCE_DIR) / "samples";

std::vector<std::string> SampleIds() {
  return pugs::io::LoadDataset(kSamples).scene_ids;
}

class Sample : public ::testing::TestWithParam<std::string> {};

TEST_P(Sample, GroundTruthDepthReprojectsInsideTheMasks) {
  const std::filesystem::path folder = kSamples / "scenes" / GetParam();
  const pugs::io::Scene scene = pugs::io::LoadScene(folder);
  const auto truth = nlohmann::json::parse(pugs::ReadTextFile(folder / "ground_truth.json"));
  const double depth_scale = truth.at("depth_scale_m").get<double>();
  ASSERT_GE(scene.views.size(), 8u);
  std::vector<cv::Mat> masks, targets;
  for (const auto& view : scene.views) {
    const pugs::io::Image image = pugs::io::LoadImage(view.image_path);
    ASSERT_TRUE(image.has_alpha()) << view.image_path;
    masks.push_back(image.alpha > 0.5f);
    targets.push_back(image.alpha > 0.0f);
  }
  long long mask_pixels = 0, with_depth = 0, checked = 0, inside = 0, inside_strict = 0;
  const int n = static_cast<int>(scene.views.size());
  for (int i = 0; i < n; ++i) {
    const auto& view = scene.views[i];
    const auto depth_path = folder / "gt" / "depth" / view.name;
    const cv::Mat depth = cv::imread(depth_path.string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(depth.type(), CV_16UC1) << depth_path;
    const pugs::Rigid3d world_from_cam = view.cam_from_world.inverse();
    const auto& c = view.camera;
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u) {
        if (!masks[i].at<uchar>(v, u)) continue;
        ++mask_pixels;
        const double z = depth.at<std::uint16_t>(v, u) * depth_scale;
        if (z <= 0) continue;
        ++with_depth;
        const Eigen::Vector3d point_cam((u + 0.5 - c.cx()) / c.fx() * z, (v + 0.5 - c.cy()) / c.fy() * z, z);
        const Eigen::Vector3d point_world = world_from_cam * point_cam;
        for (int step : {1, n / 3, n / 2}) {  // near and far views
          const auto& other = scene.views[(i + step) % n];
          const Eigen::Vector3d in_other = other.cam_from_world * point_world;
          if (in_other.z() <= 0) continue;
          const Eigen::Vector2d uv = pugs::ProjectPinhole(in_other, other.camera.fx(), other.camera.fy(),
                                                          other.camera.cx(), other.camera.cy());
          const int pu = static_cast<int>(std::floor(uv.x())), pv = static_cast<int>(std::floor(uv.y()));
          ++checked;
          if (pu >= 0 && pv >= 0 && pu < other.camera.width && pv < other.camera.height &&
              targets[(i + step) % n].at<uchar>(pv, pu)) {
            ++inside;
            inside_strict += masks[(i + step) % n].at<uchar>(pv, pu) != 0;
          }
        }
      }
  }
  ASSERT_GT(mask_pixels, 1000);
  EXPECT_GE(static_cast<double>(with_depth) / mask_pixels, 0.99) << "mask pixels without depth";
  // Silhouettes are antialiased: the source pixels are those with alpha > 0.5, and a point
  // lands "inside" another view where its alpha > 0 (every pixel the object touches). Against
  // the alpha > 0.5 mask instead, a rim point can fall a pixel outside; about 97% still land
  // inside it, which a wrong convention (a flipped axis, a swapped pose) would drive far lower.
  EXPECT_GE(static_cast<double>(inside) / checked, 0.99) << inside << " of " << checked << " re-projections inside";
  EXPECT_GE(static_cast<double>(inside_strict) / checked, 0.95) << inside_strict << " of " << checked;
  RecordProperty("inside_fraction", std::to_string(static_cast<double>(inside) / checked));
  RecordProperty("inside_fraction_of_alpha_half_mask", std::to_string(static_cast<double>(inside_strict) / checked));
}

INSTANTIATE_TEST_SUITE_P(Shipped, Sample, ::testing::ValuesIn(SampleIds()));

}  // namespace
