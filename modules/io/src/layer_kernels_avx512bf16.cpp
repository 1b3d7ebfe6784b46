// bfloat16 panel kernel (compiled with -mavx512bf16 on top of AVX-512, chosen at run time and only
// when asked for: SetOnnxMatmulPrecision("bf16")): blocks of 12 rows x 32 columns as the float
// kernel, but each step takes two k at once, one vdpbf16ps per accumulator (twice the float
// kernel's multiply-adds per instruction). No standard headers: see layer_kernels.h.
#if !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include "layer_kernels.h"

namespace pugs::io::internal {
namespace {

constexpr int kRows = 12;
constexpr int kWidth = kGemmPanelWidthAvx512;

template <int R>
void Block(const unsigned short* a, long lda, int pairs, const unsigned short* panel, const float* bias,
           float* c, long ldc, int cols) {
  __m512 lo[R], hi[R];
  const __m512 bias_lo = _mm512_loadu_ps(bias), bias_hi = _mm512_loadu_ps(bias + 16);
#pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    lo[r] = bias_lo;
    hi[r] = bias_hi;
  }
  for (int q = 0; q < pairs; ++q) {
    // Lane j of w_lo: columns j's values at k = 2q (low half) and 2q + 1; w_hi: columns 16 + j.
    const __m512bh w_lo = (__m512bh)_mm512_loadu_si512(panel + q * 2 * kWidth);
    const __m512bh w_hi = (__m512bh)_mm512_loadu_si512(panel + q * 2 * kWidth + kWidth);
#pragma GCC unroll 16
    for (int r = 0; r < R; ++r) {
      int pair;  // row r's values at k = 2q and 2q + 1, as one 32-bit lane
      __builtin_memcpy(&pair, a + r * lda + 2 * q, sizeof pair);
      const __m512bh x = (__m512bh)_mm512_set1_epi32(pair);
      lo[r] = _mm512_dpbf16_ps(lo[r], x, w_lo);
      hi[r] = _mm512_dpbf16_ps(hi[r], x, w_hi);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    if (cols >= kWidth) {
      _mm512_storeu_ps(c + r * ldc, lo[r]);
      _mm512_storeu_ps(c + r * ldc + 16, hi[r]);
    } else {  // a last, narrower panel: through a buffer (no access past the row)
      alignas(64) float row[kWidth];
      _mm512_store_ps(row, lo[r]);
      _mm512_store_ps(row + 16, hi[r]);
      for (int j = 0; j < cols; ++j) c[r * ldc + j] = row[j];
    }
  }
}

using BlockFn = void (*)(const unsigned short*, long, int, const unsigned short*, const float*, float*, long,
                         int);
constexpr BlockFn kTails[kRows] = {nullptr,   &Block<1>, &Block<2>, &Block<3>, &Block<4>,  &Block<5>,
                                   &Block<6>, &Block<7>, &Block<8>, &Block<9>, &Block<10>, &Block<11>};

}  // namespace

void RoundToBf16Avx512Bf16(const float* x, long n, unsigned short* y) {
  long j = 0;
  for (; j + 16 <= n; j += 16)
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(y + j),
                        (__m256i)_mm512_cvtneps_pbh(_mm512_loadu_ps(x + j)));
  if (j < n) {  // the tail through buffers: no access past either array
    alignas(64) float last[16] = {};
    alignas(32) unsigned short out[16];
    for (long i = j; i < n; ++i) last[i - j] = x[i];
    _mm256_store_si256(reinterpret_cast<__m256i*>(out), (__m256i)_mm512_cvtneps_pbh(_mm512_load_ps(last)));
    for (long i = j; i < n; ++i) y[i] = out[i - j];
  }
}

void GemmPanelAvx512Bf16(const unsigned short* a, long lda, int rows, int pairs, const unsigned short* panel,
                         const float* bias, float* c, long ldc, int cols) {
  int r = 0;
  for (; r + kRows <= rows; r += kRows)
    Block<kRows>(a + r * lda, lda, pairs, panel, bias, c + r * ldc, ldc, cols);
  if (r < rows) kTails[rows - r](a + r * lda, lda, pairs, panel, bias, c + r * ldc, ldc, cols);
}

}  // namespace pugs::io::internal
