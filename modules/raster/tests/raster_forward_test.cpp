// Forward pass vs the double-precision reference renderer, on random and adversarial scenes,
// for every kernel ISA the CPU has and for the double path.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "pugs/raster/rasterizer.h"
#include "reference_renderer.h"
#include "test_scenes.h"

namespace pugs::raster::testing {
namespace {

template <typename A, typename B>
double MaxAbsDiff(const std::vector<A>& a, const std::vector<B>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    const double d = std::abs(double(a[i]) - double(b[i]));
    if (!(d <= m)) m = d;  // NaN propagates as a failure
  }
  return m;
}

template <typename T>
void ExpectMatchesReference(const BasicRenderImages<T>& got, const BasicRenderImages<double>& ref,
                            const std::string& what, double tol = 1e-4) {
  EXPECT_LT(MaxAbsDiff(got.rgb, ref.rgb), tol) << what << " rgb";
  EXPECT_LT(MaxAbsDiff(got.alpha, ref.alpha), tol) << what << " alpha";
  EXPECT_LT(MaxAbsDiff(got.depth, ref.depth), tol) << what << " depth";
  EXPECT_LT(MaxAbsDiff(got.normal, ref.normal), tol) << what << " normal";
  EXPECT_LT(MaxAbsDiff(got.plane_distance, ref.plane_distance), tol) << what << " plane";
  EXPECT_LT(MaxAbsDiff(got.features, ref.features), tol) << what << " features";
  EXPECT_LT(MaxAbsDiff(got.median_depth, ref.median_depth), tol) << what << " median depth";
}

std::vector<std::string> AvailableIsas() {
  std::vector<std::string> isas = {"scalar"};
  for (const char* isa : {"avx2", "avx512"}) {
    RasterizerOptions o;
    o.isa = isa;
    Rasterizer r(o);
    if (std::string(r.isa()) == isa) isas.push_back(isa);
  }
  return isas;
}

// Every output, the forward-only median depth included.
RenderOptions AllForwardOutputs() {
  RenderOptions o = AllOutputs();
  o.median_depth = true;
  return o;
}

void CheckScene(const RasterCamera& cam, const BasicGaussians<double>& scene, const RenderOptions& opts,
                const std::string& name) {
  const auto ref = ReferenceRender(cam, scene, opts);
  {
    BasicRasterizer<double> r;
    BasicRenderImages<double> img;
    ASSERT_TRUE(r.Forward(cam, scene, opts, &img).ok());
    ExpectMatchesReference(img, ref, name + " double", 1e-9);
  }
  const Gaussians fscene = ToFloat(scene);
  const auto fref = ReferenceRender(cam, ToDouble(fscene), opts);
  for (const std::string& isa : AvailableIsas()) {
    RasterizerOptions ro;
    ro.isa = isa;
    Rasterizer r(ro);
    RenderImages img;
    ASSERT_TRUE(r.Forward(cam, fscene, opts, &img).ok());
    ExpectMatchesReference(img, fref, name + " float " + isa);
  }
}

TEST(RasterForward, RandomScenesMatchReference) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    SceneOptions so;
    so.sh_degree = int(seed % 4);
    so.feature_dim = seed == 2 ? 5 : 0;
    const auto scene = RandomScene(150, seed, so);
    CheckScene(MakeTestCamera(37 + int(seed) * 5, 29 + int(seed) * 3, 0.1f * seed), scene,
               AllForwardOutputs(), "seed " + std::to_string(seed));
  }
}

TEST(RasterForward, RgbOnlyAndFeaturesOnly) {
  SceneOptions so;
  so.feature_dim = 32;
  const auto scene = RandomScene(80, 11, so);
  RenderOptions rgb;
  CheckScene(MakeTestCamera(48, 32), scene, rgb, "rgb only");
  RenderOptions feat;
  feat.rgb = false;
  feat.features = true;
  CheckScene(MakeTestCamera(48, 32), scene, feat, "features only");
  RenderOptions depth;
  depth.rgb = false;
  depth.depth = true;
  CheckScene(MakeTestCamera(48, 32), scene, depth, "depth only");
}

