#include "pugs/raster/gaussian_cloud.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace pugs::raster
