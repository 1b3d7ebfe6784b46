#include "pugs/reconstruct/losses.h"

#include <algorithm>
#include <cmath>

namespace pugs::reconstruct {

std::vector<float> EdgeAwareWeight(const float* rgb, int width, int height, int exponent,
                                   int erosion, EdgeWeightForm form) {
  const size_t plane = size_t(width) * height;
  std::vector<float> g(plane, 1.f);  // border padded with 1 (an "edge"), as PGSR
  float lo = 1e30f, hi = -1e30f;
  for (int y = 1; y + 1 < height; ++y) {
    for (int x = 1; x + 1 < width; ++x) {
      float gx = 0, gy = 0;
      for (int c = 0; c < 3; ++c) {
        const float* im = rgb + c * plane;
        gx += std::abs(im[y * width + x + 1] - im[y * width + x - 1]);
        gy += std::abs(im[(y + 1) * width + x] - im[(y - 1) * width + x]);
      }
      const float v = std::max(gx, gy) / 3.f;
      g[y * width + x] = v;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  const float range = hi > lo ? hi - lo : 1.f;
  for (int y = 1; y + 1 < height; ++y)
    for (int x = 1; x + 1 < width; ++x) g[y * width + x] = (g[y * width + x] - lo) / range;

  std::vector<float> w(plane);
  if (form == EdgeWeightForm::kPaper) {
    for (size_t i = 0; i < plane; ++i) w[i] = std::pow(std::clamp(g[i], 0.f, 1.f), float(exponent));
    return w;
  }
  // Erosion (min filter, reflect padding) of 1 - g, then the power (monotone, so the order
  // of the two does not matter).
  const int r = erosion / 2;
  auto reflect = [](int i, int n) {
    if (n == 1) return 0;
    while (i < 0 || i >= n) i = i < 0 ? -i : 2 * (n - 1) - i;
    return i;
  };
  std::vector<float> tmp(plane);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      float m = 1e30f;
      for (int d = -r; d <= r; ++d) m = std::min(m, 1.f - g[y * width + reflect(x + d, width)]);
      tmp[y * width + x] = m;
    }
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      float m = 1e30f;
      for (int d = -r; d <= r; ++d) m = std::min(m, tmp[reflect(y + d, height) * width + x]);
      w[y * width + x] = std::pow(std::clamp(m, 0.f, 1.f), float(exponent));
    }
  return w;
}

namespace {

template <typename T>
struct Vec3 {
  T x, y, z;
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(T s) const { return {x * s, y * s, z * s}; }
  T dot(const Vec3& o) const { return x * o.x + y * o.y + z * o.z; }
  Vec3 cross(const Vec3& o) const { return {y * o.z - z * o.y, z * o.x - x * o.z, x * o.y - y * o.x}; }
};

template <typename T>
Vec3<T> Ray(int x, int y, const BackProjection& r) {
  return {T((x + 0.5 - r.cx) / r.fx), T((y + 0.5 - r.cy) / r.fy), T(1)};
}

template <typename T>
T Sign(T v) {
  return v > 0 ? T(1) : (v < 0 ? T(-1) : T(0));
}

// torch.nn.functional.normalize uses max(|c|, 1e-12).
constexpr double kMinNorm = 1e-12;

}  // namespace

template <typename T>
void DepthNormals(const T* depth, int width, int height, const BackProjection& rays, T* normals) {
  const size_t plane = size_t(width) * height;
  std::fill(normals, normals + 3 * plane, T(0));
  auto P = [&](int x, int y) { return Ray<T>(x, y, rays) * depth[size_t(y) * width + x]; };
  for (int y = 1; y + 1 < height; ++y)
    for (int x = 1; x + 1 < width; ++x) {
      const Vec3<T> c = (P(x + 1, y) - P(x - 1, y)).cross(P(x, y - 1) - P(x, y + 1));
      const T norm = std::max<T>(std::sqrt(c.dot(c)), T(kMinNorm));
      const size_t i = size_t(y) * width + x;
      normals[i] = c.x / norm;
      normals[plane + i] = c.y / norm;
      normals[2 * plane + i] = c.z / norm;
    }
}

template <typename T>
T DepthNormalLoss(const T* plane_depth, const T* normal, const T* alpha, const float* weight,
                  int width, int height, const BackProjection& rays, T* grad_plane_depth,
                  T* grad_normal) {
  const size_t plane = size_t(width) * height;
  const T inv_count = T(1) / T(plane);
  if (grad_plane_depth) std::fill(grad_plane_depth, grad_plane_depth + plane, T(0));
  if (grad_normal) std::fill(grad_normal, grad_normal + 3 * plane, T(0));
  auto P = [&](int x, int y) { return Ray<T>(x, y, rays) * plane_depth[size_t(y) * width + x]; };
  auto AddToDepth = [&](int x, int y, const Vec3<T>& g) {
    grad_plane_depth[size_t(y) * width + x] += g.dot(Ray<T>(x, y, rays));
  };
  double loss = 0;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const size_t i = size_t(y) * width + x;
      const bool interior = x > 0 && y > 0 && x + 1 < width && y + 1 < height;
      Vec3<T> a{}, b{}, c{}, nd{0, 0, 0};
      T norm = 1;
      if (interior) {
        a = P(x + 1, y) - P(x - 1, y);
        b = P(x, y - 1) - P(x, y + 1);
        c = a.cross(b);
        norm = std::max<T>(std::sqrt(c.dot(c)), T(kMinNorm));
        nd = c * (T(1) / norm);
      }
      const T w = T(weight[i]);
      const T al = alpha[i];
      const T d[3] = {nd.x * al - normal[i], nd.y * al - normal[plane + i], nd.z * al - normal[2 * plane + i]};
      loss += double(w) * (std::abs(d[0]) + std::abs(d[1]) + std::abs(d[2]));
      if (grad_normal)
        for (int ch = 0; ch < 3; ++ch) grad_normal[ch * plane + i] = -w * Sign(d[ch]) * inv_count;
      if (grad_plane_depth && interior && w != T(0)) {
        const Vec3<T> g{w * Sign(d[0]) * al * inv_count, w * Sign(d[1]) * al * inv_count,
                        w * Sign(d[2]) * al * inv_count};
        // Through the normalisation (|c| > floor) and the cross product.
        Vec3<T> gc = norm > T(kMinNorm) ? (g - nd * nd.dot(g)) * (T(1) / norm) : g * (T(1) / norm);
        const Vec3<T> ga = b.cross(gc);
        const Vec3<T> gb = gc.cross(a);
        AddToDepth(x + 1, y, ga);
        AddToDepth(x - 1, y, ga * T(-1));
        AddToDepth(x, y - 1, gb);
        AddToDepth(x, y + 1, gb * T(-1));
      }
    }
  return T(loss) * inv_count;
}

