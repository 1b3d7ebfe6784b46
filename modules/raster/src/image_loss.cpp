#include "pugs/raster/image_loss.h"

#include <algorithm>
#include <cmath>
#include <type_traits>

#include "pugs/core/parallel.h"
#include "tile_kernel_args.h"

namespace pugs::raster {

namespace {

struct BlurKernels {
  internal::BlurRowsH h = nullptr;
  internal::BlurRowsV v = nullptr;
};

BlurKernels SelectBlurKernels() {
  if (internal::CpuHasAvx512()) return {&internal::BlurRowsHAvx512, &internal::BlurRowsVAvx512};
  if (internal::CpuHasAvx2()) return {&internal::BlurRowsHAvx2, &internal::BlurRowsVAvx2};
  return {};
}

}  // namespace

template <typename T>
BasicImageLoss<T>::BasicImageLoss(const ImageLossOptions& options) : options_(options) {
  const int r = options.window / 2;
  kernel_.resize(size_t(options.window));
  double sum = 0;
  for (int k = -r; k <= r; ++k) sum += std::exp(-double(k * k) / (2 * options.sigma * options.sigma));
  for (int k = -r; k <= r; ++k)
    kernel_[size_t(k + r)] = T(std::exp(-double(k * k) / (2 * options.sigma * options.sigma)) / sum);
}

// Separable "same" convolution with zero padding (as F.conv2d(padding = window / 2)). The
// kernel is symmetric, so this is also its own adjoint.
template <typename T>
void BasicImageLoss<T>::Blur(const T* in, T* out, int width, int height) {
  const int r = options_.window / 2;
  const size_t n = size_t(width) * height;
  if constexpr (std::is_same_v<T, float>) {
    static const BlurKernels kernels = SelectBlurKernels();
    if (kernels.h != nullptr) {
      // Row blocks are independent and each output is computed the same way whatever the
      // split, so the result does not depend on the thread count.
      tmp_.resize(n);
      const int K = options_.window;
      const float* k = kernel_.data();
      const int grain = std::max(1, 16384 / std::max(1, width));
      ParallelForRange(0, height, grain, [&](int y0, int y1) { kernels.h(in, tmp_.data(), width, y0, y1, k, K); });
      ParallelForRange(0, height, grain,
                       [&](int y0, int y1) { kernels.v(tmp_.data(), out, width, height, y0, y1, k, K); });
      return;
    }
  }
  tmp_.assign(n, T(0));
  for (int y = 0; y < height; ++y) {
    const T* src = in + size_t(y) * width;
    T* dst = tmp_.data() + size_t(y) * width;
    for (int k = -r; k <= r; ++k) {
      const T w = kernel_[size_t(k + r)];
      const int x0 = std::max(0, -k), x1 = std::min(width, width - k);
      for (int x = x0; x < x1; ++x) dst[x] += w * src[x + k];
    }
  }
  for (size_t i = 0; i < n; ++i) out[i] = 0;
  for (int y = 0; y < height; ++y) {
    T* dst = out + size_t(y) * width;
    for (int k = -r; k <= r; ++k) {
      const int ys = y + k;
      if (ys < 0 || ys >= height) continue;
      const T w = kernel_[size_t(k + r)];
      const T* src = tmp_.data() + size_t(ys) * width;
      for (int x = 0; x < width; ++x) dst[x] += w * src[x];
    }
  }
}

// Fixed-size chunks (independent of the thread count) for deterministic parallel sums.
constexpr size_t kChunk = 8192;

template <typename F>
double ChunkedSum(size_t n, std::vector<double>& partial, F&& chunk_sum) {
  const size_t chunks = (n + kChunk - 1) / kChunk;
  partial.assign(chunks, 0.0);
  ParallelFor(size_t(0), chunks,
              [&](size_t c) { partial[c] = chunk_sum(c * kChunk, std::min(n, (c + 1) * kChunk)); });
  double total = 0;
  for (double p : partial) total += p;
  return total;
}

template <typename F>
void ParallelChunks(size_t n, F&& body) {
  ParallelFor(size_t(0), (n + kChunk - 1) / kChunk,
              [&](size_t c) { body(c * kChunk, std::min(n, (c + 1) * kChunk)); });
}

template <typename T>
T BasicImageLoss<T>::Compute(const T* x, const T* y, int channels, int width, int height, T* grad) {
  const size_t plane = size_t(width) * height;
  const size_t total = plane * size_t(channels);
  if (total == 0) {
    last_ssim_ = 1;
    return 0;
  }
  const T w_ssim = T(options_.ssim_weight), w_l1 = T(1) - w_ssim;
  const T c1 = T(options_.c1), c2 = T(options_.c2);
  std::vector<double>& partial = partial_;
  const double l1 = ChunkedSum(total, partial, [&](size_t b, size_t e) {
    double acc = 0;
    for (size_t i = b; i < e; ++i) {
      const T d = x[i] - y[i];
      acc += std::abs(double(d));
      if (grad) grad[i] = w_l1 * T(d > 0 ? 1 : (d < 0 ? -1 : 0)) / T(total);
    }
    return acc;
  });
  for (auto* v : {&mu_x_, &mu_y_, &e_xx_, &e_yy_, &e_xy_, &prod_, &a_mu_, &a_xx_, &a_xy_}) v->resize(plane);
  const T g = -w_ssim / T(total);  // dL/d(SSIM map value)
  double ssim = 0;
  for (int c = 0; c < channels; ++c) {
    const T* xc = x + size_t(c) * plane;
    const T* yc = y + size_t(c) * plane;
    Blur(xc, mu_x_.data(), width, height);
    Blur(yc, mu_y_.data(), width, height);
    ParallelChunks(plane, [&](size_t b, size_t e) {
      for (size_t i = b; i < e; ++i) prod_[i] = xc[i] * xc[i];
    });
    Blur(prod_.data(), e_xx_.data(), width, height);
    ParallelChunks(plane, [&](size_t b, size_t e) {
      for (size_t i = b; i < e; ++i) prod_[i] = yc[i] * yc[i];
    });
    Blur(prod_.data(), e_yy_.data(), width, height);
    ParallelChunks(plane, [&](size_t b, size_t e) {
      for (size_t i = b; i < e; ++i) prod_[i] = xc[i] * yc[i];
    });
    Blur(prod_.data(), e_xy_.data(), width, height);
    ssim += ChunkedSum(plane, partial, [&](size_t b, size_t e) {
      double acc = 0;
      for (size_t i = b; i < e; ++i) {
        const T mx = mu_x_[i], my = mu_y_[i];
        const T sxx = e_xx_[i] - mx * mx, syy = e_yy_[i] - my * my, sxy = e_xy_[i] - mx * my;
        const T A1 = 2 * mx * my + c1, A2 = 2 * sxy + c2;
        const T B1 = mx * mx + my * my + c1, B2 = sxx + syy + c2;
        const T inv_b = 1 / (B1 * B2);
        const T S = A1 * A2 * inv_b;
        acc += double(S);
        a_mu_[i] = g * (2 * my * (A2 - A1) * inv_b - 2 * mx * S * (1 / B1 - 1 / B2));
        a_xx_[i] = g * (-S / B2);
        a_xy_[i] = g * (2 * A1 * inv_b);
      }
      return acc;
    });
    if (!grad) continue;
    // dL/dx = K * a_mu + 2 x (K * a_xx) + y (K * a_xy)
    T* gc = grad + size_t(c) * plane;
    Blur(a_mu_.data(), mu_x_.data(), width, height);
    Blur(a_xx_.data(), mu_y_.data(), width, height);
    Blur(a_xy_.data(), e_xx_.data(), width, height);
    ParallelChunks(plane, [&](size_t b, size_t e) {
      for (size_t i = b; i < e; ++i) gc[i] += mu_x_[i] + 2 * xc[i] * mu_y_[i] + yc[i] * e_xx_[i];
    });
  }
  last_ssim_ = T(ssim / double(total));
  return T(double(w_l1) * l1 / double(total) + double(w_ssim) * (1.0 - ssim / double(total)));
}

template class BasicImageLoss<float>;
template class BasicImageLoss<double>;

}  // namespace pugs::raster
