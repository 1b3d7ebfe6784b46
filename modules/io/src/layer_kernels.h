// Kernels of pugs' layers over OpenCV 4.6's InnerProduct, Softmax and Sigmoid (onnx_model.cpp): one
// per instruction set, each in its own file compiled with that set's flags and chosen at run time. Plain
// declarations only: the wide-SIMD files include no standard header, so that no inline function compiled with
// AVX-512 can become the copy other files link against.
#pragma once

namespace pugs::io::internal {

/// Columns of one packed weight panel: two vector registers of floats.
constexpr int kGemmPanelWidthAvx2 = 16;
constexpr int kGemmPanelWidthAvx512 = 32;

/// C[r, j] = bias[j] + sum_q A[r, q] P[q, j] for r < rows, j < cols (cols <= the panel width).
/// A: row-major, row stride lda; P: one panel, k rows of the panel width, row-major; bias: the
/// panel width of values; C: row stride ldc, only the first cols columns written.
void GemmPanelAvx2(const float* a, long lda, int rows, int k, const float* panel, const float* bias, float* c,
                   long ldc, int cols);
void GemmPanelAvx512(const float* a, long lda, int rows, int k, const float* panel, const float* bias,
                     float* c, long ldc, int cols);

/// bfloat16 operands (AVX512-BF16; SetOnnxMatmulPrecision("bf16")), held as their 16 bits:
/// C[r, j] = bias[j] + sum_q A[r, q] P[q, j] over q < 2 x pairs, the products of bfloat16 values
/// summed in float two at a time (vdpbf16ps). A: row-major, row stride lda (even), each row
/// zero-padded to 2 x pairs values; P: one panel of kGemmPanelWidthAvx512 columns, per pair q the
/// columns' values at k = 2q and 2q + 1 side by side (64 values a pair); bias and C as above.
void GemmPanelAvx512Bf16(const unsigned short* a, long lda, int rows, int pairs, const unsigned short* panel,
                         const float* bias, float* c, long ldc, int cols);

/// y[i] = x[i] rounded to bfloat16, nearest even (vcvtneps2bf16: subnormals become zero).
void RoundToBf16Avx512Bf16(const float* x, long n, unsigned short* y);

/// Softmax of each of `rows` contiguous rows of n values, from x to y (which may be x):
/// y = exp(x - max) / sum exp(x - max), exp by pugs/core/simd_math.h (Cephes' expf, about
/// 1 ulp; exp(-80) for anything below, so a masked entry gives 1e-35). A NaN in a row makes the
/// whole row NaN.
void SoftmaxRowsAvx2(const float* x, float* y, long rows, int n);
void SoftmaxRowsAvx512(const float* x, float* y, long rows, int n);

/// y[i] = 1 / (1 + exp(-x[i])) for n values (y may be x), from e = exp(-|x|) as 1 / (1 + e) or
/// e / (1 + e), so that exp never overflows: within 4 ulps; below x = -80 it gives about 1.8e-35
/// (exp's floor), a NaN stays NaN.
void SigmoidAvx2(const float* x, float* y, long n);
void SigmoidAvx512(const float* x, float* y, long n);

}  // namespace pugs::io::internal