template <typename T>
T ZeroOneLoss(const T* values, size_t n, T eps, T* grad) {
  double loss = 0;
  const T inv = n > 0 ? T(1) / T(n) : T(0);
  for (size_t i = 0; i < n; ++i) {
    const T a = std::clamp(values[i], eps, T(1) - eps);
    loss += std::log(a) + std::log(T(1) - a);
    if (grad) {
      const bool clamped = values[i] <= eps || values[i] >= T(1) - eps;
      grad[i] = clamped ? T(0) : (T(1) / a - T(1) / (T(1) - a)) * inv;
    }
  }
  return T(loss) * inv;
}

template <typename T>
T ZeroOneOpacityLoss(const T* opacity_logits, size_t n, T eps, T* grad_logits) {
  double loss = 0;
  const T inv = n > 0 ? T(1) / T(n) : T(0);
  for (size_t i = 0; i < n; ++i) {
    const T o = T(1) / (T(1) + std::exp(-opacity_logits[i]));
    const T a = std::clamp(o, eps, T(1) - eps);
    loss += std::log(a) + std::log(T(1) - a);
    if (grad_logits) {
      const bool clamped = o <= eps || o >= T(1) - eps;
      // d/dl [log o + log(1 - o)] = (1/o - 1/(1-o)) o (1 - o) = 1 - 2 o.
      grad_logits[i] = clamped ? T(0) : (T(1) - T(2) * o) * inv;
    }
  }
  return T(loss) * inv;
}

#define PUGS_INSTANTIATE(T)                                                                       \
  template void DepthNormals<T>(const T*, int, int, const BackProjection&, T*);                  \
  template T DepthNormalLoss<T>(const T*, const T*, const T*, const float*, int, int,            \
                                const BackProjection&, T*, T*);                                   \
  template T ZeroOneLoss<T>(const T*, size_t, T, T*);                                            \
  template T ZeroOneOpacityLoss<T>(const T*, size_t, T, T*);
PUGS_INSTANTIATE(float)
PUGS_INSTANTIATE(double)
#undef PUGS_INSTANTIATE

}  // namespace pugs::reconstruct
