// Finite-difference checks of every loss term's gradient (double precision).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pugs/reconstruct/losses.h"

namespace pugs::reconstruct {
namespace {

constexpr int kW = 12, kH = 10;
constexpr size_t kPlane = size_t(kW) * kH;

struct GeometryInputs {
  std::vector<double> depth, normal, alpha;
  std::vector<float> weight;
  BackProjection rays{20, 22, 6.1, 4.9};
};

GeometryInputs RandomInputs(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  GeometryInputs in;
  // A slanted, bumpy surface 2-3 units away, so the depth normals vary.
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) in.depth.push_back(2.0 + 0.05 * x + 0.03 * y + 0.02 * u(rng));
  for (size_t i = 0; i < 3 * kPlane; ++i) in.normal.push_back(u(rng) - 0.5);
  for (size_t i = 0; i < kPlane; ++i) in.alpha.push_back(0.2 + 0.8 * u(rng));
  for (size_t i = 0; i < kPlane; ++i) in.weight.push_back(float(u(rng)));
  return in;
}

TEST(ReconstructLosses, DepthNormalsOfAPlaneFaceTheCamera) {
  // A fronto-parallel plane at z = 3: every interior normal is (0, 0, -1), the border is zero.
  std::vector<double> depth(kPlane, 3.0), normals(3 * kPlane);
  DepthNormals<double>(depth.data(), kW, kH, {20, 20, 6, 5}, normals.data());
  EXPECT_NEAR(normals[2 * kPlane + 5 * kW + 5], -1.0, 1e-12);
  EXPECT_NEAR(normals[5 * kW + 5], 0.0, 1e-12);
  EXPECT_EQ(normals[2 * kPlane + 0], 0.0);
}

TEST(ReconstructLosses, DepthNormalLossGradientMatchesFiniteDifferences) {
  GeometryInputs in = RandomInputs(1);
  std::vector<double> gd(kPlane), gn(3 * kPlane);
  const double loss = DepthNormalLoss<double>(in.depth.data(), in.normal.data(), in.alpha.data(), in.weight.data(),
                                              kW, kH, in.rays, gd.data(), gn.data());
  EXPECT_GT(loss, 0.0);
  auto eval = [&] {
    return DepthNormalLoss<double>(in.depth.data(), in.normal.data(), in.alpha.data(), in.weight.data(), kW, kH,
                                   in.rays, nullptr, nullptr);
  };
  const double h = 1e-7;
  int checked = 0;
  double max_abs_grad = 0;
  for (size_t i = 0; i < kPlane; ++i) {
    const double saved = in.depth[i];
    in.depth[i] = saved + h;
    const double up = eval();
    in.depth[i] = saved - h;
    const double down = eval();
    in.depth[i] = saved;
    const double fd = (up - down) / (2 * h);
    EXPECT_NEAR(gd[i], fd, 1e-6 + 1e-4 * std::abs(fd)) << "depth pixel " << i;
    max_abs_grad = std::max(max_abs_grad, std::abs(gd[i]));
    ++checked;
  }
  EXPECT_GT(max_abs_grad, 1e-4);  // the depth really drives the loss
  for (size_t i = 0; i < 3 * kPlane; i += 7) {
    const double saved = in.normal[i];
    in.normal[i] = saved + h;
    const double up = eval();
    in.normal[i] = saved - h;
    const double down = eval();
    in.normal[i] = saved;
    EXPECT_NEAR(gn[i], (up - down) / (2 * h), 1e-6) << "normal " << i;
  }
  EXPECT_EQ(checked, int(kPlane));
}

TEST(ReconstructLosses, ZeroOneLossGradientMatchesFiniteDifferences) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0.01, 0.99);
  std::vector<double> a(50), g(50);
  for (double& v : a) v = u(rng);
  a[0] = 1e-5;  // clamped: zero gradient
  const double loss = ZeroOneLoss<double>(a.data(), a.size(), 1e-3, g.data());
  EXPECT_LT(loss, 0.0);
  EXPECT_EQ(g[0], 0.0);
  const double h = 1e-7;
  for (size_t i = 1; i < a.size(); ++i) {
    const double s = a[i];
    a[i] = s + h;
    const double up = ZeroOneLoss<double>(a.data(), a.size(), 1e-3, nullptr);
    a[i] = s - h;
    const double down = ZeroOneLoss<double>(a.data(), a.size(), 1e-3, nullptr);
    a[i] = s;
    EXPECT_NEAR(g[i], (up - down) / (2 * h), 1e-6);
  }
}

TEST(ReconstructLosses, ZeroOneOpacityLossGradientMatchesFiniteDifferences) {
  std::vector<double> logits = {-3, -1, -0.2, 0.0, 0.5, 2, 4}, g(logits.size());
  ZeroOneOpacityLoss<double>(logits.data(), logits.size(), 1e-3, g.data());
  const double h = 1e-6;
  for (size_t i = 0; i < logits.size(); ++i) {
    const double s = logits[i];
    logits[i] = s + h;
    const double up = ZeroOneOpacityLoss<double>(logits.data(), logits.size(), 1e-3, nullptr);
    logits[i] = s - h;
    const double down = ZeroOneOpacityLoss<double>(logits.data(), logits.size(), 1e-3, nullptr);
    logits[i] = s;
    EXPECT_NEAR(g[i], (up - down) / (2 * h), 1e-7);
  }
  EXPECT_EQ(g[3], 0.0);  // o = 0.5 is the maximum of log o + log(1 - o)
}

TEST(ReconstructLosses, EdgeWeightIsLowOnEdgesAndOneOnFlatRegions) {
  // Left half black, right half white: a vertical edge at x = 10.
  const int w = 20, h = 16;
  std::vector<float> rgb(3 * w * h, 0.f);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < h; ++y)
      for (int x = 10; x < w; ++x) rgb[c * w * h + y * w + x] = 1.f;
  const std::vector<float> code = EdgeAwareWeight(rgb.data(), w, h);
  EXPECT_FLOAT_EQ(code[8 * w + 3], 1.f);    // flat, far from the edge
  EXPECT_FLOAT_EQ(code[8 * w + 10], 0.f);   // on the edge
  EXPECT_FLOAT_EQ(code[8 * w + 7], 0.f);    // within the 5x5 erosion of the edge
  EXPECT_FLOAT_EQ(code[8 * w + 15], 1.f);
  EXPECT_FLOAT_EQ(code[0], 0.f);            // padded border counts as an edge
  const std::vector<float> paper = EdgeAwareWeight(rgb.data(), w, h, 5, 5, EdgeWeightForm::kPaper);
  EXPECT_FLOAT_EQ(paper[8 * w + 10], 1.f);  // the opposite sense
  EXPECT_FLOAT_EQ(paper[8 * w + 3], 0.f);
}

}  // namespace
}  // namespace pugs::reconstruct
