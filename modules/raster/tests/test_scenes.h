// Small scenes shared by the raster tests.
#pragma once

#include <cmath>
#include <random>

#include "pugs/raster/types.h"

namespace pugs::raster::testing {

/// Camera at (0, 0, -4) looking along +z (identity rotation), slightly rotated when tilt != 0.
inline RasterCamera MakeTestCamera(int width, int height, float tilt = 0.f) {
  RasterCamera c;
  c.width = width;
  c.height = height;
  c.fx = 1.1f * width;
  c.fy = 1.05f * width;
  c.cx = 0.52f * width;
  c.cy = 0.47f * height;
  const float ct = std::cos(tilt), st = std::sin(tilt);
  // Rotation about y by tilt.
  const float R[9] = {ct, 0, st, 0, 1, 0, -st, 0, ct};
  for (int i = 0; i < 9; ++i) c.R[i] = R[i];
  c.t[0] = 0;
  c.t[1] = 0;
  c.t[2] = 4;
  return c;
}

struct SceneOptions {
  int sh_degree = 0;
  int feature_dim = 0;
  double extent = 0.8;  // positions uniform in [-extent, extent]^3
  double log_scale_lo = -3.0, log_scale_hi = -1.6;
  double opacity_lo = 0.2, opacity_hi = 0.95;
  double sh_rest_scale = 0.1;
};

inline BasicGaussians<double> RandomScene(int n, unsigned seed, const SceneOptions& o = {}) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto uni = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  BasicGaussians<double> g;
  g.sh_degree = o.sh_degree;
  g.feature_dim = o.feature_dim;
  g.Resize(size_t(n));
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      g.positions[3 * i + k] = uni(-o.extent, o.extent);
      g.log_scales[3 * i + k] = uni(o.log_scale_lo, o.log_scale_hi);
      g.sh_dc[3 * i + k] = uni(-1.0, 1.0);
    }
    for (int k = 0; k < 4; ++k) g.rotations[4 * i + k] = uni(-1.0, 1.0);
    const double op = uni(o.opacity_lo, o.opacity_hi);
    g.opacity_logits[i] = std::log(op / (1 - op));
    for (int k = 0; k < 45; ++k) g.sh_rest[45 * i + k] = uni(-o.sh_rest_scale, o.sh_rest_scale);
    for (int k = 0; k < o.feature_dim; ++k) g.features[size_t(o.feature_dim) * i + k] = uni(-1, 1);
  }
  return g;
}

inline RenderOptions AllOutputs() {
  RenderOptions o;
  o.rgb = o.alpha = o.depth = o.normal = o.plane_distance = o.plane_depth = o.features = o.observed = true;
  o.background[0] = 0.2f;
  o.background[1] = 0.5f;
  o.background[2] = 1.0f;
  return o;
}

}  // namespace pugs::raster::testing
