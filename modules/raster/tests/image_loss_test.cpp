#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "pugs/raster/adam.h"
#include "pugs/raster/image_loss.h"

namespace pugs::raster {
namespace {

TEST(RasterImageLoss, GradientMatchesFiniteDifferences) {
  const int C = 2, W = 14, H = 13;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> x(size_t(C * W * H)), y(x.size()), grad(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = u(rng);
    y[i] = u(rng);
  }
  BasicImageLoss<double> loss;
  const double l0 = loss.Compute(x.data(), y.data(), C, W, H, grad.data());
  EXPECT_GT(l0, 0);
  const double h = 1e-6;
  for (size_t i = 0; i < x.size(); ++i) {
    const double s = x[i];
    x[i] = s + h;
    const double lp = loss.Compute(x.data(), y.data(), C, W, H, nullptr);
    x[i] = s - h;
    const double lm = loss.Compute(x.data(), y.data(), C, W, H, nullptr);
    x[i] = s;
    const double fd = (lp - lm) / (2 * h);
    EXPECT_LT(std::abs(fd - grad[i]), 1e-3 * std::max(std::abs(fd), 1e-4)) << i;
  }
}

TEST(RasterImageLoss, FloatSimdPathMatchesDouble) {
  const int C = 3, W = 45, H = 23;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> x(size_t(C * W * H)), y(x.size()), gd(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = u(rng);
    y[i] = u(rng);
  }
  std::vector<float> xf(x.begin(), x.end()), yf(y.begin(), y.end()), gf(x.size());
  std::vector<double> xd(xf.begin(), xf.end()), yd(yf.begin(), yf.end());
  BasicImageLoss<double> ld;
  ImageLoss lf;
  const double a = ld.Compute(xd.data(), yd.data(), C, W, H, gd.data());
  const double b = lf.Compute(xf.data(), yf.data(), C, W, H, gf.data());
  EXPECT_NEAR(a, b, 1e-5);
  double scale = 0, err = 0;
  for (size_t i = 0; i < gd.size(); ++i) {
    scale = std::max(scale, std::abs(gd[i]));
    err = std::max(err, std::abs(gd[i] - double(gf[i])));
  }
  EXPECT_LT(err, 1e-4 * scale);
}

TEST(RasterImageLoss, IdenticalImagesHaveZeroLoss) {
  std::vector<float> x(3 * 20 * 20, 0.3f);
  for (size_t i = 0; i < x.size(); ++i) x[i] = float(i % 7) / 7.f;
  ImageLoss loss;
  EXPECT_NEAR(loss.Compute(x.data(), x.data(), 3, 20, 20, nullptr), 0.0, 1e-5);
  EXPECT_NEAR(loss.last_ssim(), 1.0, 1e-5);
}

TEST(RasterAdam, MatchesClosedForm) {
  AdamOptions o;
  o.eps = 1e-8;
  std::vector<float> p = {1.f, -2.f, 0.5f};
  const std::vector<float> g1 = {0.1f, -0.3f, 0.f}, g2 = {0.2f, 0.1f, 1.f};
  AdamMoments m;
  AdamStep(o, 0.01f, g1.data(), 3, p.data(), &m);
  // First step: m_hat = g, v_hat = g^2, so each moves by lr * sign(g).
  EXPECT_NEAR(p[0], 1.f - 0.01f, 1e-6);
  EXPECT_NEAR(p[1], -2.f + 0.01f, 1e-6);
  EXPECT_NEAR(p[2], 0.5f, 1e-6);
  AdamStep(o, 0.01f, g2.data(), 3, p.data(), &m);
  const double mm = 0.9 * (0.1 * 0.1) + 0.1 * 0.2, vv = 0.999 * (0.001 * 0.01) + 0.001 * 0.04;
  const double step = 0.01 * (mm / (1 - 0.81)) / (std::sqrt(vv / (1 - 0.998001)) + 1e-8);
  EXPECT_NEAR(p[0], 1.0 - 0.01 - step, 1e-5);
  EXPECT_EQ(m.step, 2);
}

}  // namespace
}  // namespace pugs::raster
