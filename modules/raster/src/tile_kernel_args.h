// Arguments of the per-tile blending kernels. Plain data only: this header is included by the
// wide-SIMD translation units, which must not include Eigen, PCL or (to keep inline functions
// compiled with AVX-512 out of other TUs) the standard library.
#pragma once

#include <stdint.h>

namespace pugs::raster::internal {

constexpr int kTileSize = 16;
constexpr double kLog2e = 1.44269504088896340736;  // log2(e)
/// Per-Gaussian record read by the kernels: mean x, mean y, then the quadratic form of the
/// exponent, power = geo2 dx^2 + geo3 dx dy + geo4 dy^2 (dx = pixel centre - mean), log2 of the
/// opacity (so that the SIMD kernels evaluate alpha = 2^(log2(e) power + geo5) with no
/// multiplication after their exp2), half extent in y, half extent in x.
constexpr int kGeoStride = 8;
/// Per Gaussian-tile pair gradient record: dL/d(geo0..geo4), dL/d(ln opacity), sum |dL/dgeo0|,
/// sum |dL/dgeo1| over pixels, then dL/d(channel) for every channel.
constexpr int kSlotHeader = 8;
/// A pair is "observed" (PGSR's out_observe) when its Gaussian contributes (alpha >= 1/255) to
/// some pixel of the tile while the transmittance in front of it is above this value.
constexpr float kObservedTransmittance = 0.5f;
/// The median depth is the z of the Gaussian after which a pixel's transmittance is first at or
/// below this. The SIMD kernel finds it with the same per-lane "still above" bits as the
/// observed test, so the two thresholds must stay equal.
constexpr float kMedianTransmittance = 0.5f;
static_assert(kMedianTransmittance == kObservedTransmittance, "the median shares the observed bits");

template <typename T>
struct TileArgs {
  const T* geo;       // kGeoStride per rank
  const T* channels;  // num_channels per rank
  int num_channels;
  const uint32_t* ranks;  // the tile's Gaussians, front to back
  const uint32_t* slots;  // gradient slot of each pair
  int count;
  int x0, y0, w, h;  // pixel rectangle of the tile (w, h <= kTileSize)
  int image_width;
  int64_t plane_stride;  // W * H
  const T* background;   // num_channels values added with the final transmittance
  // Forward outputs (image-sized planes).
  T* out;  // num_channels planes
  T* final_T;
  uint32_t* last;  // 1 + index in the tile list of the last contributor
  uint8_t* observed;  // per slot, zeroed by the caller: set to 1 for observed pairs (see above); null = not tracked
  // Median depth: camera z per rank in, per pixel out (the z of the Gaussian after which the
  // transmittance is first <= kMedianTransmittance, else 0); both null = not tracked.
  const T* rank_depth;
  T* median;
  // Backward inputs / outputs.
  const T* grad_out;     // num_channels planes of dL/d(out)
  const T* grad_alpha;   // dL/d(accumulated alpha) plane, or null
  T* slot_grads;         // (kSlotHeader + num_channels) per slot
  bool abs_mean2d;       // also sum |dL/dmean2d| over pixels (slot entries 6, 7; else 0)
  T* scratch;            // >= (3 * num_channels + 16) * kTileSize * kTileSize
  uint64_t evaluations;  // out: Gaussian-pixel evaluations done
};

using TileKernel = void (*)(TileArgs<float>& args);

// What the CPU runs, for choosing among the kernels below (defined in rasterizer.cpp, a TU
// compiled for the baseline ISA, so no wide-SIMD copy of them exists).
bool CpuHasAvx2();    // AVX2 and FMA
bool CpuHasAvx512();  // that plus AVX-512 F, DQ, BW and VL

// SIMD kernels (defined in tile_kernels_avx2.cpp / tile_kernels_avx512.cpp).
void ForwardTileAvx2(TileArgs<float>& args);
void BackwardTileAvx2(TileArgs<float>& args);
void ForwardTileAvx512(TileArgs<float>& args);
void BackwardTileAvx512(TileArgs<float>& args);

// Activations of n Gaussians: scales = exp(log_scales) (3n), opacity = sigmoid(logits),
// log_255_opacity = log(255 opacity).
using ActivationKernel = void (*)(const float* log_scales, const float* logits, int64_t n, float* scales,
                                  float* opacity, float* log_255_opacity);
void ActivationsAvx2(const float* log_scales, const float* logits, int64_t n, float* scales, float* opacity,
                     float* log_255_opacity);
void ActivationsAvx512(const float* log_scales, const float* logits, int64_t n, float* scales, float* opacity,
                       float* log_255_opacity);

// One Adam step on params[0..n) (see adam.h): element-wise, every element through the same
// vector operations (a short tail goes through a padded vector), so results do not depend on
// how the array is split.
struct AdamArgs {
  const float* grads;
  float* params;
  float* m;
  float* v;
  int64_t n;
  float beta1, beta2, step_size, inv_sqrt_bias2, eps;
};
using AdamKernel = void (*)(const AdamArgs& args);
void AdamAvx2(const AdamArgs& args);
void AdamAvx512(const AdamArgs& args);

// Row ranges of the separable blur of the SSIM loss (see image_loss.cpp).
using BlurRowsH = void (*)(const float* in, float* out, int W, int y0, int y1, const float* k, int K);
using BlurRowsV = void (*)(const float* in, float* out, int W, int H, int y0, int y1, const float* k, int K);
void BlurRowsHAvx2(const float* in, float* out, int W, int y0, int y1, const float* k, int K);
void BlurRowsVAvx2(const float* in, float* out, int W, int H, int y0, int y1, const float* k, int K);
void BlurRowsHAvx512(const float* in, float* out, int W, int y0, int y1, const float* k, int K);
void BlurRowsVAvx512(const float* in, float* out, int W, int H, int y0, int y1, const float* k, int K);

}  // namespace pugs::raster::internal