// Footprints of 9..64 tiles take the exact ellipse-tile test with cached masks.
TEST(RasterForward, LargeFootprintsMatchReference) {
  SceneOptions so;
  so.log_scale_lo = -1.6;
  so.log_scale_hi = -0.9;
  so.opacity_lo = 0.05;
  so.opacity_hi = 0.6;
  CheckScene(MakeTestCamera(120, 100, 0.2f), RandomScene(40, 12, so), AllForwardOutputs(), "large");
}

TEST(RasterForward, DenseOpaqueSceneTerminatesEarly) {
  SceneOptions so;
  so.opacity_lo = 0.9;
  so.opacity_hi = 0.99;
  so.log_scale_lo = -2.0;
  so.log_scale_hi = -1.0;
  CheckScene(MakeTestCamera(40, 40), RandomScene(300, 5, so), AllOutputs(), "dense");
}

BasicGaussians<double> OneGaussian(double x, double y, double z, double log_scale, double opacity = 0.7) {
  BasicGaussians<double> g;
  g.Resize(1);
  g.positions = {x, y, z};
  g.log_scales = {log_scale, log_scale - 0.3, log_scale + 0.2};
  g.rotations = {0.9, 0.1, -0.3, 0.2};
  g.opacity_logits = {std::log(opacity / (1 - opacity))};
  g.sh_dc = {0.5, -0.2, 1.0};
  return g;
}

void Append(BasicGaussians<double>& a, const BasicGaussians<double>& b) {
  auto cat = [](auto& x, const auto& y) { x.insert(x.end(), y.begin(), y.end()); };
  cat(a.positions, b.positions);
  cat(a.log_scales, b.log_scales);
  cat(a.rotations, b.rotations);
  cat(a.opacity_logits, b.opacity_logits);
  cat(a.sh_dc, b.sh_dc);
  cat(a.sh_rest, b.sh_rest);
  cat(a.features, b.features);
}

TEST(RasterForward, AdversarialScenesMatchReference) {
  const RasterCamera cam = MakeTestCamera(45, 35);
  // Camera centre at z = -4 in world coordinates; camera z = world z + 4.
  BasicGaussians<double> s;
  Append(s, OneGaussian(0.0, 0.0, -5.0, -1.0));          // behind the camera
  Append(s, OneGaussian(0.1, 0.0, -4.0 + 0.01, -3.0));   // exactly on the near plane
  Append(s, OneGaussian(0.0, 0.1, -4.0 + 0.009, -3.0));  // just in front of the near plane
  Append(s, OneGaussian(0.0, 0.0, 2.0, 3.0, 0.3));       // huge: covers everything
  Append(s, OneGaussian(0.2, -0.1, 0.0, -12.0));         // tiny: only the low-pass remains
  Append(s, OneGaussian(-0.3, 0.2, 0.5, -14.0, 0.003));  // transparent (below 1/255)
  Append(s, OneGaussian(-2.0, 0.0, 0.0, -1.5));          // centre far left, extent inside
  Append(s, OneGaussian(30.0, 0.0, 1.0, -1.0));          // far off-axis (Jacobian clamped)
  Append(s, OneGaussian(0.2, 0.3, 30.0, -1.0));          // far away
  {
    auto flat = OneGaussian(-0.2, -0.2, 0.3, -1.5);  // nearly degenerate disk
    flat.log_scales = {-1.5, -1.6, -20.0};
    Append(s, flat);
    auto needle = OneGaussian(0.3, -0.3, 0.2, -1.5);  // nearly degenerate needle
    needle.log_scales = {-1.0, -18.0, -19.0};
    Append(s, needle);
  }
  for (int k = 0; k < 4; ++k) {  // overlapping at exactly equal depth
    auto e = OneGaussian(0.05 * k, -0.02 * k, 0.25, -1.8, 0.6);
    e.sh_dc = {0.3 * k, 1.0 - 0.2 * k, -0.5};
    Append(s, e);
  }
  s.sh_rest.assign(45 * s.size(), 0.0);
  CheckScene(cam, s, AllForwardOutputs(), "adversarial");
  CheckScene(MakeTestCamera(45, 35, 0.7f), s, AllForwardOutputs(), "adversarial tilted");
}

