#include "pugs/core/gaussian_point.h"

#include <algorithm>

namespace pugs {

GaussianPoint::GaussianPoint() {
  x = y = z = 0.0f;
  data[3] = 1.0f;
  normal_x = normal_y = normal_z = 0.0f;
  data_n[3] = 0.0f;
  std::fill(std::begin(f_dc), std::end(f_dc), 0.0f);
  std::fill(std::begin(f_rest), std::end(f_rest), 0.0f);
  opacity = 0.0f;
  std::fill(std::begin(scale), std::end(scale), 0.0f);
  rot[0] = 1.0f;
  rot[1] = rot[2] = rot[3] = 0.0f;
  std::fill(std::begin(feat), std::end(feat), 0.0f);
  material = kNoMaterial;
  std::fill(std::begin(mat_prob), std::end(mat_prob), 0.0f);
  density[0] = density[1] = 0.0f;
  young[0] = young[1] = 0.0f;
  hardness[0] = hardness[1] = 0.0f;
  friction[0] = friction[1] = 0.0f;
}

Eigen::Quaternionf UnitRotation(const GaussianPoint& p) {
  Eigen::Quaternionf q(p.rot[0], p.rot[1], p.rot[2], p.rot[3]);
  const float norm = q.norm();
  if (!(norm > 0.0f) || !std::isfinite(norm)) return Eigen::Quaternionf::Identity();
  q.coeffs() /= norm;
  return q;
}

Eigen::Matrix3f Covariance(const GaussianPoint& p) {
  const Eigen::Matrix3f rotation = UnitRotation(p).toRotationMatrix();
  const Eigen::Vector3f s = ActivatedScales(p);
  return rotation * s.cwiseAbs2().asDiagonal() * rotation.transpose();
}

Eigen::Vector3f DcColour(const GaussianPoint& p) {
  const float c0 = static_cast<float>(kShC0);
  return {0.5f + c0 * p.f_dc[0], 0.5f + c0 * p.f_dc[1], 0.5f + c0 * p.f_dc[2]};
}

void SetDcColour(GaussianPoint& p, const Eigen::Vector3f& rgb) {
  const float c0 = static_cast<float>(kShC0);
  for (int c = 0; c < 3; ++c) p.f_dc[c] = (rgb[c] - 0.5f) / c0;
}

void SetActivated(GaussianPoint& p, float opacity, const Eigen::Vector3f& scales,
                  const Eigen::Quaternionf& world_from_local) {
  p.opacity = Logit(opacity);
  for (int i = 0; i < 3; ++i) p.scale[i] = std::log(scales[i]);
  const Eigen::Quaternionf q = world_from_local.normalized();
  p.rot[0] = q.w();
  p.rot[1] = q.x();
  p.rot[2] = q.y();
  p.rot[3] = q.z();
}

int UsedShDegree(const GaussianCloud& cloud) {
  // Coefficient k (1-based within a channel) belongs to degree l where l^2 <= k < (l+1)^2.
  int degree = 0;
  for (const auto& p : cloud.points) {
    for (int c = 0; c < 3; ++c) {
      for (int k = kShRestCoefficients; k >= 1; --k) {
        if (p.f_rest[c * kShRestCoefficients + k - 1] != 0.0f) {
          const int l = k >= 9 ? 3 : (k >= 4 ? 2 : 1);
          degree = std::max(degree, l);
          break;
        }
      }
    }
    if (degree == 3) break;
  }
  return degree;
}

bool IsFinite(const GaussianPoint& p) {
  auto finite = [](const float* v, int n) {
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(v[i])) return false;
    return true;
  };
  const float xyz[3] = {p.x, p.y, p.z};
  return finite(xyz, 3) && finite(p.scale, 3) && finite(p.rot, 4) && std::isfinite(p.opacity) &&
         finite(p.f_dc, 3);
}

}  // namespace pugs
