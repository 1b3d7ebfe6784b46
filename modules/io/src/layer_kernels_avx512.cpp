// AVX-512 panel kernel (compiled with -mavx512f and friends, chosen at run time): blocks of 12
// rows x 32 columns, 24 accumulators, two panel vectors and one broadcast in the 32 registers.
// No standard headers: see layer_kernels.h.
// GCC 12's AVX-512 headers trip -Wmaybe-uninitialized on their own `__Y = __Y` idiom.
#if !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include "layer_kernels.h"
#include "pugs/core/simd_math.h"

namespace pugs::io::internal {
namespace {

constexpr int kRows = 12;
constexpr int kWidth = kGemmPanelWidthAvx512;

template <int R>
void Block(const float* a, long lda, int k, const float* panel, const float* bias, float* c, long ldc,
           int cols) {
  __m512 lo[R], hi[R];
  const __m512 bias_lo = _mm512_loadu_ps(bias), bias_hi = _mm512_loadu_ps(bias + 16);
#pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    lo[r] = bias_lo;
    hi[r] = bias_hi;
  }
  for (int q = 0; q < k; ++q) {
    const __m512 w_lo = _mm512_loadu_ps(panel + q * kWidth), w_hi = _mm512_loadu_ps(panel + q * kWidth + 16);
#pragma GCC unroll 16
    for (int r = 0; r < R; ++r) {
      const __m512 x = _mm512_set1_ps(a[r * lda + q]);
      lo[r] = _mm512_fmadd_ps(x, w_lo, lo[r]);
      hi[r] = _mm512_fmadd_ps(x, w_hi, hi[r]);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    if (cols >= kWidth) {
      _mm512_storeu_ps(c + r * ldc, lo[r]);
      _mm512_storeu_ps(c + r * ldc + 16, hi[r]);
    } else {  // the last panel of a width that is no multiple of 32 (no masked store: that
              // would touch the bytes past the row, which sanitizers report)
      alignas(64) float row[kWidth];
      _mm512_store_ps(row, lo[r]);
      _mm512_store_ps(row + 16, hi[r]);
      for (int j = 0; j < cols; ++j) c[r * ldc + j] = row[j];
    }
  }
}

using BlockFn = void (*)(const float*, long, int, const float*, const float*, float*, long, int);
constexpr BlockFn kTails[kRows] = {nullptr,   &Block<1>, &Block<2>, &Block<3>, &Block<4>,  &Block<5>,
                                   &Block<6>, &Block<7>, &Block<8>, &Block<9>, &Block<10>, &Block<11>};

}  // namespace

void GemmPanelAvx512(const float* a, long lda, int rows, int k, const float* panel, const float* bias,
                     float* c, long ldc, int cols) {
  int r = 0;
  for (; r + kRows <= rows; r += kRows)
    Block<kRows>(a + r * lda, lda, k, panel, bias, c + r * ldc, ldc, cols);
  if (r < rows) kTails[rows - r](a + r * lda, lda, k, panel, bias, c + r * ldc, ldc, cols);
}

void SoftmaxRowsAvx512(const float* x, float* y, long rows, int n) {
  const int full = n & ~15;
  const __mmask16 tail = static_cast<__mmask16>((1u << (n - full)) - 1);
  for (long row = 0; row < rows; ++row, x += n, y += n) {
    // The tail through a buffer: no access past the row (which sanitizers would report).
    alignas(64) float last[16] = {};
    for (int j = full; j < n; ++j) last[j - full] = x[j];
    __m512 top = _mm512_set1_ps(-3.402823466e38f);
    for (int j = 0; j < full; j += 16) top = _mm512_max_ps(top, _mm512_loadu_ps(x + j));
    if (tail) top = _mm512_mask_max_ps(top, tail, top, _mm512_load_ps(last));
    const __m512 largest = _mm512_set1_ps(_mm512_reduce_max_ps(top));
    __m512 sum = _mm512_setzero_ps();
    for (int j = 0; j < full; j += 16) {
      const __m512 e = simd::ExpAccurate(_mm512_sub_ps(_mm512_loadu_ps(x + j), largest));
      _mm512_storeu_ps(y + j, e);
      sum = _mm512_add_ps(sum, e);
    }
    if (tail) {
      const __m512 e = simd::ExpAccurate(_mm512_sub_ps(_mm512_load_ps(last), largest));
      sum = _mm512_mask_add_ps(sum, tail, sum, e);
      _mm512_store_ps(last, e);
      for (int j = full; j < n; ++j) y[j] = last[j - full];
    }
    const float scale = 1.0f / _mm512_reduce_add_ps(sum);
    const __m512 scales = _mm512_set1_ps(scale);
    for (int j = 0; j < full; j += 16) _mm512_storeu_ps(y + j, _mm512_mul_ps(_mm512_loadu_ps(y + j), scales));
    for (int j = full; j < n; ++j) y[j] *= scale;
  }
}

void SigmoidAvx512(const float* x, float* y, long n) {
  const __m512 one = _mm512_set1_ps(1.0f), zero = _mm512_setzero_ps();
  const auto sigmoid = [&](__m512 v) {
    const __m512 e = simd::ExpAccurate(  // exp(-|x|) <= 1
        _mm512_castsi512_ps(
            _mm512_or_si512(_mm512_castps_si512(v), _mm512_set1_epi32(static_cast<int>(0x80000000u)))));
    const __m512 r = _mm512_div_ps(one, _mm512_add_ps(one, e));
    return _mm512_mask_mul_ps(r, _mm512_cmp_ps_mask(v, zero, _CMP_LT_OQ), e, r);
  };
  long j = 0;
  for (; j + 16 <= n; j += 16) _mm512_storeu_ps(y + j, sigmoid(_mm512_loadu_ps(x + j)));
  if (j < n) {  // the tail through a buffer (no bytes past the arrays)
    alignas(64) float last[16] = {};
    for (long i = j; i < n; ++i) last[i - j] = x[i];
    _mm512_store_ps(last, sigmoid(_mm512_load_ps(last)));
    for (long i = j; i < n; ++i) y[i] = last[i - j];
  }
}

}  // namespace pugs::io::internal
