#include "pugs/volume/thickness.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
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

namespace {

void RequireAllThicknesses(const MaterialCandidates& materials, const std::string& cloud_name) {
  for (std::size_t k = 0; k < materials.names.size(); ++k)
    if (k >= materials.thickness_m.size() || !materials.thickness_m[k])
      throw DataError(cloud_name, "the thickness baseline needs a thickness_m for every material; \"" +
                                      materials.names[k] + "\" has none");
}

// The grid of cells of side `cell` from the corner `lo`: one key per cell.
struct CellGrid {
  Eigen::Vector3d lo;
  double cell = 0.0;
  std::int64_t Key(double x, double y, double z) const {
    const auto c = [&](double v, int j) { return static_cast<std::int64_t>(std::floor((v - lo[j]) / cell)); };
    return (c(x, 0) * 1000003 + c(y, 1)) * 1000003 + c(z, 2);
  }
};

// Each cell's point holds a plate of area c^2 and its materials' thicknesses (probabilities
// `cell_probabilities`, each summing to 1); then the carved cap and the correction factor.
void PlateMass(const std::vector<std::array<double, kMaxMaterials>>& cell_probabilities,
               const MaterialCandidates& materials, std::optional<double> cap_volume_m3,
               ThicknessEstimate& out) {
  out.points = cell_probabilities.size();
  const double area = out.cell_m * out.cell_m;
  for (const auto& probability : cell_probabilities) {
    for (std::size_t k = 0; k < materials.names.size(); ++k) {
      const double p = probability[k];
      const Interval& t = *materials.thickness_m[k];
      const Interval& rho = materials.density_kg_m3[k];
      out.plate_mass_kg.low += p * rho.low * area * t.low;
      out.plate_mass_kg.high += p * rho.high * area * t.high;
      out.plate_volume_m3 += p * area * t.high;
    }
  }
  out.cap_volume_m3 = cap_volume_m3;
  if (cap_volume_m3 && out.plate_volume_m3 > *cap_volume_m3)
    out.cap_scale = *cap_volume_m3 / out.plate_volume_m3;
  out.mass_kg = out.plate_mass_kg.Scaled(out.cap_scale * out.correction_factor);
}

}  // namespace

ThicknessEstimate ThicknessBaseline(const GaussianCloud& opaque, const MaterialCandidates& materials,
                                    const ThicknessOptions& options, std::optional<double> cap_volume_m3,
                                    const std::string& cloud_name) {
  CheckOptions(options);
  if (opaque.empty()) throw DataError(cloud_name, "no opaque Gaussian for the thickness baseline");
  RequireAllThicknesses(materials, cloud_name);
  const std::size_t candidates = materials.names.size();
  ThicknessEstimate out;
  out.points_from = "opaque Gaussian centres";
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
    std::array<double, kMaxMaterials> prob{};
    int count = 0;
  };
  const CellGrid grid{lo, out.cell_m};
  std::unordered_map<std::int64_t, Cell> cells;
  for (const auto& p : opaque) {
    double sum = 0.0;
    for (std::size_t k = 0; k < candidates; ++k) sum += p.mat_prob[k];
    if (!(sum > 0.0))
      throw DataError(cloud_name, "an opaque Gaussian carries no material probabilities (mat_prob all zero); "
                                  "the thickness baseline needs the propagated probabilities (run pugs_propagate)");
    Cell& cell = cells[grid.Key(p.x, p.y, p.z)];
    for (std::size_t k = 0; k < candidates; ++k) cell.prob[k] += p.mat_prob[k] / sum;
    ++cell.count;
  }
  std::vector<std::array<double, kMaxMaterials>> cell_probabilities;
  cell_probabilities.reserve(cells.size());
  for (const auto& [unused, cell] : cells) {
    std::array<double, kMaxMaterials> mean{};
    for (std::size_t k = 0; k < candidates; ++k) mean[k] = cell.prob[k] / cell.count;
    cell_probabilities.push_back(mean);
  }
  PlateMass(cell_probabilities, materials, cap_volume_m3, out);
  return out;
}

ThicknessEstimate ThicknessBaselineOnSurface(const std::vector<Eigen::Vector3f>& surface_points,
                                             double point_spacing_m, const GaussianCloud& labels,
                                             const MaterialCandidates& materials,
                                             const ThicknessOptions& options,
                                             std::optional<double> cap_volume_m3,
                                             const std::string& cloud_name) {
  CheckOptions(options);
  if (surface_points.empty()) throw DataError(cloud_name, "no surface point for the thickness baseline");
  if (!(point_spacing_m >= 0.0) || !std::isfinite(point_spacing_m))
    throw OptionError("thickness baseline: the surface points' spacing must be a finite length >= 0");
  RequireAllThicknesses(materials, cloud_name);
  ThicknessEstimate out;
  out.points_from = "occupancy surface voxels";
  out.correction_factor = options.correction_factor;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  for (const auto& v : surface_points) {
    lo = lo.cwiseMin(v.cast<double>());
    hi = hi.cwiseMax(v.cast<double>());
  }
  out.diag_m = (hi - lo).norm();
  if (!(out.diag_m > 0.0)) throw DataError(cloud_name, "the surface points span no extent");
  out.cell_m = std::max(options.cell_fraction * out.diag_m, point_spacing_m);

  // One point per occupied cell, at the mean of its points (NeRF2Physics' voxel downsampling).
  struct Cell {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
  };
  // Cells are centred on the points' lattice: a voxel centre on a cell boundary would split
  // between two cells by rounding.
  const CellGrid grid{lo - Eigen::Vector3d::Constant(out.cell_m / 2), out.cell_m};
  std::unordered_map<std::int64_t, Cell> cells;
  std::vector<std::int64_t> order;  // first-seen order, so the result does not depend on hashing
  for (const auto& v : surface_points) {
    const std::int64_t key = grid.Key(v.x(), v.y(), v.z());
    auto [it, inserted] = cells.try_emplace(key);
    if (inserted) order.push_back(key);
    it->second.sum += v.cast<double>();
    ++it->second.count;
  }
  std::vector<Eigen::Vector3f> centres;
  centres.reserve(order.size());
  for (const std::int64_t key : order) {
    const Cell& cell = cells.at(key);
    centres.push_back((cell.sum / cell.count).cast<float>());
  }
  const auto probabilities = NearestMaterialProbabilities(centres, labels, materials.names.size());
  if (probabilities.empty())
    throw DataError(cloud_name,
                    "no Gaussian carries material probabilities (mat_prob all zero); the thickness "
                    "baseline needs the propagated probabilities (run pugs_propagate)");
  PlateMass(probabilities, materials, cap_volume_m3, out);
  return out;
}

}  // namespace pugs::volume
