/// \file gaussian_integration.h
/// \brief The paper's (and reference code's) Gaussian volume integration and mass.
///
/// Only Gaussians with opacity above a threshold (0.95) count. Each has the volume
/// v_i = (4/3) pi s1 s2 s3 * opacity * 0.6826^3 (s = 1-sigma radii; 0.6826^3 is the probability
/// mass inside +-1 sigma on every axis) and the density range rho_i = sum_k p_ik [low_k, high_k]
/// (material probabilities times the candidate ranges). With c = sum v_i and m_hat =
/// sum v_i rho_i, the mass for any volume V is m = V / c * m_hat = V * (volume-weighted mean
/// density); the paper uses V = the language model's pure volume (reference-pipeline.md 1.8).
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"

namespace pugs::volume {

/// \brief A closed interval [low, high] with its midpoint.
struct Interval {
  double low = 0.0;
  double high = 0.0;
  double Mid() const { return 0.5 * (low + high); }
  Interval Scaled(double factor) const { return {low * factor, high * factor}; }
};

/// \brief The 1-sigma mass factor per axis (erf(1/sqrt 2)), cubed in the volume weight.
inline constexpr double kOneSigmaMass = 0.6826;

struct GaussianIntegrationOptions {
  double opacity_threshold = 0.95;  ///< Keep Gaussians with opacity strictly above this.
  bool Check() const;
};

/// \brief Candidate materials and the pure volume, as `materials.json` (pugs.materials/1)
/// carries them; only the fields the volume stage needs.
struct MaterialCandidates {
  std::vector<std::string> names;
  std::vector<Interval> density_kg_m3;  ///< Same order as names = the mat_prob slot.
  /// Per material, the model's thickness (`thickness_m`, metres) if it gave one; the
  /// NeRF2Physics thickness baseline needs it for every material.
  std::vector<std::optional<Interval>> thickness_m;
  std::optional<double> pure_volume_m3;
  std::string description;               ///< The answer's description, if any.
  bool HasAllThicknesses() const;
};

/// \brief Reads the names, density ranges, thicknesses (optional) and pure volume of a
/// `materials.json`.
/// Throws DataError naming the file for a missing or malformed field or more than
/// kMaxMaterials materials.
MaterialCandidates LoadMaterialCandidates(const std::filesystem::path& path);

/// \brief Where the per-Gaussian densities came from.
enum class DensitySource {
  kNone,           ///< No densities: volumes only.
  kProbabilities,  ///< mat_prob x candidate density ranges.
  kDensityField,   ///< The cloud's own density[2] field (no materials given).
};

struct GaussianIntegral {
  std::size_t total_count = 0;
  std::size_t opaque_count = 0;         ///< Gaussians above the opacity threshold.
  double volume_sum_m3 = 0.0;           ///< c = sum v_i over the opaque Gaussians.
  DensitySource density_source = DensitySource::kNone;
  Interval weighted_mass_kg;            ///< m_hat = sum v_i rho_i.
  Interval mean_density_kg_m3;          ///< m_hat / c: the volume-weighted mean density.
  std::vector<double> material_volume_fraction;  ///< sum v_i p_ik / c per material.

  /// \brief m = volume * (m_hat / c) as [low, high]; only with densities.
  Interval MassForVolume(double volume_m3) const { return mean_density_kg_m3.Scaled(volume_m3); }
};

/// \brief Volume weight of one Gaussian: (4/3) pi s1 s2 s3 * opacity * 0.6826^3.
double GaussianVolumeWeight(const GaussianPoint& point);

/// \brief Integrates the opaque Gaussians. With `materials`, densities come from mat_prob
/// (every opaque Gaussian must carry probabilities, and none on slots beyond the candidates);
/// without, from the density field if every opaque Gaussian has one, else none.
/// Throws DataError (prefixed with `cloud_name`) when no Gaussian is opaque, or when
/// materials are given but probabilities are missing.
GaussianIntegral IntegrateGaussians(const GaussianCloud& cloud, const GaussianIntegrationOptions& options,
                                    const MaterialCandidates* materials = nullptr,
                                    const std::filesystem::path& cloud_name = "cloud");

/// \brief A plate model for the weights of the mean density, beside the paper's Gaussian-volume
/// weights: every surface voxel of the occupancy (OccupancyResult::surface_voxels) takes the
/// material probabilities of its nearest Gaussian in `cloud`; material k's plate volume is
/// sum over voxels of p_k x h^2 x its thickness midpoint (plates of that area and thickness);
/// mean density = sum_k f_k [low_k, high_k], f_k = the weights normalised. Over surface
/// Gaussians the paper's "volume" weights are area x Gaussian-thickness weights, which
/// overweight thin-walled parts (docs/volume.md).
///
/// With the enclosed voxels (OccupancyResult::enclosed_voxels), labelled the same way, each
/// material's weight is the smaller of its plate volume and its solid volume in the
/// reconstruction: a plate whose two faces are both on the surface (a seat, a handle, a pan's
/// wall) is counted twice by area x thickness, and no material can hold more than the solid
/// that is labelled with it. Thin-walled closed parts (tubes) keep their plate volume, which
/// is smaller than the air they enclose.
struct SurfaceThicknessDensity {
  std::size_t surface_voxels = 0;
  std::vector<double> fraction;       ///< f_k per material (sums to 1).
  Interval mean_density_kg_m3;
  /// With voxel size and enclosed voxels: per material, area x thickness and the labelled
  /// solid volume (m^3), and whether the solid bounded the weight. Empty otherwise.
  std::vector<double> plate_volume_m3, solid_volume_m3;
  std::vector<bool> bounded_by_solid;
};

/// \brief Per point, the material probabilities (normalised to sum 1, the first
/// `material_count` slots) of its nearest Gaussian of `cloud` that carries any (mat_prob not
/// all zero): NeRF2Physics' 1-nearest-neighbour labelling. Empty when no Gaussian carries any.
std::vector<std::array<double, kMaxMaterials>> NearestMaterialProbabilities(
    const std::vector<Eigen::Vector3f>& points, const GaussianCloud& cloud, std::size_t material_count);

/// \brief nullopt when some material has no thickness, there are no surface voxels, or no
/// Gaussian of `cloud` carries probabilities (all-zero mat_prob are skipped).
std::optional<SurfaceThicknessDensity> SurfaceThicknessWeightedDensity(
    const std::vector<Eigen::Vector3f>& surface_voxels, const GaussianCloud& cloud,
    const MaterialCandidates& materials, double voxel_size_m = 0.0,
    const std::vector<Eigen::Vector3f>* enclosed_voxels = nullptr, double enclosed_voxel_volume_m3 = 0.0);

/// \brief The opaque Gaussians (opacity above the threshold), in input order.
GaussianCloud OpaqueGaussians(const GaussianCloud& cloud, double opacity_threshold);

}  // namespace pugs::volume
