// Per-Gaussian projection (forward) and its exact reverse-mode derivative. Templated on the
// scalar so the same code runs in float (training) and double (finite-difference tests).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "pugs/raster/types.h"
#include "sh.h"
#include "tile_kernel_args.h"

namespace pugs::raster::internal {

/// Channel layout of one render: [rgb 3][depth 1][normal 3][plane distance 1][features D], each
/// block present or not. Offsets are -1 when absent.
struct ChannelLayout {
  int rgb = -1, depth = -1, normal = -1, plane = -1, features = -1;
  int feature_dim = 0;
  int count = 0;
};

inline ChannelLayout MakeChannelLayout(const RenderOptions& o, int feature_dim) {
  ChannelLayout l;
  l.feature_dim = feature_dim;
  if (o.rgb) {
    l.rgb = l.count;
    l.count += 3;
  }
  if (o.depth) {
    l.depth = l.count;
    l.count += 1;
  }
  // The unbiased plane depth is a per-pixel function of the blended normal and distance.
  if (o.normal || o.plane_depth) {
    l.normal = l.count;
    l.count += 3;
  }
  if (o.plane_distance || o.plane_depth) {
    l.plane = l.count;
    l.count += 1;
  }
  if (o.features && feature_dim > 0) {
    l.features = l.count;
    l.count += feature_dim;
  }
  return l;
}

/// Camera in the working precision with the derived quantities preprocessing needs.
template <typename T>
struct CameraT {
  int width, height;
  T fx, fy, cx, cy, R[9], t[3], near_plane, far_plane;
  T centre[3];           // camera centre in world coordinates, -R^T t
  T lim_x_lo, lim_x_hi;  // clamp range of x/z for the EWA Jacobian (3DGS uses 1.3 tan(fov/2))
  T lim_y_lo, lim_y_hi;
};

template <typename T>
CameraT<T> MakeCamera(const RasterCamera& c) {
  CameraT<T> k;
  k.width = c.width;
  k.height = c.height;
  k.fx = c.fx;
  k.fy = c.fy;
  k.cx = c.cx;
  k.cy = c.cy;
  for (int i = 0; i < 9; ++i) k.R[i] = c.R[i];
  for (int i = 0; i < 3; ++i) k.t[i] = c.t[i];
  k.near_plane = c.near_plane;
  k.far_plane = c.far_plane;
  for (int i = 0; i < 3; ++i)
    k.centre[i] = -(k.R[0 + i] * k.t[0] + k.R[3 + i] * k.t[1] + k.R[6 + i] * k.t[2]);
  // Same margin as 3DGS (1.3 x half the field of view), generalised to any principal point.
  const T W = c.width, H = c.height;
  k.lim_x_lo = (T(-0.15) * W - k.cx) / k.fx;
  k.lim_x_hi = (T(1.15) * W - k.cx) / k.fx;
  k.lim_y_lo = (T(-0.15) * H - k.cy) / k.fy;
  k.lim_y_hi = (T(1.15) * H - k.cy) / k.fy;
  return k;
}

template <typename T>
inline void QuatToRot(const T qn[4], T R[9]) {
  const T r = qn[0], x = qn[1], y = qn[2], z = qn[3];
  R[0] = 1 - 2 * (y * y + z * z);
  R[1] = 2 * (x * y - r * z);
  R[2] = 2 * (x * z + r * y);
  R[3] = 2 * (x * y + r * z);
  R[4] = 1 - 2 * (x * x + z * z);
  R[5] = 2 * (y * z - r * x);
  R[6] = 2 * (x * z - r * y);
  R[7] = 2 * (y * z + r * x);
  R[8] = 1 - 2 * (x * x + y * y);
}

/// Everything forward computes for one Gaussian that backward needs again (recomputed there).
template <typename T>
struct Projected {
  bool visible = false;
  T pc[3];         // camera-space mean
  T qn[4], qnorm;  // normalised quaternion and the norm of the raw one
  T Rq[9];         // rotation of the Gaussian (columns = axes)
  T s[3];          // scales
  T Sigma3[9];     // world covariance
  T Tm[6];         // J * R_cam (2x3)
  bool clamp_x, clamp_y;
  T txz, tyz;  // clamped x/z and y/z
  T a, b, c;   // 2D covariance incl. low-pass
  T conic[3];  // inverse: A, B, C (power = -0.5 (A dx^2 + C dy^2) - B dx dy)
  T mean[2];
  T opacity;
  T ext[2];  // half extents (pixels) of the region where opacity * G >= 1/255
  T tau;     // log(255 opacity)
  int radius;
  int rect[4];  // pixel range [x0, x1] x [y0, y1], inclusive
  int normal_axis;
  T normal_sign;
  T normal[3];        // camera-space, flipped towards the camera
  T plane;            // |n . pc|
  T dir[3], dir_len;  // unit view direction (world) and the distance
  T color_raw[3];
};

template <typename T>
inline bool AllFinite(const T* v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

/// Validity of the raw parameters of Gaussian i (NaN/Inf or zero quaternion -> skipped).
template <typename T>
bool GaussianIsValid(const BasicGaussians<T>& g, size_t i) {
  if (!AllFinite(&g.positions[3 * i], 3) || !AllFinite(&g.log_scales[3 * i], 3) ||
      !AllFinite(&g.rotations[4 * i], 4) || !std::isfinite(g.opacity_logits[i]) ||
      !AllFinite(&g.sh_dc[3 * i], 3))
    return false;
  if (g.sh_degree > 0 && !AllFinite(&g.sh_rest[kShRestSize * i], kShRestSize)) return false;
  if (g.feature_dim > 0 && !g.features.empty() &&
      !AllFinite(&g.features[size_t(g.feature_dim) * i], g.feature_dim))
    return false;
  const T* q = &g.rotations[4 * i];
  return q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] > T(1e-20);
}

/// Element-wise activations of all Gaussians, computed in one vectorised pass (float) before
/// the per-Gaussian projection: exp of the log-scales, sigmoid of the opacity logit and
/// log(255 opacity).
template <typename T>
struct Activations {
  const T* scales = nullptr;  // 3 per Gaussian
  const T* opacity = nullptr;
  const T* log_255_opacity = nullptr;
};

// GCC's straight-line (SLP) vectoriser turns ProjectGaussian's and BackwardGaussian's small 3x3 and 2x3
// products into stores of single floats followed by 8-byte loads that span two of those stores, which defeats
// store-to-load forwarding: measured, 40% of ProjectGaussian's time sat on one such load.
#if defined(__GNUC__) && !defined(__clang__)
#define PUGS_NO_SLP_VECTORIZE __attribute__((optimize("no-tree-slp-vectorize")))
#else
#define PUGS_NO_SLP_VECTORIZE
#endif

/// Forward projection of Gaussian i. Returns false (not visible) when culled. act may hold
/// precomputed activations (null pointers: computed here).
template <typename T>
PUGS_NO_SLP_VECTORIZE bool ProjectGaussian(const CameraT<T>& cam, const BasicGaussians<T>& g, size_t i,
                                           const ChannelLayout& layout, Projected<T>& p, T* geo, T* channels,
                                           const Activations<T>& act = {}) {
  p.visible = false;
  const T* x = &g.positions[3 * i];
  const T* R = cam.R;
  for (int r = 0; r < 3; ++r)
    p.pc[r] = R[3 * r] * x[0] + R[3 * r + 1] * x[1] + R[3 * r + 2] * x[2] + cam.t[r];
  const T z = p.pc[2];
  if (!(z >= cam.near_plane) || !(z <= cam.far_plane)) return false;

  const T* q = &g.rotations[4 * i];
  p.qnorm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int k = 0; k < 4; ++k) p.qn[k] = q[k] / p.qnorm;
  QuatToRot(p.qn, p.Rq);
  for (int k = 0; k < 3; ++k) p.s[k] = act.scales ? act.scales[3 * i + k] : std::exp(g.log_scales[3 * i + k]);
  // Sigma3 = M M^T, M = Rq diag(s).
  T M[9];
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) M[3 * r + k] = p.Rq[3 * r + k] * p.s[k];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      p.Sigma3[3 * r + c] = M[3 * r] * M[3 * c] + M[3 * r + 1] * M[3 * c + 1] + M[3 * r + 2] * M[3 * c + 2];

  // EWA: J of the perspective map at the (frustum-clamped) mean.
  const T xz = p.pc[0] / z, yz = p.pc[1] / z;
  p.txz = std::min(cam.lim_x_hi, std::max(cam.lim_x_lo, xz));
  p.tyz = std::min(cam.lim_y_hi, std::max(cam.lim_y_lo, yz));
  p.clamp_x = p.txz != xz;
  p.clamp_y = p.tyz != yz;
  const T J00 = cam.fx / z, J02 = -cam.fx * p.txz / z;
  const T J11 = cam.fy / z, J12 = -cam.fy * p.tyz / z;
  for (int k = 0; k < 3; ++k) {
    p.Tm[k] = J00 * R[k] + J02 * R[6 + k];
    p.Tm[3 + k] = J11 * R[3 + k] + J12 * R[6 + k];
  }
  T TS[6];  // Tm * Sigma3
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      TS[3 * r + c] =
          p.Tm[3 * r] * p.Sigma3[c] + p.Tm[3 * r + 1] * p.Sigma3[3 + c] + p.Tm[3 * r + 2] * p.Sigma3[6 + c];
  // The 0.3 px^2 low-pass of 3DGS keeps every splat at least about a pixel wide.
  p.a = TS[0] * p.Tm[0] + TS[1] * p.Tm[1] + TS[2] * p.Tm[2] + T(0.3);
  p.b = TS[0] * p.Tm[3] + TS[1] * p.Tm[4] + TS[2] * p.Tm[5];
  p.c = TS[3] * p.Tm[3] + TS[4] * p.Tm[4] + TS[5] * p.Tm[5] + T(0.3);
  const T det = p.a * p.c - p.b * p.b;
  if (!(det > 0) || !std::isfinite(det)) return false;
  p.conic[0] = p.c / det;
  p.conic[1] = -p.b / det;
  p.conic[2] = p.a / det;

  p.opacity = act.opacity ? act.opacity[i] : T(1) / (T(1) + std::exp(-g.opacity_logits[i]));
  // A pixel gets alpha >= 1/255 only where power <= log(255 opacity): an exact, opacity-aware
  // bound (tighter than 3 sigma for the usual low opacities), with a small safety margin.
  const T tau = act.log_255_opacity ? act.log_255_opacity[i] : std::log(T(255) * p.opacity);
  if (!(tau > 0)) return false;
  p.tau = tau;
  const T margin = T(1.0001);
  p.ext[0] = std::sqrt(2 * tau * p.a) * margin + T(1e-3);
  p.ext[1] = std::sqrt(2 * tau * p.c) * margin + T(1e-3);
  p.mean[0] = cam.fx * xz + cam.cx;
  p.mean[1] = cam.fy * yz + cam.cy;
  if (!std::isfinite(p.mean[0]) || !std::isfinite(p.mean[1]) || !std::isfinite(p.ext[0]) ||
      !std::isfinite(p.ext[1]))
    return false;
  // Pixel centres i + 0.5 inside [mean - ext, mean + ext]; done in double to avoid int overflow.
  const double lo_x = std::ceil(double(p.mean[0] - p.ext[0]) - 0.5);
  const double hi_x = std::floor(double(p.mean[0] + p.ext[0]) - 0.5);
  const double lo_y = std::ceil(double(p.mean[1] - p.ext[1]) - 0.5);
  const double hi_y = std::floor(double(p.mean[1] + p.ext[1]) - 0.5);
  if (hi_x < 0 || hi_y < 0 || lo_x > cam.width - 1 || lo_y > cam.height - 1 || lo_x > hi_x || lo_y > hi_y)
    return false;
  p.rect[0] = int(std::max(0.0, lo_x));
  p.rect[1] = int(std::min(double(cam.width - 1), hi_x));
  p.rect[2] = int(std::max(0.0, lo_y));
  p.rect[3] = int(std::min(double(cam.height - 1), hi_y));
  const T mid = T(0.5) * (p.a + p.c);
  const T lambda_max = mid + std::sqrt(std::max(T(0.1), mid * mid - det));
  p.radius = int(std::ceil(std::sqrt(2 * tau * lambda_max)));

  // View direction from the camera centre (3DGS convention for SH); degree 0 needs none.
  if (g.sh_degree > 0) {
    T d[3];
    for (int k = 0; k < 3; ++k) d[k] = x[k] - cam.centre[k];
    p.dir_len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int k = 0; k < 3; ++k) p.dir[k] = p.dir_len > 0 ? d[k] / p.dir_len : T(0);
  } else {
    p.dir_len = 0;
    p.dir[0] = p.dir[1] = p.dir[2] = 0;
  }

  geo[0] = p.mean[0];
  geo[1] = p.mean[1];
  geo[2] = T(-0.5) * p.conic[0];
  geo[3] = -p.conic[1];
  geo[4] = T(-0.5) * p.conic[2];
  geo[5] = T(kLog2e) * tau - T(7.99435343685885793758);  // log2(opacity) = log2(e) tau - log2(255)
  geo[6] = p.ext[1];
  geo[7] = p.ext[0];

  if (layout.rgb >= 0) {
    const T* rest = g.sh_degree > 0 ? &g.sh_rest[kShRestSize * i] : nullptr;
    T basis[16];
    ShBasis(g.sh_degree, p.dir[0], p.dir[1], p.dir[2], basis);
    const int nb = (g.sh_degree + 1) * (g.sh_degree + 1);
    for (int ch = 0; ch < 3; ++ch) {
      T v = basis[0] * g.sh_dc[3 * i + ch];
      for (int k = 1; k < nb; ++k) v += basis[k] * rest[ch * kShRestPerChannel + k - 1];
      p.color_raw[ch] = v + T(0.5);
      channels[layout.rgb + ch] = std::max(T(0), p.color_raw[ch]);
    }
  }
  if (layout.depth >= 0) channels[layout.depth] = z;
  if (layout.normal >= 0 || layout.plane >= 0) {
    // PGSR: the shortest axis is the normal; flip it to face the camera (at the origin).
    int k = 0;
    const T* ls = &g.log_scales[3 * i];
    if (ls[1] < ls[k]) k = 1;
    if (ls[2] < ls[k]) k = 2;
    p.normal_axis = k;
    T n[3];
    for (int r = 0; r < 3; ++r)
      n[r] = R[3 * r] * p.Rq[k] + R[3 * r + 1] * p.Rq[3 + k] + R[3 * r + 2] * p.Rq[6 + k];
    const T dot = n[0] * p.pc[0] + n[1] * p.pc[1] + n[2] * p.pc[2];
    p.normal_sign = dot > 0 ? T(-1) : T(1);
    for (int r = 0; r < 3; ++r) p.normal[r] = p.normal_sign * n[r];
    p.plane = -(p.normal[0] * p.pc[0] + p.normal[1] * p.pc[1] + p.normal[2] * p.pc[2]);
    if (layout.normal >= 0)
      for (int r = 0; r < 3; ++r) channels[layout.normal + r] = p.normal[r];
    if (layout.plane >= 0) channels[layout.plane] = p.plane;
  }
  if (layout.features >= 0) {
    const T* f = &g.features[size_t(layout.feature_dim) * i];
    for (int k = 0; k < layout.feature_dim; ++k) channels[layout.features + k] = f[k];
  }
  p.visible = true;
  return true;
}

