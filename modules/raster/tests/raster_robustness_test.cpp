// Bad input: NaN/Inf parameters, zero-size images, nothing in view, misuse of the API.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "pugs/raster/rasterizer.h"
#include "reference_renderer.h"
#include "test_scenes.h"

namespace pugs::raster::testing {
namespace {

bool AllFinite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

TEST(RasterRobustness, NonFiniteParametersAreSkipped) {
  Gaussians g = ToFloat(RandomScene(50, 4));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  g.positions[0] = nan;
  g.log_scales[3 * 1 + 2] = inf;
  g.rotations[4 * 2 + 0] = -inf;
  g.opacity_logits[3] = nan;
  g.sh_dc[3 * 4 + 1] = inf;
  for (int k = 0; k < 4; ++k) g.rotations[4 * 5 + k] = 0.f;  // zero quaternion
  g.log_scales[3 * 6] = 200.f;                               // overflows exp
  Rasterizer r;
  RenderImages img;
  const RasterCamera cam = MakeTestCamera(40, 30);
  const RenderOptions opts = AllOutputs();
  ASSERT_TRUE(r.Forward(cam, g, opts, &img).ok());
  EXPECT_EQ(r.stats().num_invalid, 6u);
  EXPECT_TRUE(AllFinite(img.rgb));
  EXPECT_TRUE(AllFinite(img.depth));
  EXPECT_TRUE(AllFinite(img.normal));
  GaussianGradients grads;
  ASSERT_TRUE(r.Backward(cam, g, img, &grads).ok());
  EXPECT_TRUE(AllFinite(grads.params.positions));
  EXPECT_TRUE(AllFinite(grads.params.log_scales));
  EXPECT_TRUE(AllFinite(grads.params.rotations));
  for (int k = 0; k < 3; ++k) EXPECT_EQ(grads.params.positions[k], 0.f);
}

TEST(RasterRobustness, ZeroSizeImage) {
  const Gaussians g = ToFloat(RandomScene(20, 1));
  for (auto [w, h] : {std::pair{0, 0}, std::pair{0, 10}, std::pair{10, 0}}) {
    RasterCamera cam = MakeTestCamera(16, 16);
    cam.width = w;
    cam.height = h;
    Rasterizer r;
    RenderImages img;
    ASSERT_TRUE(r.Forward(cam, g, AllOutputs(), &img).ok());
    EXPECT_TRUE(img.rgb.empty());
    GaussianGradients grads;
    ASSERT_TRUE(r.Backward(cam, g, RenderImages{}, &grads).ok());
    EXPECT_EQ(grads.params.positions.size(), g.positions.size());
  }
}

TEST(RasterRobustness, NothingInViewGivesBackground) {
  Gaussians g = ToFloat(RandomScene(30, 2));
  for (size_t i = 0; i < g.size(); ++i) g.positions[3 * i + 2] = -10.f;  // behind the camera
  Rasterizer r;
  RenderImages img;
  RenderOptions opts = AllOutputs();
  ASSERT_TRUE(r.Forward(MakeTestCamera(20, 20), g, opts, &img).ok());
  EXPECT_EQ(r.stats().num_visible, 0u);
  for (int c = 0; c < 3; ++c)
    for (int p = 0; p < 400; ++p) EXPECT_EQ(img.rgb[c * 400 + p], opts.background[c]);
  for (float a : img.alpha) EXPECT_EQ(a, 0.f);
  GaussianGradients grads;
  ASSERT_TRUE(r.Backward(MakeTestCamera(20, 20), g, img, &grads).ok());
  for (float v : grads.params.positions) EXPECT_EQ(v, 0.f);

  Gaussians empty;
  ASSERT_TRUE(r.Forward(MakeTestCamera(20, 20), empty, opts, &img).ok());
  EXPECT_EQ(img.rgb.size(), 1200u);
}

// A gradient struct reused across renders must not keep stale entries.
TEST(RasterRobustness, ReusedGradientsAreOverwritten) {
  SceneOptions so;
  so.sh_degree = 2;
  so.feature_dim = 3;
  Gaussians g = ToFloat(RandomScene(60, 9, so));
  const RasterCamera cam = MakeTestCamera(32, 24);
  Rasterizer r;
  RenderImages img;
  GaussianGradients reused;
  ASSERT_TRUE(r.Forward(cam, g, AllOutputs(), &img).ok());
  RenderImages w = img;
  w.plane_depth.clear();
  ASSERT_TRUE(r.Backward(cam, g, w, &reused).ok());
  for (size_t i = 0; i < 10; ++i) g.positions[3 * i + 2] = -10.f;  // now behind the camera
  RenderOptions depth_only;
  depth_only.rgb = false;
  depth_only.depth = true;
  ASSERT_TRUE(r.Forward(cam, g, depth_only, &img).ok());
  ASSERT_TRUE(r.Backward(cam, g, img, &reused).ok());
  GaussianGradients fresh;
  ASSERT_TRUE(r.Backward(cam, g, img, &fresh).ok());
  EXPECT_EQ(reused.params.positions, fresh.params.positions);
  EXPECT_EQ(reused.params.sh_dc, fresh.params.sh_dc);
  EXPECT_EQ(reused.params.sh_rest, fresh.params.sh_rest);
  EXPECT_EQ(reused.params.features, fresh.params.features);
  EXPECT_EQ(reused.mean2d, fresh.mean2d);
  for (float v : fresh.params.sh_dc) EXPECT_EQ(v, 0.f);
  for (size_t i = 0; i < 30; ++i) EXPECT_EQ(fresh.params.positions[i], 0.f);
}

TEST(RasterRobustness, ClearErrors) {
  Rasterizer r;
  RenderImages img;
  const Gaussians g = ToFloat(RandomScene(10, 3));
  RasterCamera bad = MakeTestCamera(10, 10);
  bad.fx = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(r.Forward(bad, g, RenderOptions{}, &img).ok());
  bad = MakeTestCamera(10, 10);
  bad.width = -1;
  EXPECT_FALSE(r.Forward(bad, g, RenderOptions{}, &img).ok());
  Gaussians broken = g;
  broken.positions.pop_back();
  const auto status = r.Forward(MakeTestCamera(10, 10), broken, RenderOptions{}, &img);
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message.find("inconsistent"), std::string::npos);
  GaussianGradients grads;
  Rasterizer fresh;
  EXPECT_FALSE(fresh.Backward(MakeTestCamera(10, 10), g, img, &grads).ok());
  ASSERT_TRUE(r.Forward(MakeTestCamera(10, 10), g, RenderOptions{}, &img).ok());
  RenderImages wrong;
  wrong.rgb.resize(5);
  EXPECT_FALSE(r.Backward(MakeTestCamera(10, 10), g, wrong, &grads).ok());
  RenderImages not_rendered;
  not_rendered.depth.resize(100);
  EXPECT_FALSE(r.Backward(MakeTestCamera(10, 10), g, not_rendered, &grads).ok());
  RasterizerOptions ro;
  ro.isa = "neon";
  EXPECT_FALSE(ro.Check());
  Rasterizer bad_options(ro);
  EXPECT_FALSE(bad_options.Forward(MakeTestCamera(10, 10), g, RenderOptions{}, &img).ok());
}

}  // namespace
}  // namespace pugs::raster::testing
