// AVX2 + FMA panel kernel (compiled with -mavx2 -mfma, chosen at run time): blocks of 6 rows x
// 16 columns, 12 accumulators, two panel vectors and one broadcast in the 16 registers. No
// standard headers: see layer_kernels.h.
#include <immintrin.h>

#include "layer_kernels.h"
#include "pugs/core/simd_math.h"

namespace pugs::io::internal {
namespace {

constexpr int kRows = 6;
constexpr int kWidth = kGemmPanelWidthAvx2;

template <int R>
void Block(const float* a, long lda, int k, const float* panel, const float* bias, float* c, long ldc,
           int cols) {
  __m256 lo[R], hi[R];
  const __m256 bias_lo = _mm256_loadu_ps(bias), bias_hi = _mm256_loadu_ps(bias + 8);
#pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    lo[r] = bias_lo;
    hi[r] = bias_hi;
  }
  for (int q = 0; q < k; ++q) {
    const __m256 w_lo = _mm256_loadu_ps(panel + q * kWidth), w_hi = _mm256_loadu_ps(panel + q * kWidth + 8);
#pragma GCC unroll 16
    for (int r = 0; r < R; ++r) {
      const __m256 x = _mm256_broadcast_ss(a + r * lda + q);
      lo[r] = _mm256_fmadd_ps(x, w_lo, lo[r]);
      hi[r] = _mm256_fmadd_ps(x, w_hi, hi[r]);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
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
    float largest = simd::HorizontalMax(top);
    for (int j = full; j < n; ++j) largest = x[j] > largest ? x[j] : largest;
    const __m256 shift = _mm256_set1_ps(largest);
    __m256 sum = _mm256_setzero_ps();
    for (int j = 0; j < full; j += 8) {
      const __m256 e = simd::ExpAccurate(_mm256_sub_ps(_mm256_loadu_ps(x + j), shift));
      _mm256_storeu_ps(y + j, e);
      sum = _mm256_add_ps(sum, e);
    }
    if (full < n) {  // the tail through a buffer (no bytes past the row)
      alignas(32) float last[8] = {};
      for (int j = full; j < n; ++j) last[j - full] = x[j];
      const __m256 e = simd::ExpAccurate(_mm256_sub_ps(_mm256_load_ps(last), shift));
      _mm256_store_ps(last, e);
      for (int j = full; j < n; ++j) y[j] = last[j - full];
      sum = _mm256_add_ps(
          sum,
          _mm256_and_ps(e, _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                               _mm256_set1_epi32(n - full), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)))));
    }
    const float scale = 1.0f / simd::HorizontalSum(sum);
    const __m256 scales = _mm256_set1_ps(scale);
    for (int j = 0; j < full; j += 8) _mm256_storeu_ps(y + j, _mm256_mul_ps(_mm256_loadu_ps(y + j), scales));
    for (int j = full; j < n; ++j) y[j] *= scale;
  }
}

void SigmoidAvx2(const float* x, float* y, long n) {
  const __m256 one = _mm256_set1_ps(1.0f), negative = _mm256_set1_ps(-0.0f), zero = _mm256_setzero_ps();
  const auto sigmoid = [&](__m256 v) {
    const __m256 e = simd::ExpAccurate(_mm256_or_ps(v, negative));  // exp(-|x|) <= 1
    const __m256 r = _mm256_div_ps(one, _mm256_add_ps(one, e));
    return _mm256_blendv_ps(r, _mm256_mul_ps(e, r), _mm256_cmp_ps(v, zero, _CMP_LT_OQ));
  };
  long j = 0;
  for (; j + 8 <= n; j += 8) _mm256_storeu_ps(y + j, sigmoid(_mm256_loadu_ps(x + j)));
  if (j < n) {  // the tail through a buffer (no bytes past the arrays)
    alignas(32) float last[8] = {};
    for (long i = j; i < n; ++i) last[i - j] = x[i];
    _mm256_store_ps(last, sigmoid(_mm256_load_ps(last)));
    for (long i = j; i < n; ++i) y[i] = last[i - j];
  }
}

}  // namespace pugs::io::internal