/// Reverse mode of ProjectGaussian. g2d is a slot-gradient record (kSlotHeader + channels):
/// dL/d(mean x, mean y, geo[2], geo[3], geo[4], opacity), then |.| sums, then channels.
/// Writes the parameter gradients of Gaussian i into out (overwriting).
template <typename T>
PUGS_NO_SLP_VECTORIZE void BackwardGaussian(const CameraT<T>& cam, const BasicGaussians<T>& g, size_t i,
                                            const ChannelLayout& layout, const Projected<T>& p, const T* g2d,
                                            BasicGaussians<T>& out) {
  const T* R = cam.R;
  const T z = p.pc[2];
  T dpc[3] = {0, 0, 0};
  T dRq[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  T dpos_direct[3] = {0, 0, 0};

  // Opacity.
  out.opacity_logits[i] = g2d[5] * (1 - p.opacity);  // g2d[5] = dL/d(ln opacity)

  // Conic: geo[2..4] = (-A/2, -B, -C/2) with the symmetric inverse [[A, B], [B, C]].
  const T dA = T(-0.5) * g2d[2], dB = -g2d[3], dC = T(-0.5) * g2d[4];
  const T Q[4] = {p.conic[0], p.conic[1], p.conic[1], p.conic[2]};
  const T GQ[4] = {dA, T(0.5) * dB, T(0.5) * dB, dC};
  // dSigma2 = -Q GQ Q (full symmetric matrix gradient).
  T QG[4];
  QG[0] = Q[0] * GQ[0] + Q[1] * GQ[2];
  QG[1] = Q[0] * GQ[1] + Q[1] * GQ[3];
  QG[2] = Q[2] * GQ[0] + Q[3] * GQ[2];
  QG[3] = Q[2] * GQ[1] + Q[3] * GQ[3];
  T dS2[4];
  dS2[0] = -(QG[0] * Q[0] + QG[1] * Q[2]);
  dS2[1] = -(QG[0] * Q[1] + QG[1] * Q[3]);
  dS2[2] = -(QG[2] * Q[0] + QG[3] * Q[2]);
  dS2[3] = -(QG[2] * Q[1] + QG[3] * Q[3]);
  // Sigma2 = Tm Sigma3 Tm^T: dSigma3 = Tm^T dS2 Tm, dTm = 2 dS2 Tm Sigma3.
  T dS2T[6];  // dS2 * Tm (2x3)
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) dS2T[3 * r + c] = dS2[2 * r] * p.Tm[c] + dS2[2 * r + 1] * p.Tm[3 + c];
  T dSigma3[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dSigma3[3 * r + c] = p.Tm[r] * dS2T[c] + p.Tm[3 + r] * dS2T[3 + c];
  T dTm[6];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      dTm[3 * r + c] = 2 * (dS2T[3 * r] * p.Sigma3[c] + dS2T[3 * r + 1] * p.Sigma3[3 + c] +
                            dS2T[3 * r + 2] * p.Sigma3[6 + c]);
  // Tm = J R: dJ = dTm R^T; only J00, J02, J11, J12 are non-zero.
  const T dJ00 = dTm[0] * R[0] + dTm[1] * R[1] + dTm[2] * R[2];
  const T dJ02 = dTm[0] * R[6] + dTm[1] * R[7] + dTm[2] * R[8];
  const T dJ11 = dTm[3] * R[3] + dTm[4] * R[4] + dTm[5] * R[5];
  const T dJ12 = dTm[3] * R[6] + dTm[4] * R[7] + dTm[5] * R[8];
  // J00 = fx/z, J02 = -fx tx / z^2 with tx = txz z (txz = x/z or the clamp limit).
  const T tx = p.txz * z, ty = p.tyz * z;
  dpc[2] += -dJ00 * cam.fx / (z * z) - dJ11 * cam.fy / (z * z) + dJ02 * 2 * cam.fx * tx / (z * z * z) +
            dJ12 * 2 * cam.fy * ty / (z * z * z);
  const T dtx = -dJ02 * cam.fx / (z * z), dty = -dJ12 * cam.fy / (z * z);
  if (p.clamp_x)
    dpc[2] += dtx * p.txz;
  else
    dpc[0] += dtx;
  if (p.clamp_y)
    dpc[2] += dty * p.tyz;
  else
    dpc[1] += dty;

  // Projected mean.
  dpc[0] += g2d[0] * cam.fx / z;
  dpc[1] += g2d[1] * cam.fy / z;
  dpc[2] += -(g2d[0] * cam.fx * p.pc[0] + g2d[1] * cam.fy * p.pc[1]) / (z * z);

  const T* dch = g2d + kSlotHeader;
  if (layout.depth >= 0) dpc[2] += dch[layout.depth];
  if (layout.normal >= 0 || layout.plane >= 0) {
    T dn[3] = {0, 0, 0};
    if (layout.normal >= 0)
      for (int r = 0; r < 3; ++r) dn[r] = dch[layout.normal + r];
    if (layout.plane >= 0) {
      const T dd = dch[layout.plane];  // plane = -(n . pc)
      for (int r = 0; r < 3; ++r) {
        dn[r] -= dd * p.pc[r];
        dpc[r] -= dd * p.normal[r];
      }
    }
    // n = sign * R_cam * Rq[:, k]
    const int k = p.normal_axis;
    for (int r = 0; r < 3; ++r)
      dRq[3 * r + k] += p.normal_sign * (R[r] * dn[0] + R[3 + r] * dn[1] + R[6 + r] * dn[2]);
  }

  // Sigma3 = M M^T, M = Rq diag(s): dM = 2 dSigma3 M (dSigma3 symmetric up to rounding, so
  // symmetrise first).
  T dSym[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dSym[3 * r + c] = T(0.5) * (dSigma3[3 * r + c] + dSigma3[3 * c + r]);
  T M[9];
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) M[3 * r + k] = p.Rq[3 * r + k] * p.s[k];
  T ds[3] = {0, 0, 0};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) {
      const T dM = 2 * (dSym[3 * r] * M[k] + dSym[3 * r + 1] * M[3 + k] + dSym[3 * r + 2] * M[6 + k]);
      dRq[3 * r + k] += dM * p.s[k];
      ds[k] += dM * p.Rq[3 * r + k];
    }
  for (int k = 0; k < 3; ++k) out.log_scales[3 * i + k] = ds[k] * p.s[k];

  // Rotation matrix -> normalised quaternion -> raw quaternion.
  const T qr = p.qn[0], qx = p.qn[1], qy = p.qn[2], qz = p.qn[3];
  const T* G = dRq;
  T dqn[4];
  dqn[0] = 2 * (-qz * G[1] + qy * G[2] + qz * G[3] - qx * G[5] - qy * G[6] + qx * G[7]);
  dqn[1] = 2 * (qy * G[1] + qz * G[2] + qy * G[3] - 2 * qx * G[4] - qr * G[5] + qz * G[6] + qr * G[7] -
                2 * qx * G[8]);
  dqn[2] = 2 * (-2 * qy * G[0] + qx * G[1] + qr * G[2] + qx * G[3] + qz * G[5] - qr * G[6] + qz * G[7] -
                2 * qy * G[8]);
  dqn[3] = 2 * (-2 * qz * G[0] - qr * G[1] + qx * G[2] + qr * G[3] - 2 * qz * G[4] + qy * G[5] + qx * G[6] +
                qy * G[7]);
  const T proj = dqn[0] * qr + dqn[1] * qx + dqn[2] * qy + dqn[3] * qz;
  for (int k = 0; k < 4; ++k) out.rotations[4 * i + k] = (dqn[k] - p.qn[k] * proj) / p.qnorm;

  // Colour from SH.
  if (layout.rgb >= 0) {
    T gc[3];
    for (int ch = 0; ch < 3; ++ch) gc[ch] = p.color_raw[ch] > 0 ? dch[layout.rgb + ch] : T(0);
    const int nb = (g.sh_degree + 1) * (g.sh_degree + 1);
    T basis[16];
    ShBasis(g.sh_degree, p.dir[0], p.dir[1], p.dir[2], basis);
    for (int ch = 0; ch < 3; ++ch) out.sh_dc[3 * i + ch] = basis[0] * gc[ch];
    if (g.sh_degree > 0) {
      T* rest_grad = &out.sh_rest[kShRestSize * i];
      for (int ch = 0; ch < 3; ++ch)
        for (int k = 1; k < nb; ++k) rest_grad[ch * kShRestPerChannel + k - 1] = basis[k] * gc[ch];
      // Direction dependence: dL/ddir = sum_c gc sum_k coef dY_k/ddir.
      const T* rest = &g.sh_rest[kShRestSize * i];
      T w[16];
      for (int k = 0; k < nb; ++k) {
        w[k] = 0;
        for (int ch = 0; ch < 3; ++ch)
          w[k] += gc[ch] * (k == 0 ? g.sh_dc[3 * i + ch] : rest[ch * kShRestPerChannel + k - 1]);
      }
      T ddir[3];
      ShBasisVjp(g.sh_degree, p.dir[0], p.dir[1], p.dir[2], w, ddir);
      if (p.dir_len > 0) {
        const T dot = ddir[0] * p.dir[0] + ddir[1] * p.dir[1] + ddir[2] * p.dir[2];
        for (int k = 0; k < 3; ++k) dpos_direct[k] += (ddir[k] - p.dir[k] * dot) / p.dir_len;
      }
    }
  }
  if (layout.features >= 0) {
    T* fg = &out.features[size_t(layout.feature_dim) * i];
    for (int k = 0; k < layout.feature_dim; ++k) fg[k] = dch[layout.features + k];
  }
  // pc = R x + t.
  for (int k = 0; k < 3; ++k)
    out.positions[3 * i + k] = R[k] * dpc[0] + R[3 + k] * dpc[1] + R[6 + k] * dpc[2] + dpos_direct[k];
}

}  // namespace pugs::raster::internal

