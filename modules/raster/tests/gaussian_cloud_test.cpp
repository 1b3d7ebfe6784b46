#include "pugs/raster/gaussian_cloud.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pugs/raster/rasterizer.h"

namespace pugs::raster {
namespace {

TEST(RasterGaussianCloud, RoundTripAndRender) {
  GaussianCloud cloud;
  cloud.resize(3);
  for (size_t i = 0; i < 3; ++i) {
    GaussianPoint& p = cloud[i];
    p.x = 0.1f * float(i);
    p.y = -0.05f * float(i);
    p.z = 0.f;
    for (int k = 0; k < 3; ++k) p.scale[k] = -2.f - 0.1f * float(k);
    for (int k = 0; k < 45; ++k) p.f_rest[k] = 0.01f * float(k);
    for (int k = 0; k < 32; ++k) p.feat[k] = float(k);
    p.opacity = 1.f;
  }
  const Gaussians g = ToRasterGaussians(cloud, 3, true);
  ASSERT_TRUE(g.Check());
  EXPECT_EQ(g.size(), 3u);
  EXPECT_EQ(g.sh_rest[45 + 7], cloud[1].f_rest[7]);
  EXPECT_EQ(g.features[32 * 2 + 5], 5.f);
  GaussianCloud back = cloud;
  for (auto& p : back) p.x = 9.f;
  ASSERT_TRUE(CopyToCloud(g, &back));
  EXPECT_EQ(back[2].x, cloud[2].x);

  RasterCamera cam;
  cam.width = cam.height = 32;
  cam.fx = cam.fy = 40.f;
  cam.cx = cam.cy = 16.f;
  cam.t[2] = 3.f;
  Rasterizer r;
  RenderImages img;
  ASSERT_TRUE(r.Forward(cam, g, RenderOptions{}, &img).ok());
  EXPECT_EQ(r.stats().num_visible, 3u);
}

// A small Gaussian seen through an io camera and pose lands where the pinhole projection of
// its centre says (the two camera types share one convention).
TEST(RasterGaussianCloud, IoCameraConvertsWithTheSameProjection) {
  const io::Camera camera = io::Camera::Pinhole(64, 48, 50.0, 52.0, 30.5, 20.25);
  Rigid3d cam_from_world = Rigid3d::Identity();
  cam_from_world.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  cam_from_world.translation() = Eigen::Vector3d(0.1, -0.2, 2.5);
  const Eigen::Vector3d point_cam(0.35, 0.12, 2.0);
  const Eigen::Vector3d point_world = cam_from_world.inverse() * point_cam;
  GaussianCloud cloud(1, 1);
  cloud[0].x = static_cast<float>(point_world.x());
  cloud[0].y = static_cast<float>(point_world.y());
  cloud[0].z = static_cast<float>(point_world.z());
  for (float& s : cloud[0].scale) s = std::log(0.004f);
  cloud[0].opacity = 4.f;
  const RasterCamera raster_camera = ToRasterCamera(camera, cam_from_world);
  Rasterizer rasterizer;
  RenderOptions options;
  options.alpha = true;
  RenderImages images;
  ASSERT_TRUE(rasterizer.Forward(raster_camera, ToRasterGaussians(cloud, 0, false), options, &images).ok());
  const auto peak = std::max_element(images.alpha.begin(), images.alpha.end()) - images.alpha.begin();
  const Eigen::Vector2d uv = ProjectPinhole(point_cam, 50.0, 52.0, 30.5, 20.25);
  EXPECT_EQ(peak % 64, static_cast<long>(std::floor(uv.x())));
  EXPECT_EQ(peak / 64, static_cast<long>(std::floor(uv.y())));
  io::Camera distorted = camera;
  distorted.model = io::CameraModel::kOpenCv;
  distorted.params.insert(distorted.params.end(), {0.1, 0.0, 0.0, 0.0});
  EXPECT_THROW(ToRasterCamera(distorted, cam_from_world), std::invalid_argument);
}

}  // namespace
}  // namespace pugs::raster
