#include "reference_renderer.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "../src/sh.h"

namespace pugs::raster::testing {
namespace {

struct RefGaussian {
  double mean[2], conic[3], opacity, z;
  float zf;
  size_t index;
  double color[3], normal[3], plane;
  const double* feat;
};

}  // namespace

BasicRenderImages<double> ReferenceRender(const RasterCamera& cam, const BasicGaussians<double>& g,
                                          const RenderOptions& o, std::vector<uint8_t>* observed) {
  if (observed != nullptr) observed->assign(g.size(), 0);
  const int W = cam.width, H = cam.height;
  const size_t HW = size_t(W) * H;
  double R[9], t[3];
  for (int i = 0; i < 9; ++i) R[i] = cam.R[i];
  for (int i = 0; i < 3; ++i) t[i] = cam.t[i];
  double centre[3];
  for (int i = 0; i < 3; ++i) centre[i] = -(R[i] * t[0] + R[3 + i] * t[1] + R[6 + i] * t[2]);

  std::vector<RefGaussian> list;
  for (size_t i = 0; i < g.size(); ++i) {
    const double* p = &g.positions[3 * i];
    double pc[3];
    for (int r = 0; r < 3; ++r) pc[r] = R[3 * r] * p[0] + R[3 * r + 1] * p[1] + R[3 * r + 2] * p[2] + t[r];
    bool finite = std::isfinite(pc[0]) && std::isfinite(pc[1]) && std::isfinite(pc[2]);
    if (!finite || pc[2] < cam.near_plane || pc[2] > cam.far_plane) continue;
    const double* q = &g.rotations[4 * i];
    const double qn = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(qn > 1e-10)) continue;
    const double w = q[0] / qn, x = q[1] / qn, y = q[2] / qn, z = q[3] / qn;
    const double Rq[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
                          2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                          2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
    double s[3];
    for (int k = 0; k < 3; ++k) s[k] = std::exp(g.log_scales[3 * i + k]);
    // Camera-space covariance R Rq S^2 Rq^T R^T.
    double A[9];  // R * Rq
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        A[3 * r + c] = R[3 * r] * Rq[c] + R[3 * r + 1] * Rq[3 + c] + R[3 * r + 2] * Rq[6 + c];
    double Sc[9];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        double v = 0;
        for (int k = 0; k < 3; ++k) v += A[3 * r + k] * s[k] * s[k] * A[3 * c + k];
        Sc[3 * r + c] = v;
      }
    const double zz = pc[2];
    const double lxlo = (-0.15 * W - cam.cx) / cam.fx, lxhi = (1.15 * W - cam.cx) / cam.fx;
    const double lylo = (-0.15 * H - cam.cy) / cam.fy, lyhi = (1.15 * H - cam.cy) / cam.fy;
    const double tx = std::clamp(pc[0] / zz, lxlo, lxhi), ty = std::clamp(pc[1] / zz, lylo, lyhi);
    const double J[6] = {cam.fx / zz, 0, -cam.fx * tx / zz, 0, cam.fy / zz, -cam.fy * ty / zz};
    double S2[4];
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c) {
        double v = 0;
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) v += J[3 * r + a] * Sc[3 * a + b] * J[3 * c + b];
        S2[2 * r + c] = v;
      }
    S2[0] += 0.3;
    S2[3] += 0.3;
    const double det = S2[0] * S2[3] - S2[1] * S2[2];
    if (!(det > 0)) continue;
    RefGaussian rg;
    rg.conic[0] = S2[3] / det;
    rg.conic[1] = -S2[1] / det;
    rg.conic[2] = S2[0] / det;
    rg.mean[0] = cam.fx * pc[0] / zz + cam.cx;
    rg.mean[1] = cam.fy * pc[1] / zz + cam.cy;
    rg.opacity = 1 / (1 + std::exp(-g.opacity_logits[i]));
    rg.z = zz;
    rg.zf = float(zz);
    rg.index = i;
    double d[3], len = 0;
    for (int k = 0; k < 3; ++k) {
      d[k] = p[k] - centre[k];
      len += d[k] * d[k];
    }
    len = std::sqrt(len);
    double Y[16];
    internal::ShBasis(g.sh_degree, d[0] / len, d[1] / len, d[2] / len, Y);
    for (int c = 0; c < 3; ++c) {
      double v = Y[0] * g.sh_dc[3 * i + c];
      for (int k = 1; k < (g.sh_degree + 1) * (g.sh_degree + 1); ++k)
        v += Y[k] * g.sh_rest[45 * i + 15 * c + k - 1];
      rg.color[c] = std::max(0.0, v + 0.5);
    }
    int k = 0;
    for (int a = 1; a < 3; ++a)
      if (g.log_scales[3 * i + a] < g.log_scales[3 * i + k]) k = a;
    double n[3] = {A[k], A[3 + k], A[6 + k]};
    if (n[0] * pc[0] + n[1] * pc[1] + n[2] * pc[2] > 0)
      for (double& v : n) v = -v;
    for (int a = 0; a < 3; ++a) rg.normal[a] = n[a];
    rg.plane = std::abs(n[0] * pc[0] + n[1] * pc[1] + n[2] * pc[2]);
    rg.feat = g.feature_dim > 0 && !g.features.empty() ? &g.features[size_t(g.feature_dim) * i] : nullptr;
    list.push_back(rg);
  }
  std::stable_sort(list.begin(), list.end(), [](const RefGaussian& a, const RefGaussian& b) {
    return a.zf < b.zf || (a.zf == b.zf && a.index < b.index);
  });

  BasicRenderImages<double> out;
  out.width = W;
  out.height = H;
  const int D = o.features ? g.feature_dim : 0;
  out.feature_dim = D;
  if (o.rgb) out.rgb.assign(3 * HW, 0);
  if (o.alpha) out.alpha.assign(HW, 0);
  if (o.depth) out.depth.assign(HW, 0);
  if (o.normal) out.normal.assign(3 * HW, 0);
  if (o.plane_distance) out.plane_distance.assign(HW, 0);
  if (o.plane_depth) out.plane_depth.assign(HW, 0);
  if (o.median_depth) out.median_depth.assign(HW, 0);
  if (D > 0) out.features.assign(size_t(D) * HW, 0);
  std::vector<double> feat(static_cast<size_t>(D), 0.0);
  for (int py = 0; py < H; ++py)
    for (int px = 0; px < W; ++px) {
      const double X = px + 0.5, Y = py + 0.5;
      double T = 1, rgb[3] = {0, 0, 0}, depth = 0, normal[3] = {0, 0, 0}, plane = 0, median = 0;
      std::fill(feat.begin(), feat.end(), 0.0);
      for (const RefGaussian& rg : list) {
        const double dx = X - rg.mean[0], dy = Y - rg.mean[1];
        const double power = -0.5 * (rg.conic[0] * dx * dx + rg.conic[2] * dy * dy) - rg.conic[1] * dx * dy;
        const double alpha = std::min(0.99, rg.opacity * std::exp(power));
        if (alpha < 1.0 / 255.0) continue;
        const double next_T = T * (1 - alpha);
        if (next_T < 1e-4) break;
        if (observed != nullptr && T > 0.5) (*observed)[rg.index] = 1;
        if (T > 0.5 && next_T <= 0.5) median = rg.z;
        const double w = alpha * T;
        for (int c = 0; c < 3; ++c) rgb[c] += w * rg.color[c];
        depth += w * rg.z;
        for (int c = 0; c < 3; ++c) normal[c] += w * rg.normal[c];
        plane += w * rg.plane;
        for (int d = 0; d < D; ++d) feat[size_t(d)] += w * rg.feat[d];
        T = next_T;
      }
      const size_t p = size_t(py) * W + px;
      if (o.rgb)
        for (int c = 0; c < 3; ++c) out.rgb[c * HW + p] = rgb[c] + T * o.background[c];
      if (o.alpha) out.alpha[p] = 1 - T;
      if (o.depth) out.depth[p] = depth;
      if (o.median_depth) out.median_depth[p] = median;
      if (o.normal)
        for (int c = 0; c < 3; ++c) out.normal[c * HW + p] = normal[c];
      if (o.plane_distance) out.plane_distance[p] = plane;
      if (o.plane_depth) {
        const double rx = (X - cam.cx) / cam.fx, ry = (Y - cam.cy) / cam.fy;
        out.plane_depth[p] = plane / -(normal[0] * rx + normal[1] * ry + normal[2] + 1e-8);
      }
      for (int d = 0; d < D; ++d) out.features[size_t(d) * HW + p] = feat[size_t(d)];
    }
  return out;
}

template <typename A, typename B>
static void Convert(const A& src, B& dst) {
  dst.sh_degree = src.sh_degree;
  dst.feature_dim = src.feature_dim;
  auto cp = [](const auto& s, auto& d) { d.assign(s.begin(), s.end()); };
  cp(src.positions, dst.positions);
  cp(src.log_scales, dst.log_scales);
  cp(src.rotations, dst.rotations);
  cp(src.opacity_logits, dst.opacity_logits);
  cp(src.sh_dc, dst.sh_dc);
  cp(src.sh_rest, dst.sh_rest);
  cp(src.features, dst.features);
}

BasicGaussians<double> ToDouble(const Gaussians& g) {
  BasicGaussians<double> d;
  Convert(g, d);
  return d;
}

Gaussians ToFloat(const BasicGaussians<double>& g) {
  Gaussians f;
  Convert(g, f);
  return f;
}

}  // namespace pugs::raster::testing
