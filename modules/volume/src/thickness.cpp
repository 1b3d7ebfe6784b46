#include "pugs/volume/thickness.h"

#include <cmath>
#include <unordered_map>

#include "pugs/core/error.h"
#include "pugs/core/options.h"

namespace pugs::volume {

bool ThicknessOptions::Check() const {
  PUGS_CHECK_OPTION_GT(cell_fraction, 0.0);
  PUGS_CHECK_OPTION_LE(cell_fraction, 0.5);
  PUGS_CHECK_OPTION_GT(correction_factor, 0.0);
  PUGS_CHECK_OPTION_LE(correction_factor, 10.0);
  return true;
}

ThicknessEstimate ThicknessBaseline(const GaussianCloud& opaque, const MaterialCandidates& materials,
                                    const ThicknessOptions& options, std::optional<double> cap_volume_m3,
                                    const std::string& cloud_name) {
  CheckOptions(options);
  if (opaque.empty()) throw DataError(cloud_name, "no opaque Gaussian for the thickness baseline");
  const int candidates = static_cast<int>(materials.names.size());
  for (int k = 0; k < candidates; ++k)
    if (k >= static_cast<int>(materials.thickness_m.size()) || !materials.thickness_m[k])
      throw DataError(cloud_name, "the thickness baseline needs a thickness_m for every material; \"" +
                                      materials.names[k] + "\" has none");
  ThicknessEstimate out;
  out.correction_factor = options.correction_factor;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  for (const auto& p : opaque) {
    const Eigen::Vector3d x(p.x, p.y, p.z);
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  out.diag_m = (hi - lo).norm();
  if (!(out.diag_m > 0.0)) throw DataError(cloud_name, "the opaque Gaussian centres span no extent");
  out.cell_m = options.cell_fraction * out.diag_m;

  // One point per occupied cell, with the mean probabilities of its Gaussians.
  struct Cell {
    double prob[kMaxMaterials] = {};
    int count = 0;
  };
  auto key = [&](const GaussianPoint& p) {
    const auto c = [&](float v, int j) { return static_cast<std::int64_t>(std::floor((v - lo[j]) / out.cell_m)); };
    return (c(p.x, 0) * 1000003 + c(p.y, 1)) * 1000003 + c(p.z, 2);
  };
  std::unordered_map<std::int64_t, Cell> cells;
  for (const auto& p : opaque) {
    double sum = 0.0;
    for (int k = 0; k < candidates; ++k) sum += p.mat_prob[k];
    if (!(sum > 0.0))
      throw DataError(cloud_name, "an opaque Gaussian carries no material probabilities (mat_prob all zero); "
                                  "the thickness baseline needs the propagated probabilities (run pugs_propagate)");
    Cell& cell = cells[key(p)];
    for (int k = 0; k < candidates; ++k) cell.prob[k] += p.mat_prob[k] / sum;
    ++cell.count;
  }
  out.points = cells.size();
  const double area = out.cell_m * out.cell_m;
  for (const auto& [unused, cell] : cells) {
    for (int k = 0; k < candidates; ++k) {
      const double p = cell.prob[k] / cell.count;
      const Interval& t = *materials.thickness_m[k];
      const Interval& rho = materials.density_kg_m3[k];
      out.plate_mass_kg.low += p * rho.low * area * t.low;
      out.plate_mass_kg.high += p * rho.high * area * t.high;
      out.plate_volume_m3 += p * area * t.high;
    }
  }
  out.cap_volume_m3 = cap_volume_m3;
  if (cap_volume_m3 && out.plate_volume_m3 > *cap_volume_m3) out.cap_scale = *cap_volume_m3 / out.plate_volume_m3;
  out.mass_kg = out.plate_mass_kg.Scaled(out.cap_scale * out.correction_factor);
  return out;
}

}  // namespace pugs::volume
