// AVX2 + FMA tile kernels (compiled with -mavx2 -mfma, selected at run time). No Eigen, PCL or
// standard headers: see tile_kernel_args.h.
#include <immintrin.h>

#include "pugs/core/simd_math.h"
#include "tile_kernel_args.h"

namespace pugs::raster::internal {
namespace avx2 {

struct Isa {
  static constexpr int kWidth = 8;
  using V = __m256;
  using M = __m256;  // all-ones lanes
  static V Set1(float x) { return _mm256_set1_ps(x); }
  static V Load(const float* p) { return _mm256_loadu_ps(p); }
  static void Store(float* p, V v) { _mm256_storeu_ps(p, v); }
  static V Add(V a, V b) { return _mm256_add_ps(a, b); }
  static V Sub(V a, V b) { return _mm256_sub_ps(a, b); }
  static V Mul(V a, V b) { return _mm256_mul_ps(a, b); }
  static V Div(V a, V b) { return _mm256_div_ps(a, b); }
  static V Sqrt(V a) { return _mm256_sqrt_ps(a); }
  static V Fmadd(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
  static V Min(V a, V b) { return _mm256_min_ps(a, b); }
  static V Abs(V a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.f), a); }
  static M Lt(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
  static M Ge(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_GE_OQ); }
  static M And(M a, M b) { return _mm256_and_ps(a, b); }
  static M AndNot(M a, M b) { return _mm256_andnot_ps(b, a); }
  static unsigned Bits(M m) { return unsigned(_mm256_movemask_ps(m)); }
  static M FromBits(unsigned bits) {
    const __m256i lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    const __m256i b = _mm256_and_si256(_mm256_set1_epi32(int(bits)), lane_bits);
    return _mm256_castsi256_ps(_mm256_cmpeq_epi32(b, lane_bits));
  }
  static V Select(M m, V a, V b) { return _mm256_blendv_ps(b, a, m); }
  // vmaskmovps stores are slow on AMD: blend with the old value instead.
  static void MaskStore(float* p, M m, V v) {
    _mm256_storeu_ps(p, _mm256_blendv_ps(_mm256_loadu_ps(p), v, m));
  }
  static V Zero(M m, V a) { return _mm256_and_ps(m, a); }
  static float Sum(V v) { return simd::HorizontalSum(v); }
  // Fast 2^x for the blending kernels (x <= 0; the callers fold log2 e into the exponent):
  // a degree-5 polynomial for the fractional part (relative error < 3.3e-6, far below the
  // 1/255 alpha resolution). Clamped at -115 so that every result is a normal float: denormals
  // cost microcode assists.
  static V Exp2(V x) {
    const V t = _mm256_max_ps(x, _mm256_set1_ps(-115.f));
    const V n = _mm256_round_ps(t, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    const V f = _mm256_sub_ps(t, n);
    V y = _mm256_set1_ps(1.3333558146e-3f);
    y = _mm256_fmadd_ps(y, f, _mm256_set1_ps(9.6181291076e-3f));
    y = _mm256_fmadd_ps(y, f, _mm256_set1_ps(5.5504108665e-2f));
    y = _mm256_fmadd_ps(y, f, _mm256_set1_ps(2.4022650696e-1f));
    y = _mm256_fmadd_ps(y, f, _mm256_set1_ps(6.9314718056e-1f));
    y = _mm256_fmadd_ps(y, f, _mm256_set1_ps(1.f));
    const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
    return _mm256_mul_ps(y, _mm256_castsi256_ps(e));
  }
  // Accurate exp (Cephes polynomial, ~1 ulp; pugs/core/simd_math.h) for the activations. Clamped at -80 so
  // that every result is a normal float: denormals cost microcode assists.
  static V ExpAccurate(V x) { return simd::ExpAccurate(x); }
  // exp over the whole float range: below -80 gives exp(-80), above 88 gives +inf.
  static V ExpFull(V x) {
    const V big = _mm256_set1_ps(88.f);
    const V overflow = _mm256_cmp_ps(x, big, _CMP_GT_OQ);
    const V r = ExpAccurate(_mm256_min_ps(x, big));
    return _mm256_blendv_ps(r, _mm256_set1_ps(__builtin_inff()), overflow);
  }
  // Natural log for x >= 1 (Cephes logf polynomial, ~1 ulp).
  static V Log(V x) {
    const __m256i bits = _mm256_castps_si256(x);
    V e = _mm256_cvtepi32_ps(_mm256_sub_epi32(_mm256_srli_epi32(bits, 23), _mm256_set1_epi32(126)));
    V m = _mm256_castsi256_ps(_mm256_or_si256(_mm256_and_si256(bits, _mm256_set1_epi32(0x807fffff)),
                                              _mm256_set1_epi32(0x3f000000)));  // [0.5, 1)
    const V small = _mm256_cmp_ps(m, _mm256_set1_ps(0.707106781186547524f), _CMP_LT_OQ);
    e = _mm256_sub_ps(e, _mm256_and_ps(small, _mm256_set1_ps(1.f)));
    m = _mm256_add_ps(m, _mm256_and_ps(small, m));
    m = _mm256_sub_ps(m, _mm256_set1_ps(1.f));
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

}  // namespace avx2

void ForwardTileAvx2(TileArgs<float>& args) { avx2::ForwardDispatch(args); }
void BackwardTileAvx2(TileArgs<float>& args) { avx2::BackwardDispatch(args); }
void ActivationsAvx2(const float* log_scales, const float* logits, int64_t n, float* scales, float* opacity,
                     float* log_255_opacity) {
  avx2::ActivationsImpl(log_scales, logits, n, scales, opacity, log_255_opacity);
}

void AdamAvx2(const AdamArgs& args) { avx2::AdamImpl(args); }

void BlurRowsHAvx2(const float* in, float* out, int W, int y0, int y1, const float* k, int K) {
  avx2::BlurRowsHImpl(in, out, W, y0, y1, k, K);
}
void BlurRowsVAvx2(const float* in, float* out, int W, int H, int y0, int y1, const float* k, int K) {
  avx2::BlurRowsVImpl(in, out, W, H, y0, y1, k, K);
}

}  // namespace pugs::raster::internal
