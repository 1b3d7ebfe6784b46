// Every gradient of the double path vs central finite differences, the float (SIMD) gradients
// vs the double ones, and bitwise determinism across runs and thread counts.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "pugs/raster/rasterizer.h"
#include "reference_renderer.h"
#include "test_scenes.h"

namespace pugs::raster::testing {
namespace {

// Random linear loss on all images: L = sum_images sum_pixels W * image.
template <typename T>
struct LinearLoss {
  BasicRenderImages<T> weights;
  double Eval(const BasicRenderImages<T>& img) const {
    double l = 0;
    auto dot = [&](const std::vector<T>& w, const std::vector<T>& v) {
      for (size_t i = 0; i < std::min(w.size(), v.size()); ++i) l += double(w[i]) * double(v[i]);
    };
    dot(weights.rgb, img.rgb);
    dot(weights.alpha, img.alpha);
    dot(weights.depth, img.depth);
    dot(weights.normal, img.normal);
    dot(weights.plane_distance, img.plane_distance);
    dot(weights.plane_depth, img.plane_depth);
    dot(weights.features, img.features);
    return l;
  }
};

template <typename T>
LinearLoss<T> MakeLoss(const BasicRenderImages<T>& img, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  LinearLoss<T> loss;
  auto fill = [&](const std::vector<T>& like, std::vector<T>& w) {
    w.resize(like.size());
    for (auto& v : w) v = T(u(rng));
  };
  loss.weights.width = img.width;
  loss.weights.height = img.height;
  loss.weights.feature_dim = img.feature_dim;
  fill(img.rgb, loss.weights.rgb);
  fill(img.alpha, loss.weights.alpha);
  fill(img.depth, loss.weights.depth);
  fill(img.normal, loss.weights.normal);
  fill(img.plane_distance, loss.weights.plane_distance);
  fill(img.features, loss.weights.features);
  // The plane depth is ill-conditioned where almost nothing is rendered: weigh only pixels
  // with real coverage.
  fill(img.plane_depth, loss.weights.plane_depth);
  for (size_t p = 0; p < img.plane_depth.size(); ++p)
    if (img.alpha.empty() || img.alpha[p] < 0.5) loss.weights.plane_depth[p] = 0;
  return loss;
}

struct GradCheck {
  std::string name;
  std::vector<double>* param;
  const std::vector<double>* grad;
};

void CheckAgainstFiniteDifferences(const RasterCamera& cam, BasicGaussians<double> scene,
                                   const RenderOptions& opts, unsigned seed) {
  BasicRasterizer<double> r;
  BasicRenderImages<double> img;
  ASSERT_TRUE(r.Forward(cam, scene, opts, &img).ok());
  // Every Gaussian must be seen, or its gradients would be trivially zero.
  ASSERT_EQ(r.stats().num_visible, scene.size());
  const auto loss = MakeLoss(img, seed);
  BasicGaussianGradients<double> grads;
  ASSERT_TRUE(r.Backward(cam, scene, loss.weights, &grads).ok());

  auto eval = [&]() {
    BasicRenderImages<double> im;
    EXPECT_TRUE(r.Forward(cam, scene, opts, &im).ok());
    return loss.Eval(im);
  };
  std::vector<GradCheck> checks = {
      {"positions", &scene.positions, &grads.params.positions},
      {"log_scales", &scene.log_scales, &grads.params.log_scales},
      {"rotations", &scene.rotations, &grads.params.rotations},
      {"opacity_logits", &scene.opacity_logits, &grads.params.opacity_logits},
      {"sh_dc", &scene.sh_dc, &grads.params.sh_dc},
  };
  if (scene.sh_degree > 0) checks.push_back({"sh_rest", &scene.sh_rest, &grads.params.sh_rest});
  if (opts.features && scene.feature_dim > 0)
    checks.push_back({"features", &scene.features, &grads.params.features});

  const double h = 1e-6;
  int checked = 0, nonzero = 0;
  double worst = 0;
  for (const GradCheck& c : checks) {
    ASSERT_EQ(c.param->size(), c.grad->size()) << c.name;
    double scale = 0;
    for (double g : *c.grad) scale = std::max(scale, std::abs(g));
    for (size_t i = 0; i < c.param->size(); ++i) {
      // SH coefficients beyond the active degree are not used.
      if (c.name == "sh_rest" && int(i % 15) >= (scene.sh_degree + 1) * (scene.sh_degree + 1) - 1) continue;
      const double saved = (*c.param)[i];
      (*c.param)[i] = saved + h;
      const double lp = eval();
      (*c.param)[i] = saved - h;
      const double lm = eval();
      (*c.param)[i] = saved;
      const double fd = (lp - lm) / (2 * h);
      const double an = (*c.grad)[i];
      const double err = std::abs(fd - an) / std::max({std::abs(fd), std::abs(an), 1e-3 * scale, 1e-9});
      worst = std::max(worst, err);
      nonzero += std::abs(an) > 1e-6 * scale && scale > 0;
      EXPECT_LT(err, 1e-3) << c.name << "[" << i << "] analytic " << an << " fd " << fd;
      ++checked;
    }
  }
  EXPECT_GT(nonzero, checked / 2);
  std::printf("finite differences: %d parameters, %d non-zero, worst relative error %.2e\n", checked, nonzero,
              worst);
  for (size_t i = 0; i < scene.size(); ++i) {
    EXPECT_GE(grads.mean2d_abs[2 * i] + 1e-12, std::abs(grads.mean2d[2 * i]));
    EXPECT_GE(grads.mean2d_abs[2 * i + 1] + 1e-12, std::abs(grads.mean2d[2 * i + 1]));
  }
}

TEST(RasterGradient, AllParametersAllOutputsMatchFiniteDifferences) {
  SceneOptions so;
  so.sh_degree = 3;
  so.feature_dim = 4;
  so.extent = 0.5;
  so.log_scale_lo = -2.2;
  so.log_scale_hi = -1.4;
  CheckAgainstFiniteDifferences(MakeTestCamera(26, 21, 0.2f), RandomScene(7, 21, so), AllOutputs(), 99);
}

TEST(RasterGradient, RgbOnlyDegreeOneMatchesFiniteDifferences) {
  SceneOptions so;
  so.sh_degree = 1;
  so.extent = 0.5;
  so.log_scale_lo = -2.2;
  so.log_scale_hi = -1.4;
  CheckAgainstFiniteDifferences(MakeTestCamera(24, 24), RandomScene(6, 5, so), RenderOptions{}, 7);
}

TEST(RasterGradient, OpaqueSceneWithEarlyTerminationMatchesFiniteDifferences) {
  SceneOptions so;
  so.extent = 0.3;
  so.opacity_lo = 0.8;
  so.opacity_hi = 0.97;
  so.log_scale_lo = -1.9;
  so.log_scale_hi = -1.5;
  RenderOptions o = AllOutputs();
  o.features = false;
  CheckAgainstFiniteDifferences(MakeTestCamera(20, 18), RandomScene(8, 17, so), o, 3);
}

// Float gradients (SIMD kernels) against the double path.
TEST(RasterGradient, FloatKernelsMatchDoublePath) {
  SceneOptions so;
  so.sh_degree = 2;
  so.feature_dim = 6;
  const auto dscene = RandomScene(120, 8, so);
  const Gaussians fscene = ToFloat(dscene);
  const auto dscene_f = ToDouble(fscene);
  const RasterCamera cam = MakeTestCamera(50, 38, 0.3f);
  for (RenderOptions opts : {AllOutputs(), RenderOptions{}}) {
    BasicRasterizer<double> rd;
    BasicRenderImages<double> dimg;
    ASSERT_TRUE(rd.Forward(cam, dscene_f, opts, &dimg).ok());
    const auto loss = MakeLoss(dimg, 5);
    BasicGaussianGradients<double> dg;
    ASSERT_TRUE(rd.Backward(cam, dscene_f, loss.weights, &dg).ok());
    RenderImages fw;
    auto cp = [](const std::vector<double>& a, std::vector<float>& b) { b.assign(a.begin(), a.end()); };
    fw.width = cam.width;
    fw.height = cam.height;
    fw.feature_dim = loss.weights.feature_dim;
    cp(loss.weights.rgb, fw.rgb);
    cp(loss.weights.alpha, fw.alpha);
    cp(loss.weights.depth, fw.depth);
    cp(loss.weights.normal, fw.normal);
    cp(loss.weights.plane_distance, fw.plane_distance);
    cp(loss.weights.plane_depth, fw.plane_depth);
    cp(loss.weights.features, fw.features);
    for (const char* isa : {"scalar", "avx2", "avx512"}) {
      RasterizerOptions ro;
      ro.isa = isa;
      Rasterizer rf(ro);
      if (std::string(rf.isa()) != isa) continue;
      RenderImages fimg;
      ASSERT_TRUE(rf.Forward(cam, fscene, opts, &fimg).ok());
      GaussianGradients fg;
      ASSERT_TRUE(rf.Backward(cam, fscene, fw, &fg).ok());
      auto compare = [&](const std::vector<float>& f, const std::vector<double>& d, const char* what) {
        ASSERT_EQ(f.size(), d.size()) << what;
        double scale = 0, err = 0;
        for (size_t i = 0; i < d.size(); ++i) scale = std::max(scale, std::abs(d[i]));
        for (size_t i = 0; i < d.size(); ++i) err = std::max(err, std::abs(double(f[i]) - d[i]));
        EXPECT_LE(err, 2e-3 * scale + 1e-6) << isa << " " << what << " scale " << scale;
      };
      compare(fg.params.positions, dg.params.positions, "positions");
      compare(fg.params.log_scales, dg.params.log_scales, "log_scales");
      compare(fg.params.rotations, dg.params.rotations, "rotations");
      compare(fg.params.opacity_logits, dg.params.opacity_logits, "opacity");
      compare(fg.params.sh_dc, dg.params.sh_dc, "sh_dc");
      compare(fg.params.sh_rest, dg.params.sh_rest, "sh_rest");
      compare(fg.params.features, dg.params.features, "features");
      compare(fg.mean2d, dg.mean2d, "mean2d");
      compare(fg.mean2d_abs, dg.mean2d_abs, "mean2d_abs");
      EXPECT_EQ(fg.radii, dg.radii);
      EXPECT_EQ(fg.observed.size(), opts.observed ? fg.radii.size() : 0u);
    }
  }
}

// Bitwise equal parameter gradients, mean2d and radii (not the |mean2d| sums).
void ExpectSameGradients(const GaussianGradients& a, const GaussianGradients& b, const std::string& what) {
  EXPECT_EQ(a.params.positions, b.params.positions) << what;
  EXPECT_EQ(a.params.log_scales, b.params.log_scales) << what;
  EXPECT_EQ(a.params.rotations, b.params.rotations) << what;
  EXPECT_EQ(a.params.opacity_logits, b.params.opacity_logits) << what;
  EXPECT_EQ(a.params.sh_dc, b.params.sh_dc) << what;
  EXPECT_EQ(a.params.features, b.params.features) << what;
  EXPECT_EQ(a.mean2d, b.mean2d) << what;
  EXPECT_EQ(a.radii, b.radii) << what;
}

TEST(RasterGradient, IdenticalAcrossRunsAndThreadCounts) {
  SceneOptions so;
  so.feature_dim = 3;
  const Gaussians scene = ToFloat(RandomScene(400, 31, so));
  const RasterCamera cam = MakeTestCamera(70, 50);
  const RenderOptions opts = AllOutputs();
  RenderImages first_img;
  GaussianGradients first_grad;
  bool have_first = false;
  for (int threads : {1, 2, 3, 4, 1}) {
    RasterizerOptions ro;
    ro.num_threads = threads;
    Rasterizer r(ro);
    for (int run = 0; run < 2; ++run) {
      RenderImages img;
      ASSERT_TRUE(r.Forward(cam, scene, opts, &img).ok());
      RenderImages w = img;  // use the images themselves as gradients
      w.plane_depth.clear();
      GaussianGradients g;
      ASSERT_TRUE(r.Backward(cam, scene, w, &g).ok());
      if (!have_first) {
        first_img = img;
        first_grad = g;
        have_first = true;
        continue;
      }
      EXPECT_EQ(img.rgb, first_img.rgb) << threads;
      EXPECT_EQ(img.depth, first_img.depth) << threads;
      EXPECT_EQ(img.features, first_img.features) << threads;
      ExpectSameGradients(g, first_grad, std::to_string(threads) + " threads");
      EXPECT_EQ(g.mean2d_abs, first_grad.mean2d_abs) << threads;
      EXPECT_EQ(g.observed, first_grad.observed) << threads;
    }
  }
}

// RenderOptions::abs_mean2d = false skips only the |dL/dmean2d| sums: every other gradient is
// bitwise the same (the kernels share all other operations), for every ISA.
TEST(RasterGradient, AbsMean2dOffChangesNothingElse) {
  SceneOptions so;
  so.feature_dim = 3;
  const Gaussians scene = ToFloat(RandomScene(300, 41, so));
  const RasterCamera cam = MakeTestCamera(70, 50);
  for (const char* isa : {"scalar", "avx2", "avx512"}) {
    RasterizerOptions ro;
    ro.isa = isa;
    Rasterizer r(ro);
    if (std::string(r.isa()) != isa) continue;
    GaussianGradients with, without;
    for (bool abs : {true, false}) {
      RenderOptions opts = AllOutputs();
      opts.abs_mean2d = abs;
      RenderImages img;
      ASSERT_TRUE(r.Forward(cam, scene, opts, &img).ok());
      RenderImages w = img;
      w.plane_depth.clear();
      ASSERT_TRUE(r.Backward(cam, scene, w, abs ? &with : &without).ok());
    }
    EXPECT_EQ(with.mean2d_abs.size(), 2 * scene.size()) << isa;
    EXPECT_TRUE(without.mean2d_abs.empty()) << isa;
    double abs_sum = 0;
    for (float v : with.mean2d_abs) abs_sum += v;
    EXPECT_GT(abs_sum, 0) << isa;
    ExpectSameGradients(with, without, isa);
  }
}

}  // namespace
}  // namespace pugs::raster::testing
