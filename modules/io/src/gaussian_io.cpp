#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/io/gaussian_io.h"

namespace pugs::io {
namespace {

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

constexpr std::size_t kSplatRecordBytes = 32;

}  // namespace

void SaveSplat(const std::filesystem::path& path, const GaussianCloud& cloud) {
  // antimatter15/splat's converter sorts by decreasing exp(sum log-scale) * opacity so that
  // viewers that stream the file show the biggest, most opaque splats first.
  std::vector<std::size_t> order(cloud.size());
  std::iota(order.begin(), order.end(), 0);
  std::vector<float> importance(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    importance[i] = std::exp(p.scale[0] + p.scale[1] + p.scale[2]) * Sigmoid(p.opacity);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return importance[a] > importance[b]; });
  auto to_byte = [](float v) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(v * 255.0f), 0L, 255L));
  };
  WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw DataError(path, "cannot write");
    char record[kSplatRecordBytes];
    for (std::size_t index : order) {
      const auto& p = cloud[index];
      const float position_and_scale[6] = {p.x, p.y, p.z, std::exp(p.scale[0]), std::exp(p.scale[1]),
                                           std::exp(p.scale[2])};
      std::memcpy(record, position_and_scale, sizeof(position_and_scale));
      const Eigen::Vector3f rgb = DcColour(p);
      std::uint8_t rgba[4] = {to_byte(rgb[0]), to_byte(rgb[1]), to_byte(rgb[2]), to_byte(Sigmoid(p.opacity))};
      std::memcpy(record + 24, rgba, 4);
      const Eigen::Quaternionf q = UnitRotation(p);
      const float wxyz[4] = {q.w(), q.x(), q.y(), q.z()};
      for (int k = 0; k < 4; ++k)
        record[28 + k] = static_cast<char>(std::clamp(std::lround(wxyz[k] * 128.0f + 128.0f), 0L, 255L));
      out.write(record, kSplatRecordBytes);
    }
    out.flush();
    if (!out) throw DataError(path, "write failed (disk full?)");
  });
}

GaussianCloud LoadSplat(const std::filesystem::path& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw DataError(path, "cannot open: " + ec.message());
  if (size % kSplatRecordBytes != 0)
    throw DataError(path, "size " + std::to_string(size) + " is not a multiple of 32 bytes (not a .splat file?)");
  std::ifstream in(path, std::ios::binary);
  GaussianCloud cloud;
  cloud.resize(size / kSplatRecordBytes);
  char record[kSplatRecordBytes];
  for (auto& p : cloud) {
    if (!in.read(record, kSplatRecordBytes)) throw DataError(path, "read failed");
    float values[6];
    std::memcpy(values, record, sizeof(values));
    p.x = values[0];
    p.y = values[1];
    p.z = values[2];
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(record);
    Eigen::Vector3f scales(values[3], values[4], values[5]);
    const float opacity = std::clamp(bytes[27] / 255.0f, 1e-6f, 1.0f - 1e-6f);
    Eigen::Quaternionf q((bytes[28] - 128) / 128.0f, (bytes[29] - 128) / 128.0f,
                         (bytes[30] - 128) / 128.0f, (bytes[31] - 128) / 128.0f);
    if (q.norm() == 0.0f) q = Eigen::Quaternionf::Identity();
    if (!(scales.minCoeff() > 0.0f)) throw DataError(path, "splat with non-positive scale");
    SetActivated(p, opacity, scales, q);
    SetDcColour(p, Eigen::Vector3f(bytes[24], bytes[25], bytes[26]) / 255.0f);
    if (!IsFinite(p)) throw DataError(path, "splat with a non-finite value");
  }
  return cloud;
}

GaussianCloud LoadGaussians(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw DataError(path, "no such file");
  const std::string ext = LowerExtension(path);
  if (ext == ".pcd") return LoadGaussianPcd(path);
  if (ext == ".ply") return LoadGaussianPly(path);
  if (ext == ".splat") return LoadSplat(path);
  throw DataError(path, "unknown extension '" + ext + "' (expected .pcd, .ply or .splat)");
}

void SaveGaussians(const std::filesystem::path& path, const GaussianCloud& cloud) {
  const std::string ext = LowerExtension(path);
  if (ext == ".pcd") return SaveGaussianPcd(path, cloud);
  if (ext == ".ply") return SaveGaussianPly(path, cloud);
  if (ext == ".splat") return SaveSplat(path, cloud);
  throw DataError(path, "unknown extension '" + ext + "' (expected .pcd, .ply or .splat)");
}

}  // namespace pugs::io
