/// \file volume_report.h
/// \brief Everything pugs_volume measures, side by side, and its `volume.json`
/// (`pugs.volume/1`, fields in docs/volume.md): every volume with its method and parameters,
/// the occupancy convergence table, counts, and the mass estimates that the available
/// densities allow.
#pragma once

#include <optional>
#include <string>

#include "pugs/volume/carving.h"
#include "pugs/volume/gaussian_integration.h"
#include "pugs/volume/hull.h"
#include "pugs/volume/occupancy.h"
#include "pugs/volume/thickness.h"

namespace pugs::volume {

inline constexpr const char* kVolumeFormat = "pugs.volume/1";

struct VolumeReport {
  std::string input;                 ///< Gaussian cloud path, as given.
  std::string materials_path;        ///< materials.json path, empty if none.
  GaussianIntegrationOptions integration_options;
  GaussianIntegral integral;
  std::optional<MaterialCandidates> materials;
  OccupancyOptions occupancy_options;
  /// Opacity above which Gaussians make the geometry (occupancy, hulls, carving box); the
  /// integration keeps integration_options.opacity_threshold.
  double occupancy_opacity = 0.5;
  std::optional<OccupancyResult> occupancy;
  std::string vdb_file;              ///< Written grids, empty if none.
  std::optional<HullVolume> convex_hull;
  std::optional<HullVolume> alpha_shape;
  double alpha_radius = 0.0;
  std::string scene_path;            ///< --scene, empty if none.
  CarvingOptions carving_options;
  std::optional<CarvingResult> carving;  ///< Visual hull from the scene's alpha masks.
  ThicknessOptions thickness_options;
  std::optional<ThicknessEstimate> thickness;  ///< Needs mat_prob and every material's thickness.
  /// Plate-weighted mean density (SurfaceThicknessWeightedDensity), with occupancy, materials
  /// and every material's thickness.
  std::optional<SurfaceThicknessDensity> surface_thickness;
};

/// \brief One mass estimate: a volume times the volume-weighted mean density.
struct MassEstimate {
  std::string name;     ///< "paper", "gaussian_sum", "enclosed", "enclosed_capped", "closed_shell", "thickness".
  std::string method;   ///< In words.
  double volume_m3 = 0.0;
  Interval mass_kg;
};

/// \brief The mass estimates the report can give (none without densities; "paper" only with
/// a pure volume; the occupancy ones only with occupancy; "thickness" only when computed).
std::vector<MassEstimate> MassEstimates(const VolumeReport& report);

/// \brief Whether the mass estimate `name` (of MassEstimates() or the report's) grows with the
/// cloud's length unit: every one but the paper's (the model's pure volume, in m^3, times a
/// weighted density), and the plate-weighted one only where the labelled solid bounds some
/// material's plates (a bound comparing unit^2 x m with unit^3). Without a metric scale these
/// are in unknown units, not kg.
bool MassDependsOnLengthUnit(const VolumeReport& report, const std::string& name);

/// \brief `volume.json` text (pretty-printed, trailing newline).
std::string VolumeReportToJson(const VolumeReport& report);

}  // namespace pugs::volume
