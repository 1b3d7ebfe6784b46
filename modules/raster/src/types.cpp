#include "pugs/raster/types.h"

#include <cmath>

#include "pugs/raster/rasterizer.h"

namespace pugs::raster {

bool RasterCamera::Check() const {
  if (width < 0 || height < 0) return false;
  const float values[] = {fx, fy, cx, cy, near_plane, far_plane};
  for (float v : values)
    if (!std::isfinite(v)) return false;
  for (float v : R)
    if (!std::isfinite(v)) return false;
  for (float v : t)
    if (!std::isfinite(v)) return false;
  return fx > 0 && fy > 0 && near_plane > 0 && far_plane > near_plane;
}

template <typename T>
void BasicGaussians<T>::Resize(size_t n) {
  positions.resize(3 * n);
  log_scales.resize(3 * n);
  rotations.resize(4 * n);
  opacity_logits.resize(n);
  sh_dc.resize(3 * n);
  sh_rest.resize(kShRestSize * n);
  features.resize(size_t(feature_dim) * n);
}

template <typename T>
bool BasicGaussians<T>::Check() const {
  const size_t n = size();
  if (sh_degree < 0 || sh_degree > 3 || feature_dim < 0) return false;
  if (positions.size() != 3 * n || log_scales.size() != 3 * n || rotations.size() != 4 * n ||
      sh_dc.size() != 3 * n)
    return false;
  if (sh_degree > 0 && sh_rest.size() != kShRestSize * n) return false;
  if (!sh_rest.empty() && sh_rest.size() != kShRestSize * n) return false;
  if (!features.empty() && features.size() != size_t(feature_dim) * n) return false;
  return true;
}

template struct BasicGaussians<float>;
template struct BasicGaussians<double>;

bool RenderOptions::Check() const {
  for (float v : background)
    if (!std::isfinite(v)) return false;
  return true;
}

bool RasterizerOptions::Check() const {
  return num_threads >= 0 && (isa == "auto" || isa == "avx512" || isa == "avx2" || isa == "scalar");
}

}  // namespace pugs::raster
