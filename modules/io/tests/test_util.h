// Helpers shared by the io tests: temporary folders and random Gaussian clouds.
#pragma once

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "pugs/core/gaussian_point.h"

namespace pugs::io::testing {

/// A fresh, empty folder under the system temp dir, removed by the destructor.
class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(std::filesystem::temp_directory_path() / ("pugs_test_" + name + "_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// Every field random (finite), so round trips are checked on every byte.
inline GaussianCloud RandomGaussians(int n, unsigned seed, int sh_degree = 3) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  GaussianCloud cloud;
  for (int i = 0; i < n; ++i) {
    GaussianPoint p;
    p.x = g(rng);
    p.y = g(rng);
    p.z = g(rng);
    p.normal_x = g(rng);
    p.normal_y = g(rng);
    p.normal_z = g(rng);
    for (float& v : p.f_dc) v = g(rng);
    const int per_channel = (sh_degree + 1) * (sh_degree + 1) - 1;
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < per_channel; ++k) p.f_rest[c * kShRestCoefficients + k] = g(rng);
    p.opacity = g(rng);
    for (float& v : p.scale) v = g(rng) - 4.0f;
    for (float& v : p.rot) v = g(rng);
    for (float& v : p.feat) v = g(rng);
    p.material = static_cast<std::uint32_t>(rng() % 8);
    for (float& v : p.mat_prob) v = std::abs(g(rng));
    for (float* pair : {p.density, p.young, p.hardness, p.friction}) {
      pair[0] = std::abs(g(rng));
      pair[1] = pair[0] + std::abs(g(rng));
    }
    cloud.push_back(p);
  }
  return cloud;
}

/// Byte-wise equality of every registered field (padding excluded).
inline bool SameFields(const GaussianPoint& a, const GaussianPoint& b) {
  auto eq = [](const void* x, const void* y, std::size_t n) { return std::memcmp(x, y, n) == 0; };
  return a.x == b.x && a.y == b.y && a.z == b.z && eq(&a.normal_x, &b.normal_x, 12) && eq(a.f_dc, b.f_dc, sizeof a.f_dc) &&
         eq(a.f_rest, b.f_rest, sizeof a.f_rest) && eq(&a.opacity, &b.opacity, 4) && eq(a.scale, b.scale, sizeof a.scale) &&
         eq(a.rot, b.rot, sizeof a.rot) && eq(a.feat, b.feat, sizeof a.feat) && a.material == b.material &&
         eq(a.mat_prob, b.mat_prob, sizeof a.mat_prob) && eq(a.density, b.density, 8) && eq(a.young, b.young, 8) &&
         eq(a.hardness, b.hardness, 8) && eq(a.friction, b.friction, 8);
}

inline std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void WriteBytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

}  // namespace pugs::io::testing
