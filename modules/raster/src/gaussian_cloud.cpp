#include "pugs/raster/gaussian_cloud.h"

#include <stdexcept>

#include <algorithm>

namespace pugs::raster {

Gaussians ToRasterGaussians(const GaussianCloud& cloud, int sh_degree, bool with_features) {
  Gaussians g;
  g.sh_degree = std::clamp(sh_degree, 0, 3);
  g.feature_dim = with_features ? kFeatureDim : 0;
  const size_t n = cloud.size();
  g.Resize(n);
  if (g.sh_degree == 0) g.sh_rest.clear();
  for (size_t i = 0; i < n; ++i) {
    const GaussianPoint& p = cloud[i];
    g.positions[3 * i] = p.x;
    g.positions[3 * i + 1] = p.y;
    g.positions[3 * i + 2] = p.z;
    for (int k = 0; k < 3; ++k) {
      g.log_scales[3 * i + k] = p.scale[k];
      g.sh_dc[3 * i + k] = p.f_dc[k];
    }
    for (int k = 0; k < 4; ++k) g.rotations[4 * i + k] = p.rot[k];
    g.opacity_logits[i] = p.opacity;
    if (!g.sh_rest.empty()) std::copy_n(p.f_rest, kShRestSize, &g.sh_rest[kShRestSize * i]);
    if (with_features) std::copy_n(p.feat, kFeatureDim, &g.features[size_t(kFeatureDim) * i]);
  }
  return g;
}

bool CopyToCloud(const Gaussians& g, GaussianCloud* cloud) {
  if (cloud == nullptr || cloud->size() != g.size() || !g.Check()) return false;
  for (size_t i = 0; i < g.size(); ++i) {
    GaussianPoint& p = (*cloud)[i];
    p.x = g.positions[3 * i];
    p.y = g.positions[3 * i + 1];
    p.z = g.positions[3 * i + 2];
    for (int k = 0; k < 3; ++k) {
      p.scale[k] = g.log_scales[3 * i + k];
      p.f_dc[k] = g.sh_dc[3 * i + k];
    }
    for (int k = 0; k < 4; ++k) p.rot[k] = g.rotations[4 * i + k];
    p.opacity = g.opacity_logits[i];
    if (!g.sh_rest.empty()) std::copy_n(&g.sh_rest[kShRestSize * i], kShRestSize, p.f_rest);
    if (g.feature_dim == kFeatureDim && !g.features.empty())
      std::copy_n(&g.features[size_t(kFeatureDim) * i], kFeatureDim, p.feat);
  }
  return true;
}

RasterCamera ToRasterCamera(const io::Camera& camera, const Rigid3d& cam_from_world) {
  if (!camera.IsPinhole()) throw std::invalid_argument("ToRasterCamera: camera is not pinhole; undistort first");
  RasterCamera raster;
  raster.width = camera.width;
  raster.height = camera.height;
  raster.fx = static_cast<float>(camera.fx());
  raster.fy = static_cast<float>(camera.fy());
  raster.cx = static_cast<float>(camera.cx());
  raster.cy = static_cast<float>(camera.cy());
  const Eigen::Matrix3d rotation = cam_from_world.linear();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) raster.R[3 * r + c] = static_cast<float>(rotation(r, c));
    raster.t[r] = static_cast<float>(cam_from_world.translation()[r]);
  }
  return raster;
}

}  // namespace pugs::raster