namespace pugs::raster::internal {

/// Whether the Gaussian with record geo (see kGeoStride) can give alpha >= 1/255 at some pixel
/// centre of the rectangle [x0, x1] x [y0, y1] (continuous coordinates of the first and last
/// pixel centres): the maximum of the concave exponent over the rectangle must reach
/// -log(255 opacity). Conservative by a small margin; used to drop bounding-box tiles the
/// ellipse misses.
template <typename T>
inline bool EllipseTouchesRect(const T* geo, T tau, T x0, T x1, T y0, T y1) {
  const T ax = x0 - geo[0], bx = x1 - geo[0], ay = y0 - geo[1], by = y1 - geo[1];
  if (ax <= 0 && bx >= 0 && ay <= 0 && by >= 0) return true;
  const T g2 = geo[2], g3 = geo[3], g4 = geo[4];  // g2, g4 < 0
  auto f = [&](T dx, T dy) { return g2 * dx * dx + g3 * dx * dy + g4 * dy * dy; };
  auto clamp = [](T v, T lo, T hi) { return v < lo ? lo : (v > hi ? hi : v); };
  T best = -std::numeric_limits<T>::infinity();
  for (T cx : {ax, bx}) {  // vertical edges: maximise over dy
    const T dy = clamp(-g3 * cx / (2 * g4), ay, by);
    best = std::max(best, f(cx, dy));
  }
  for (T cy : {ay, by}) {  // horizontal edges: maximise over dx
    const T dx = clamp(-g3 * cy / (2 * g2), ax, bx);
    best = std::max(best, f(dx, cy));
  }
  return best >= -tau * T(1.001) - T(1e-3);
}

}  // namespace pugs::raster::internal
