// Scalar per-pixel blending kernels, templated on the precision. They define the semantics the
// SIMD kernels reproduce: front-to-back blending with alpha = min(0.99, o exp(power)), pairs
// with alpha < 1/255 skipped, a pixel stops before transmittance would drop below 1e-4.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>

#include "tile_kernel_args.h"

namespace pugs::raster::internal {

/// opacity exp(power) of the Gaussian of record g (see kGeoStride) at the pixel centre (X, Y).
template <typename T>
inline T PixelOpacityG(const T* g, T X, T Y) {
  const T dx = X - g[0], dy = Y - g[1];
  const T power = g[2] * dx * dx + g[3] * dx * dy + g[4] * dy * dy;
  return std::exp2(T(kLog2e) * power + g[5]);  // opacity exp(power)
}
/// Alpha of that Gaussian at (X, Y): the blending rule every forward path follows (a pair
/// below 1/255 is skipped by the caller).
template <typename T>
inline T PixelAlpha(const T* g, T X, T Y) {
  return std::min(T(0.99), PixelOpacityG(g, X, Y));
}

template <typename T>
void ForwardTileScalar(TileArgs<T>& a) {
  const int C = a.num_channels;
  T* acc = a.scratch;
  uint64_t evaluations = 0;
  for (int py = 0; py < a.h; ++py) {
    for (int px = 0; px < a.w; ++px) {
      const T X = T(a.x0 + px) + T(0.5), Y = T(a.y0 + py) + T(0.5);
      for (int c = 0; c < C; ++c) acc[c] = 0;
      T trans = 1, median = 0;
      uint32_t last = 0;
      for (int k = 0; k < a.count; ++k) {
        ++evaluations;
        const T alpha = PixelAlpha(a.geo + size_t(a.ranks[k]) * kGeoStride, X, Y);
        if (alpha < T(1) / T(255)) continue;
        const T test_T = trans * (1 - alpha);
        if (test_T < T(1e-4)) break;
        if (a.observed != nullptr && trans > T(kObservedTransmittance)) a.observed[a.slots[k]] = 1;
        if (a.median != nullptr && trans > T(kMedianTransmittance) && test_T <= T(kMedianTransmittance))
          median = a.rank_depth[a.ranks[k]];
        const T w = alpha * trans;
        const T* ch = a.channels + size_t(a.ranks[k]) * C;
        for (int c = 0; c < C; ++c) acc[c] += w * ch[c];
        trans = test_T;
        last = uint32_t(k + 1);
      }
      const int64_t pix = int64_t(a.y0 + py) * a.image_width + a.x0 + px;
      for (int c = 0; c < C; ++c) a.out[c * a.plane_stride + pix] = acc[c] + trans * a.background[c];
      a.final_T[pix] = trans;
      a.last[pix] = last;
      if (a.median != nullptr) a.median[pix] = median;
    }
  }
  a.evaluations = evaluations;
}

template <typename T>
void BackwardTileScalar(TileArgs<T>& a) {
  const int C = a.num_channels;
  const int stride = kSlotHeader + C;
  for (int k = 0; k < a.count; ++k) std::fill_n(a.slot_grads + size_t(a.slots[k]) * stride, stride, T(0));
  T* S = a.scratch;  // colour accumulated behind the current Gaussian
  T* dpix = a.scratch + C;
  uint64_t evaluations = 0;
  for (int py = 0; py < a.h; ++py) {
    for (int px = 0; px < a.w; ++px) {
      const int64_t pix = int64_t(a.y0 + py) * a.image_width + a.x0 + px;
      const T X = T(a.x0 + px) + T(0.5), Y = T(a.y0 + py) + T(0.5);
      const T final_T = a.final_T[pix];
      T trans = final_T;
      T extra = a.grad_alpha ? a.grad_alpha[pix] : T(0);
      for (int c = 0; c < C; ++c) {
        S[c] = 0;
        dpix[c] = a.grad_out[c * a.plane_stride + pix];
        extra -= a.background[c] * dpix[c];
      }
      for (int k = int(a.last[pix]) - 1; k >= 0; --k) {
        const T* g = a.geo + size_t(a.ranks[k]) * kGeoStride;
        const T dx = X - g[0], dy = Y - g[1];
        ++evaluations;
        const T oG = PixelOpacityG(g, X, Y);
        const T alpha = std::min(T(0.99), oG);
        if (alpha < T(1) / T(255)) continue;
        const T one_minus = 1 - alpha;
        trans = trans / one_minus;  // transmittance in front of this Gaussian
        const T w = alpha * trans;
        const T* ch = a.channels + size_t(a.ranks[k]) * C;
        T* slot = a.slot_grads + size_t(a.slots[k]) * stride;
        T dalpha = 0;
        for (int c = 0; c < C; ++c) {
          slot[kSlotHeader + c] += w * dpix[c];
          dalpha += (ch[c] - S[c]) * dpix[c];
          S[c] = alpha * ch[c] + one_minus * S[c];
        }
        dalpha = dalpha * trans + extra * final_T / one_minus;
        const T dOG = oG < T(0.99) ? dalpha : T(0);
        const T dpower = oG * dOG;  // = dL/d(ln opacity) too
        slot[5] += dpower;
        const T gx = -dpower * (2 * g[2] * dx + g[3] * dy);
        const T gy = -dpower * (g[3] * dx + 2 * g[4] * dy);
        slot[0] += gx;
        slot[1] += gy;
        slot[2] += dpower * dx * dx;
        slot[3] += dpower * dx * dy;
        slot[4] += dpower * dy * dy;
        slot[6] += std::abs(gx);
        slot[7] += std::abs(gy);
      }
    }
  }
  a.evaluations = evaluations;
}

}  // namespace pugs::raster::internal
