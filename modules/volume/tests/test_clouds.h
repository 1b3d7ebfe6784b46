// Analytic Gaussian clouds of known volume for the volume tests.
#pragma once

#include <cmath>
#include <numbers>

#include "pugs/core/gaussian_point.h"

namespace pugs::volume::test {

inline GaussianPoint Isotropic(const Eigen::Vector3d& centre, double sigma, double opacity = 0.99) {
  GaussianPoint p;
  p.x = static_cast<float>(centre.x());
  p.y = static_cast<float>(centre.y());
  p.z = static_cast<float>(centre.z());
  SetActivated(p, static_cast<float>(opacity), Eigen::Vector3f::Constant(static_cast<float>(sigma)),
               Eigen::Quaternionf::Identity());
  return p;
}

/// Fibonacci points on a sphere, about `spacing` apart.
inline void AddSphereSurface(GaussianCloud& cloud, double radius, double spacing, double sigma) {
  const int n = std::max(12, static_cast<int>(4 * std::numbers::pi * radius * radius / (spacing * spacing)));
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z), phi = golden * i;
    cloud.push_back(Isotropic(radius * Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z), sigma));
  }
}

/// Solid ball of radius R: Gaussians of radius k sigma whose union is the ball (centres on a
/// lattice inside R - k sigma and on that sphere).
inline GaussianCloud SolidSphere(double radius, double sigma, double k = 2.0) {
  GaussianCloud cloud;
  // The surface layer is 4x denser than the interior: the union of the balls then misses
  // only shallow dimples (about 0.4% of the volume here) between surface neighbours.
  const double inner = radius - k * sigma, step = k * sigma / 2.0;
  AddSphereSurface(cloud, inner, step / 2.0, sigma);
  for (double x = -inner; x <= inner; x += step)
    for (double y = -inner; y <= inner; y += step)
      for (double z = -inner; z <= inner; z += step)
        if (Eigen::Vector3d(x, y, z).norm() < inner - step / 2) cloud.push_back(Isotropic({x, y, z}, sigma));
  return cloud;
}

/// Hollow spherical shell between r_in and r_out (a closed cavity inside).
inline GaussianCloud HollowShell(double r_in, double r_out, double sigma, double k = 2.0) {
  GaussianCloud cloud;
  const double lo = r_in + k * sigma, hi = r_out - k * sigma, step = k * sigma / 2.0;
  const int layers = std::max(1, static_cast<int>(std::ceil((hi - lo) / step)));
  for (int l = 0; l <= layers; ++l) AddSphereSurface(cloud, lo + (hi - lo) * l / layers, step, sigma);
  return cloud;
}

/// Box with edges (a, b, c) centred at the origin, built the same way: the union of the balls
/// is the box with its edges and corners rounded to radius k sigma (RoundedBoxVolume).
inline GaussianCloud SolidBox(const Eigen::Vector3d& edges, double sigma, double k = 2.0) {
  GaussianCloud cloud;
  const double r = k * sigma, step = r / 4.0;
  const Eigen::Vector3d half = edges / 2.0 - Eigen::Vector3d::Constant(r);
  Eigen::Vector3i n;
  for (int j = 0; j < 3; ++j) n[j] = std::max(1, static_cast<int>(std::ceil(2 * half[j] / step)));
  for (int i = 0; i <= n[0]; ++i)
    for (int j = 0; j <= n[1]; ++j)
      for (int l = 0; l <= n[2]; ++l) {
        const bool surface = i == 0 || j == 0 || l == 0 || i == n[0] || j == n[1] || l == n[2];
        // The interior on a 4x coarser lattice is enough: the balls overlap.
        if (!surface && (i % 4 || j % 4 || l % 4)) continue;
        const Eigen::Vector3d c(-half[0] + 2 * half[0] * i / n[0], -half[1] + 2 * half[1] * j / n[1],
                                -half[2] + 2 * half[2] * l / n[2]);
        cloud.push_back(Isotropic(c, sigma));
      }
  return cloud;
}

/// Volume of the box (a, b, c) with edges and corners rounded to radius r (Minkowski sum of
/// the inner box with a ball of radius r).
inline double RoundedBoxVolume(const Eigen::Vector3d& edges, double r) {
  const Eigen::Vector3d in = edges - Eigen::Vector3d::Constant(2 * r);
  return in.prod() + 2 * r * (in[0] * in[1] + in[1] * in[2] + in[0] * in[2]) +
         std::numbers::pi * r * r * in.sum() + 4.0 / 3.0 * std::numbers::pi * r * r * r;
}

inline double BallVolume(double r) { return 4.0 / 3.0 * std::numbers::pi * r * r * r; }

}  // namespace pugs::volume::test

namespace pugs::volume::test {

/// Density-mode clouds: isotropic Gaussians of sigma = s on the cubic lattice of spacing s
/// (cell centres (i + 1/2) s) inside a shape, each of opacity 1 / (2 pi)^(3/2), so the summed
/// density sum_i alpha_i exp(-d_i^2 / 2) is 1 deep inside (the lattice sum equals the integral
/// to 1e-8 at sigma = s) and 1/2 on a flat boundary of the cells: the 0.5 level set is the
/// shape (less about sigma^2 / R of curvature, well under 1% here).
template <typename Inside>
GaussianCloud DensityLattice(Inside inside, const Eigen::Vector3d& half_extent, double spacing) {
  GaussianCloud cloud;
  const double alpha = 1.0 / std::pow(2.0 * std::numbers::pi, 1.5);
  Eigen::Vector3i n;
  for (int j = 0; j < 3; ++j) n[j] = static_cast<int>(std::lround(2 * half_extent[j] / spacing));
  for (int i = 0; i < n[0]; ++i)
    for (int j = 0; j < n[1]; ++j)
      for (int k = 0; k < n[2]; ++k) {
        const Eigen::Vector3d c = -half_extent + spacing * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
        if (inside(c)) cloud.push_back(Isotropic(c, spacing, alpha));
      }
  return cloud;
}

}  // namespace pugs::volume::test
