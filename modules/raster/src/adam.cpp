#include "pugs/raster/adam.h"

#include <cmath>

#include "pugs/core/parallel.h"
#include "tile_kernel_args.h"

namespace pugs::raster {
namespace {

internal::AdamKernel SelectAdamKernel() {
  if (internal::CpuHasAvx512()) return &internal::AdamAvx512;
  if (internal::CpuHasAvx2()) return &internal::AdamAvx2;
  return nullptr;
}

}  // namespace

void AdamStep(const AdamOptions& o, float lr, const float* grads, size_t n, float* params, AdamMoments* mom) {
  if (mom->m.size() != n) {
    mom->m.assign(n, 0.f);
    mom->v.assign(n, 0.f);
    mom->step = 0;
  }
  ++mom->step;
  const float b1 = float(o.beta1), b2 = float(o.beta2), eps = float(o.eps);
  const double t = double(mom->step);
  const float step_size = float(lr / (1.0 - std::pow(o.beta1, t)));
  const float inv_sqrt_bc2 = float(1.0 / std::sqrt(1.0 - std::pow(o.beta2, t)));
  float* m = mom->m.data();
  float* v = mom->v.data();
  static const internal::AdamKernel kernel = SelectAdamKernel();
  if (kernel != nullptr) {
    // Element-wise and every element through the same vector code: any split gives the same
    // result.
    ParallelForRange(size_t(0), n, size_t(16384), [&](size_t begin, size_t end) {
      const internal::AdamArgs args{
          grads + begin, params + begin, m + begin, v + begin, int64_t(end - begin), b1, b2,
          step_size,     inv_sqrt_bc2,   eps};
      kernel(args);
    });
    return;
  }
  // Element-wise, so the parallel split cannot change results.
  ParallelForRange(size_t(0), n, size_t(16384), [&](size_t begin, size_t end) {
    for (size_t i = begin; i != end; ++i) {
      const float g = grads[i];
      m[i] = b1 * m[i] + (1.f - b1) * g;
      v[i] = b2 * v[i] + (1.f - b2) * g * g;
      params[i] -= step_size * m[i] / (std::sqrt(v[i]) * inv_sqrt_bc2 + eps);
    }
  });
}

}  // namespace pugs::raster
