// Smooth 3-D value noise for the procedural textures of the rendered test fixtures
// (tests/tools/render_colmap_fixture.cpp, modules/capture/tests/synthetic_capture.cpp):
// deterministic, in [0, 1], one lattice cell per unit.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace pugs::testing {

inline double LatticeHash(int x, int y, int z) {
  // Unsigned products: they wrap (the int ones overflowed, UB; the bits are the same).
  std::uint32_t h = static_cast<std::uint32_t>(x) * 73856093u ^ static_cast<std::uint32_t>(y) * 19349663u ^
                    static_cast<std::uint32_t>(z) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995;
  h ^= h >> 15;
  return (h & 0xffff) / 65535.0;
}

inline double ValueNoise(const Eigen::Vector3d& p) {
  const Eigen::Vector3d f = p.array().floor();
  const Eigen::Vector3d t = p - f;
  const int x = static_cast<int>(f.x()), y = static_cast<int>(f.y()), z = static_cast<int>(f.z());
  auto lerp = [](double a, double b, double s) { return a + (b - a) * s; };
  const Eigen::Vector3d s = t.array() * t.array() * (3.0 - 2.0 * t.array());
  const double c00 = lerp(LatticeHash(x, y, z), LatticeHash(x + 1, y, z), s.x());
  const double c10 = lerp(LatticeHash(x, y + 1, z), LatticeHash(x + 1, y + 1, z), s.x());
  const double c01 = lerp(LatticeHash(x, y, z + 1), LatticeHash(x + 1, y, z + 1), s.x());
  const double c11 = lerp(LatticeHash(x, y + 1, z + 1), LatticeHash(x + 1, y + 1, z + 1), s.x());
  return lerp(lerp(c00, c10, s.y()), lerp(c01, c11, s.y()), s.z());
}

}  // namespace pugs::testing