TEST(RasterForward, ScreenRadiusAndStats) {
  const auto scene = RandomScene(100, 3);
  Rasterizer r;
  RenderImages img;
  ASSERT_TRUE(r.Forward(MakeTestCamera(64, 48), ToFloat(scene), RenderOptions{}, &img).ok());
  EXPECT_GT(r.stats().num_visible, 0u);
  EXPECT_GT(r.stats().num_pairs, 0u);
  EXPECT_GT(r.stats().num_forward_evaluations, 0u);
}

// PGSR's out_observe rule (densification records the max screen radius only of Gaussians
// that hit some pixel while the transmittance in front is > 0.5), from Backward's output.
template <typename T>
std::vector<uint8_t> Observed(BasicRasterizer<T>& r, const RasterCamera& cam, const BasicGaussians<T>& g,
                              std::vector<int>* radii = nullptr) {
  BasicRenderImages<T> img, no_grads;
  BasicGaussianGradients<T> grads;
  RenderOptions ro;
  ro.observed = true;
  EXPECT_TRUE(r.Forward(cam, g, ro, &img).ok());
  EXPECT_TRUE(r.Backward(cam, g, no_grads, &grads).ok());
  if (radii != nullptr) *radii = grads.radii;
  return grads.observed;
}

TEST(RasterForward, HiddenGaussianIsNotObserved) {
  const RasterCamera cam = MakeTestCamera(64, 48);
  // A large, opaque Gaussian in front of a small one at the same place (camera at z = -4).
  BasicGaussians<double> g;
  g.Resize(2);
  const double front_scale = std::log(0.3), back_scale = std::log(0.05);
  for (int k = 0; k < 3; ++k) {
    g.log_scales[k] = front_scale;
    g.log_scales[3 + k] = back_scale;
  }
  g.positions[5] = 0.5;  // back one 0.5 further away
  g.rotations[0] = g.rotations[4] = 1;
  auto logit = [](double o) { return std::log(o / (1 - o)); };
  g.opacity_logits[0] = logit(0.995);  // alpha 0.99 at the centre
  g.opacity_logits[1] = logit(0.9);
  auto check = [&](const BasicGaussians<double>& scene, std::vector<uint8_t> want, const std::string& what) {
    std::vector<uint8_t> ref;
    ReferenceRender(cam, scene, RenderOptions{}, &ref);
    EXPECT_EQ(ref, want) << what << " reference";
    std::vector<int> radii;
    BasicRasterizer<double> rd;
    EXPECT_EQ(Observed(rd, cam, scene, &radii), want) << what << " double";
    for (int r : radii) EXPECT_GT(r, 0) << what;  // both are visible and have a radius
    for (const std::string& isa : AvailableIsas()) {
      RasterizerOptions o;
      o.isa = isa;
      Rasterizer rf(o);
      EXPECT_EQ(Observed(rf, cam, ToFloat(scene)), want) << what << " " << isa;
    }
  };
  check(g, {1, 0}, "hidden");
  BasicGaussians<double> half = g;
  half.opacity_logits[0] = logit(0.4);  // transmittance 0.6 > 0.5 behind it
  check(half, {1, 1}, "semi-transparent front");
  BasicGaussians<double> behind = g;
  behind.positions[5] = -0.5;  // now the small one is in front
  check(behind, {1, 1}, "small one in front");
}

