// AVX-512 tile kernels (compiled with -mavx512f/dq/bw/vl, selected at run time). No Eigen, PCL
// or standard headers: see tile_kernel_args.h.
// GCC 12's AVX-512 headers trip -Wmaybe-uninitialized on their own `__Y = __Y` idiom.
#if !defined(__clang__)  // clang has no such warning (and warns about the unknown name)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include "pugs/core/simd_math.h"
#include "tile_kernel_args.h"

namespace pugs::raster::internal {
namespace avx512 {

struct Isa {
  static constexpr int kWidth = 16;
  using V = __m512;
  using M = __mmask16;
  static V Set1(float x) { return _mm512_set1_ps(x); }
  static V Load(const float* p) { return _mm512_loadu_ps(p); }
  static void Store(float* p, V v) { _mm512_storeu_ps(p, v); }
  static V Add(V a, V b) { return _mm512_add_ps(a, b); }
  static V Sub(V a, V b) { return _mm512_sub_ps(a, b); }
  static V Mul(V a, V b) { return _mm512_mul_ps(a, b); }
  static V Div(V a, V b) { return _mm512_div_ps(a, b); }
  static V Sqrt(V a) { return _mm512_sqrt_ps(a); }
  static V Fmadd(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
  static V Min(V a, V b) { return _mm512_min_ps(a, b); }
  static V Abs(V a) { return _mm512_abs_ps(a); }
  static M Lt(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ); }
  static M Ge(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_GE_OQ); }
  static M And(M a, M b) { return M(a & b); }
  static M AndNot(M a, M b) { return M(a & ~b); }
  static unsigned Bits(M m) { return unsigned(m); }
  static M FromBits(unsigned bits) { return M(bits); }
  static V Select(M m, V a, V b) { return _mm512_mask_blend_ps(m, b, a); }
  static void MaskStore(float* p, M m, V v) { _mm512_mask_storeu_ps(p, m, v); }
  static V Zero(M m, V a) { return _mm512_maskz_mov_ps(m, a); }
  static float Sum(V v) { return _mm512_reduce_add_ps(v); }
  // Fast 2^x for the blending kernels (x <= 0; the callers fold log2 e into the exponent):
  // a degree-5 polynomial for the fractional part (relative error < 3.3e-6, far below the
  // 1/255 alpha resolution). Clamped at -115 so that every result is a normal float: denormals
  // cost microcode assists.
  static V Exp2(V x) {
    const V t = _mm512_max_ps(x, _mm512_set1_ps(-115.f));
    const V n = _mm512_roundscale_ps(t, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    const V f = _mm512_sub_ps(t, n);
    V y = _mm512_set1_ps(1.3333558146e-3f);
    y = _mm512_fmadd_ps(y, f, _mm512_set1_ps(9.6181291076e-3f));
    y = _mm512_fmadd_ps(y, f, _mm512_set1_ps(5.5504108665e-2f));
    y = _mm512_fmadd_ps(y, f, _mm512_set1_ps(2.4022650696e-1f));
    y = _mm512_fmadd_ps(y, f, _mm512_set1_ps(6.9314718056e-1f));
    y = _mm512_fmadd_ps(y, f, _mm512_set1_ps(1.f));
    return _mm512_scalef_ps(y, n);
  }
  // Accurate exp (Cephes polynomial, ~1 ulp; pugs/core/simd_math.h) for the activations. Clamped at -80 so
  // that every result is a normal float: denormals cost microcode assists.
  static V ExpAccurate(V x) { return simd::ExpAccurate(x); }
  // exp over the whole float range: below -80 gives exp(-80), above 88 gives +inf.
  static V ExpFull(V x) {
    const V big = _mm512_set1_ps(88.f);
    const __mmask16 overflow = _mm512_cmp_ps_mask(x, big, _CMP_GT_OQ);
    const V r = ExpAccurate(_mm512_min_ps(x, big));
    return _mm512_mask_blend_ps(overflow, r, _mm512_set1_ps(__builtin_inff()));
  }
  // Natural log for x >= 1 (Cephes logf polynomial, ~1 ulp).
  static V Log(V x) {
    V m = _mm512_getmant_ps(x, _MM_MANT_NORM_p5_1, _MM_MANT_SIGN_zero);  // [0.5, 1)
    V e = _mm512_add_ps(_mm512_getexp_ps(x), _mm512_set1_ps(1.f));
    const __mmask16 small = _mm512_cmp_ps_mask(m, _mm512_set1_ps(0.707106781186547524f), _CMP_LT_OQ);
    e = _mm512_mask_sub_ps(e, small, e, _mm512_set1_ps(1.f));
    m = _mm512_mask_add_ps(m, small, m, m);
    m = _mm512_sub_ps(m, _mm512_set1_ps(1.f));
    return LogTail(m, e, x);
  }
  static V LogTail(V m, V e, V x) {
    const V z = Mul(m, m);
    V y = Set1(7.0376836292e-2f);
    y = Fmadd(y, m, Set1(-1.1514610310e-1f));
    y = Fmadd(y, m, Set1(1.1676998740e-1f));
    y = Fmadd(y, m, Set1(-1.2420140846e-1f));
    y = Fmadd(y, m, Set1(1.4249322787e-1f));
    y = Fmadd(y, m, Set1(-1.6668057665e-1f));
    y = Fmadd(y, m, Set1(2.0000714765e-1f));
    y = Fmadd(y, m, Set1(-2.4999993993e-1f));
    y = Fmadd(y, m, Set1(3.3333331174e-1f));
    y = Mul(Mul(y, m), z);
    y = Fmadd(e, Set1(-2.12194440e-4f), y);
    y = Fmadd(z, Set1(-0.5f), y);
    V r = Add(m, y);
    r = Fmadd(e, Set1(0.693359375f), r);
    // log(+inf) = +inf
    return Select(Ge(x, Set1(__builtin_inff())), Set1(__builtin_inff()), r);
  }
};

#include "tile_kernels_simd.inc"

}  // namespace avx512

void ForwardTileAvx512(TileArgs<float>& args) { avx512::ForwardDispatch(args); }
void BackwardTileAvx512(TileArgs<float>& args) { avx512::BackwardDispatch(args); }
void ActivationsAvx512(const float* log_scales, const float* logits, int64_t n, float* scales, float* opacity,
                       float* log_255_opacity) {
  avx512::ActivationsImpl(log_scales, logits, n, scales, opacity, log_255_opacity);
}

void AdamAvx512(const AdamArgs& args) { avx512::AdamImpl(args); }

void BlurRowsHAvx512(const float* in, float* out, int W, int y0, int y1, const float* k, int K) {
  avx512::BlurRowsHImpl(in, out, W, y0, y1, k, K);
}
void BlurRowsVAvx512(const float* in, float* out, int W, int H, int y0, int y1, const float* k, int K) {
  avx512::BlurRowsVImpl(in, out, W, H, y0, y1, k, K);
}

}  // namespace pugs::raster::internal
