// PixelWeights: the per-pixel blend weights reproduce Forward's channels and Backward's channel
// gradients at the chosen pixels.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "pugs/raster/rasterizer.h"
#include "reference_renderer.h"
#include "test_scenes.h"

namespace pugs::raster::testing {
namespace {

template <typename T>
void CheckWeights(const BasicGaussians<T>& scene, const RasterCamera& cam, const std::string& isa, double tol,
                  const std::string& what) {
  RasterizerOptions opt;
  opt.isa = isa;
  BasicRasterizer<T> r(opt);
  RenderOptions ro;
  ro.rgb = false;
  ro.alpha = true;
  ro.features = true;
  BasicRenderImages<T> img;
  ASSERT_TRUE(r.Forward(cam, scene, ro, &img).ok()) << what;
  const int D = scene.feature_dim;
  const int64_t HW = int64_t(cam.width) * cam.height;
  std::vector<int64_t> pixels;
  std::mt19937 rng(5);
  for (int j = 0; j < 200; ++j) pixels.push_back(std::uniform_int_distribution<int64_t>(0, HW - 1)(rng));
  pixels.push_back(0);
  pixels.push_back(HW - 1);
  pixels.push_back(pixels[3]);  // a pixel twice
  BasicPixelWeights<T> w;
  ASSERT_TRUE(r.PixelWeights(cam, scene, pixels, &w).ok()) << what;
  ASSERT_EQ(w.begin.size(), pixels.size() + 1);
  ASSERT_EQ(w.transmittance.size(), pixels.size());
  size_t contributors = 0;
  for (size_t j = 0; j < pixels.size(); ++j) {
    double alpha = 0;
    for (uint32_t i = w.begin[j]; i < w.begin[j + 1]; ++i) alpha += double(w.weight[i]);
    EXPECT_NEAR(alpha, double(img.alpha[size_t(pixels[j])]), tol) << what << " pixel " << pixels[j];
    EXPECT_NEAR(1 - double(w.transmittance[j]), double(img.alpha[size_t(pixels[j])]), tol) << what;
    for (int d = 0; d < D; ++d) {
      double f = 0;
      for (uint32_t i = w.begin[j]; i < w.begin[j + 1]; ++i)
        f += double(w.weight[i]) * double(scene.features[size_t(w.gaussian[i]) * D + d]);
      EXPECT_NEAR(f, double(img.features[size_t(d) * HW + size_t(pixels[j])]), tol)
          << what << " channel " << d;
    }
    contributors += w.begin[j + 1] - w.begin[j];
  }
  EXPECT_GT(contributors, pixels.size()) << what << ": the scene must cover the pixels";

  // Backward of a gradient on those pixels only = the weights' transpose (distinct pixels).
  BasicRenderImages<T> grad;
  grad.width = cam.width;
  grad.height = cam.height;
  grad.feature_dim = D;
  grad.features.assign(size_t(D) * HW, T(0));
  std::vector<double> expect(scene.size() * size_t(D), 0.0);
  std::vector<uint8_t> used(size_t(HW), 0);
  for (size_t j = 0; j < pixels.size(); ++j) {
    if (used[size_t(pixels[j])]) continue;
    used[size_t(pixels[j])] = 1;
    for (int d = 0; d < D; ++d) {
      const double g = std::sin(1.0 + double(j) + 0.37 * d);
      grad.features[size_t(d) * HW + size_t(pixels[j])] = T(g);
      for (uint32_t i = w.begin[j]; i < w.begin[j + 1]; ++i)
        expect[size_t(w.gaussian[i]) * D + d] += double(w.weight[i]) * g;
    }
  }
  ASSERT_TRUE(r.Forward(cam, scene, ro, &img).ok()) << what;
  BasicGaussianGradients<T> out;
  ASSERT_TRUE(r.Backward(cam, scene, grad, &out).ok()) << what;
  for (size_t k = 0; k < expect.size(); ++k)
    ASSERT_NEAR(double(out.params.features[k]), expect[k], tol * (1 + std::abs(expect[k])))
        << what << " " << k;
}

TEST(RasterPixelWeights, ReproduceForwardChannelsAndBackwardGradients) {
  SceneOptions so;
  so.feature_dim = 8;
  for (unsigned seed : {1u, 2u}) {
    const auto scene = RandomScene(300, seed, so);
    const RasterCamera cam = MakeTestCamera(53, 41, 0.1f * seed);
    CheckWeights(scene, cam, "scalar", 1e-10, "double seed " + std::to_string(seed));
    for (const char* isa : {"scalar", "avx2", "avx512"})
      CheckWeights(ToFloat(scene), cam, isa, 2e-5, std::string(isa) + " seed " + std::to_string(seed));
  }
  // Opaque and large: pixels that terminate early, footprints over many tiles.
  so.opacity_lo = 0.9;
  so.opacity_hi = 0.99;
  so.log_scale_lo = -1.8;
  so.log_scale_hi = -1.2;
  const auto dense = RandomScene(400, 7, so);
  CheckWeights(dense, MakeTestCamera(70, 50), "scalar", 1e-10, "dense double");
  CheckWeights(ToFloat(dense), MakeTestCamera(70, 50), "auto", 2e-5, "dense float");
}

TEST(RasterPixelWeights, RefusesPixelsOutsideTheImageAndIsThreadIndependent) {
  SceneOptions so;
  so.feature_dim = 4;
  const Gaussians scene = ToFloat(RandomScene(200, 3, so));
  const RasterCamera cam = MakeTestCamera(40, 30);
  Rasterizer r;
  PixelWeights w;
  EXPECT_FALSE(r.PixelWeights(cam, scene, {int64_t(40 * 30)}, &w).ok());
  EXPECT_FALSE(r.PixelWeights(cam, scene, {-1}, &w).ok());
  EXPECT_FALSE(r.PixelWeights(cam, scene, {0}, nullptr).ok());
  ASSERT_TRUE(r.PixelWeights(cam, scene, {}, &w).ok());
  EXPECT_EQ(w.begin.size(), 1u);
  std::vector<int64_t> pixels;
  for (int64_t p = 0; p < 40 * 30; p += 7) pixels.push_back(p);
  RasterizerOptions one;
  one.num_threads = 1;
  RasterizerOptions two;
  two.num_threads = 2;
  Rasterizer r1(one), r2(two);
  PixelWeights w1, w2;
  ASSERT_TRUE(r1.PixelWeights(cam, scene, pixels, &w1).ok());
  ASSERT_TRUE(r2.PixelWeights(cam, scene, pixels, &w2).ok());
  EXPECT_EQ(w1.begin, w2.begin);
  EXPECT_EQ(w1.gaussian, w2.gaussian);
  EXPECT_EQ(w1.weight, w2.weight);
  // The last Forward's state is gone: a Backward now needs a new Forward.
  GaussianGradients g;
  RenderImages grad;
  EXPECT_FALSE(r1.Backward(cam, scene, grad, &g).ok());
}

}  // namespace
}  // namespace pugs::raster::testing