TEST(RasterForward, ObservedMatchesReference) {
  SceneOptions so;
  so.opacity_lo = 0.5;
  so.opacity_hi = 0.99;
  so.log_scale_lo = -2.5;
  so.log_scale_hi = -1.2;
  for (unsigned seed : {11u, 12u, 13u}) {
    const auto scene = RandomScene(300, seed, so);
    const RasterCamera cam = MakeTestCamera(61, 47, seed == 13u ? 0.4f : 0.f);
    std::vector<uint8_t> ref;
    ReferenceRender(cam, scene, RenderOptions{}, &ref);
    size_t seen = 0;
    for (uint8_t o : ref) seen += o;
    // The scene must have both kinds, or the test says nothing.
    EXPECT_GT(seen, 20u);
    EXPECT_LT(seen, scene.size() - 20u);
    BasicRasterizer<double> rd;
    EXPECT_EQ(Observed(rd, cam, scene), ref) << "double, seed " << seed;
    const Gaussians fscene = ToFloat(scene);
    std::vector<uint8_t> fref;
    ReferenceRender(cam, ToDouble(fscene), RenderOptions{}, &fref);
    for (const std::string& isa : AvailableIsas()) {
      for (int threads : {1, 2}) {
        RasterizerOptions o;
        o.isa = isa;
        o.num_threads = threads;
        Rasterizer rf(o);
        EXPECT_EQ(Observed(rf, cam, fscene), fref) << isa << ", seed " << seed << ", threads " << threads;
      }
    }
  }
}

// The median depth is the camera z of the Gaussian that takes the transmittance to 0.5 or
// below: the front one when it is opaque, the back one when the front lets 60 % through, none
// where the accumulated opacity stays below 0.5. Backward takes no gradient on it.
TEST(RasterForward, MedianDepthIsTheGaussianWhereTransmittanceHalves) {
  const RasterCamera cam = MakeTestCamera(64, 48);
  BasicGaussians<double> g;  // camera at z = -4: camera z = world z + 4
  g.Resize(2);
  for (int k = 0; k < 3; ++k) {
    g.log_scales[k] = std::log(0.3);
    g.log_scales[3 + k] = std::log(0.05);
  }
  g.positions[5] = 0.5;
  g.rotations[0] = g.rotations[4] = 1;
  auto logit = [](double o) { return std::log(o / (1 - o)); };
  g.opacity_logits[1] = logit(0.9);
  // The pixel holding both Gaussians' projection (the principal point).
  const size_t centre = size_t(cam.cy) * size_t(cam.width) + size_t(cam.cx);
  auto median_at_centre = [&](double front_opacity, const std::string& isa) {
    BasicGaussians<double> s = g;
    s.opacity_logits[0] = logit(front_opacity);
    RenderOptions ro;
    ro.rgb = false;  // no blended channel at all: the median alone
    ro.median_depth = true;
    RasterizerOptions o;
    o.isa = isa;
    Rasterizer r(o);
    RenderImages img;
    EXPECT_TRUE(r.Forward(cam, ToFloat(s), ro, &img).ok());
    EXPECT_EQ(img.median_depth.size(), size_t(cam.width) * size_t(cam.height));
    EXPECT_EQ(img.median_depth.front(), 0.f) << "corner: opacity stays below 0.5";
    RenderImages grads;
    grads.median_depth.assign(img.median_depth.size(), 1.f);
    GaussianGradients out;
    EXPECT_FALSE(r.Backward(cam, ToFloat(s), grads, &out).ok()) << "no gradient on the median depth";
    return img.median_depth[centre];
  };
  for (const std::string& isa : AvailableIsas()) {
    EXPECT_NEAR(median_at_centre(0.995, isa), 4.0, 1e-6) << isa;
    EXPECT_NEAR(median_at_centre(0.4, isa), 4.5, 1e-6) << isa;
    EXPECT_NEAR(median_at_centre(0.02, isa), 4.5, 1e-6) << isa;
  }
}

}  // namespace
}  // namespace pugs::raster::testing
