/// \file thickness.h
/// \brief The NeRF2Physics thickness baseline for the mass (reference-pipeline.md section 2
/// and 1.8, `--volume_method thickness`): the object's surface points, each standing for a
/// cell of side c, hold a plate of the model's thickness t of their material:
/// m = sum over points of sum_k P_k rho_k c^2 t_k, the low end with (rho_low, t_low) and the
/// high end with (rho_high, t_high). If the plates' volume sum_points sum_k P_k c^2 t_high,k
/// exceeds the carved volume, both ends are scaled by carved / that; finally x 0.6 (the
/// reference's `correction_factor`).
///
/// Points, two ways:
/// - ThicknessBaselineOnSurface (what pugs_volume uses when it has an occupancy): a dense
///   surface, as NeRF2Physics feeds it its NeRF point cloud (100k points): the occupancy's
///   surface voxels, downsampled on a grid of c = 0.005 x diag (diag = their bounding-box
///   diagonal), one point per occupied cell, labelled by its nearest Gaussian carrying
///   probabilities (NeRF2Physics' 1-NN). The cell is never finer than the points' spacing,
///   which would leave holes between occupied cells and undercount the area.
/// - ThicknessBaseline: the opaque Gaussian centres on the same grid (diag = theirs, as PUGS'
///   thickness mode does), one point per occupied cell with the mean probabilities of the
///   Gaussians in it. Reconstructed clouds have few opaque Gaussians, which cover a few
///   percent of the surface, so this undercounts there (docs/volume.md).
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "pugs/volume/gaussian_integration.h"

namespace pugs::volume {

struct ThicknessOptions {
  double cell_fraction = 0.005;    ///< Cell side as a fraction of the centres' bbox diagonal.
  double correction_factor = 0.6;  ///< NeRF2Physics' final factor.
  bool Check() const;
};

struct ThicknessEstimate {
  std::string points_from;           ///< "occupancy surface voxels" or "opaque Gaussian centres".
  double diag_m = 0.0;               ///< Bounding-box diagonal of those points.
  double cell_m = 0.0;               ///< c.
  std::size_t points = 0;            ///< Occupied cells.
  Interval plate_mass_kg;            ///< sum P rho c^2 t, before the cap and the factor.
  double plate_volume_m3 = 0.0;      ///< sum P c^2 t_high, what the cap compares.
  std::optional<double> cap_volume_m3;  ///< The carved volume, if there was one.
  double cap_scale = 1.0;            ///< carved / plate volume when that is below 1, else 1.
  double correction_factor = 0.6;
  Interval mass_kg;                  ///< plate mass x cap scale x correction factor.
};

/// \brief The baseline on the opaque Gaussians. Every Gaussian must carry mat_prob and every
/// material a thickness (DataError naming what is missing, prefixed with `cloud_name`).
ThicknessEstimate ThicknessBaseline(const GaussianCloud& opaque, const MaterialCandidates& materials,
                                    const ThicknessOptions& options, std::optional<double> cap_volume_m3,
                                    const std::string& cloud_name = "cloud");

/// \brief The baseline on a dense surface: `surface_points` (metres; pugs_volume passes
/// OccupancyResult::surface_voxels) spaced about `point_spacing_m` apart (the voxel size; the
/// cell is at least that), each cell's point labelled by the nearest Gaussian of `labels` that
/// carries probabilities. Throws DataError (prefixed with `cloud_name`) when there are no
/// points, no Gaussian of `labels` carries probabilities, or a material has no thickness.
ThicknessEstimate ThicknessBaselineOnSurface(const std::vector<Eigen::Vector3f>& surface_points,
                                             double point_spacing_m, const GaussianCloud& labels,
                                             const MaterialCandidates& materials,
                                             const ThicknessOptions& options,
                                             std::optional<double> cap_volume_m3,
                                             const std::string& cloud_name = "cloud");

}  // namespace pugs::volume
