// AVX2 + FMA panel kernel (compiled with -mavx2 -mfma, chosen at run time): blocks of 6 rows x
// 16 columns, 12 accumulators, two panel vectors and one broadcast in the 16 registers. No
// standard headers: see layer_kernels.h.
#include <immintrin.h>

#include "layer_kernels.h"

namespace pugs::io::internal {
namespace {

constexpr int kRows = 6;
constexpr int kWidth = kGemmPanelWidthAvx2;

template <int R>
void Block(const float* a, long lda, int k, const float* panel, const float* bias, float* c, long ldc,
           int cols) {
  __m256 lo[R], hi[R];
  const __m256 bias_lo = _mm256_loadu_ps(bias), bias_hi = _mm256_loadu_ps(bias + 8);
  _Pragma("GCC unroll 16") for (int r = 0; r < R; ++r) {
    lo[r] = bias_lo;
    hi[r] = bias_hi;
  }
  for (int q = 0; q < k; ++q) {
    const __m256 w_lo = _mm256_loadu_ps(panel + q * kWidth), w_hi = _mm256_loadu_ps(panel + q * kWidth + 8);
    _Pragma("GCC unroll 16") for (int r = 0; r < R; ++r) {
      const __m256 x = _mm256_broadcast_ss(a + r * lda + q);
      lo[r] = _mm256_fmadd_ps(x, w_lo, lo[r]);
      hi[r] = _mm256_fmadd_ps(x, w_hi, hi[r]);
    }
  }
  _Pragma("GCC unroll 16") for (int r = 0; r < R; ++r) {
    if (cols >= kWidth) {
      _mm256_storeu_ps(c + r * ldc, lo[r]);
      _mm256_storeu_ps(c + r * ldc + 8, hi[r]);
    } else {  // the last panel of a width that is no multiple of 16
      alignas(32) float row[kWidth];
      _mm256_store_ps(row, lo[r]);
      _mm256_store_ps(row + 8, hi[r]);
      for (int j = 0; j < cols; ++j) c[r * ldc + j] = row[j];
    }
  }
}

// exp(x) for x <= 0 as softmax needs it (and any x up to 88): n = round(x log2 e), r = x - n ln 2
// in two parts, e^r by Cephes' expf polynomial, times 2^n. Below -87.3 the result is e^-87.3
// (1e-38, nothing next to the row's largest term, which is 1); NaN stays NaN.
__m256 Exp(__m256 x) {
  x = _mm256_min_ps(_mm256_set1_ps(88.3762626647949f), _mm256_max_ps(_mm256_set1_ps(-87.3365447505531f), x));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), r);
  __m256 p = _mm256_set1_ps(1.9875691500e-4f);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.3981999507e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(8.3334519073e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(4.1665795894e-2f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.6666665459e-1f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(5.0000001201e-1f));
  p = _mm256_fmadd_ps(p, _mm256_mul_ps(r, r), _mm256_add_ps(r, _mm256_set1_ps(1.0f)));
  // 2^n through the exponent bits (n >= -126 after the clamp: a normal number); NaN: n's
  // conversion gives garbage, but p is NaN already.
  const __m256i bits = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(bits));
}

float HorizontalMax(__m256 v) {
  __m128 m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  m = _mm_max_ps(m, _mm_movehl_ps(m, m));
  m = _mm_max_ss(m, _mm_movehdup_ps(m));
  return _mm_cvtss_f32(m);
}

float HorizontalSum(__m256 v) {
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_add_ps(s, _mm_movehl_ps(s, s));
  s = _mm_add_ss(s, _mm_movehdup_ps(s));
  return _mm_cvtss_f32(s);
}

using BlockFn = void (*)(const float*, long, int, const float*, const float*, float*, long, int);
constexpr BlockFn kTails[kRows] = {nullptr, &Block<1>, &Block<2>, &Block<3>, &Block<4>, &Block<5>};

}  // namespace

void GemmPanelAvx2(const float* a, long lda, int rows, int k, const float* panel, const float* bias, float* c,
                   long ldc, int cols) {
  int r = 0;
  for (; r + kRows <= rows; r += kRows)
    Block<kRows>(a + r * lda, lda, k, panel, bias, c + r * ldc, ldc, cols);
  if (r < rows) kTails[rows - r](a + r * lda, lda, k, panel, bias, c + r * ldc, ldc, cols);
}

void SoftmaxRowsAvx2(const float* x, float* y, long rows, int n) {
  const int full = n & ~7;
  for (long row = 0; row < rows; ++row, x += n, y += n) {
    __m256 top = _mm256_set1_ps(-3.402823466e38f);
    for (int j = 0; j < full; j += 8) top = _mm256_max_ps(top, _mm256_loadu_ps(x + j));
    float largest = HorizontalMax(top);
    for (int j = full; j < n; ++j) largest = x[j] > largest ? x[j] : largest;
    const __m256 shift = _mm256_set1_ps(largest);
    __m256 sum = _mm256_setzero_ps();
    for (int j = 0; j < full; j += 8) {
      const __m256 e = Exp(_mm256_sub_ps(_mm256_loadu_ps(x + j), shift));
      _mm256_storeu_ps(y + j, e);
      sum = _mm256_add_ps(sum, e);
    }
    if (full < n) {  // the tail through a buffer (no bytes past the row)
      alignas(32) float last[8] = {};
      for (int j = full; j < n; ++j) last[j - full] = x[j];
      const __m256 e = Exp(_mm256_sub_ps(_mm256_load_ps(last), shift));
      _mm256_store_ps(last, e);
      for (int j = full; j < n; ++j) y[j] = last[j - full];
      sum = _mm256_add_ps(
          sum,
          _mm256_and_ps(e, _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                               _mm256_set1_epi32(n - full), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)))));
    }
    const float total = HorizontalSum(sum);
    const __m256 scale = _mm256_set1_ps(1.0f / total);
    for (int j = 0; j < full; j += 8) _mm256_storeu_ps(y + j, _mm256_mul_ps(_mm256_loadu_ps(y + j), scale));
    for (int j = full; j < n; ++j) y[j] *= 1.0f / total;
  }
}

}  // namespace pugs::io::internal
