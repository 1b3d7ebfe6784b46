/// \file occupancy.h
/// \brief OpenVDB occupancy volume of a Gaussian cloud, the cross-check of the Gaussian
/// integration: every Gaussian is rasterised into a voxel grid as its k-sigma ellipsoid; the
/// occupied (shell) volume is active voxels x voxel volume; the closed shell is its closing
/// (dilate, then erode); the enclosed volume is the closing of the filled shape: the exterior
/// is flood-filled from the grid boundary around the dilated shell (gaps bridged), and what it
/// cannot reach, eroded back by the same radius, is inside. OpenVDB stays inside
/// occupancy.cpp; this header is free of it.
///
/// \code
///   pugs::volume::OccupancyOptions options;   // k = 2, automatic voxel size
///   auto result = pugs::volume::ComputeOccupancy(opaque_gaussians, options);
///   double enclosed = result.levels.back().enclosed_volume_m3;
/// \endcode
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"

namespace pugs::volume {

/// \brief OpenVDB-style particle adapter over a GaussianCloud (like a ParticleList):
/// size(), getPos(n, xyz) and getPosRad(n, xyz, radius), radius = k x the largest 1-sigma scale.
class GaussianParticleList {
 public:
  GaussianParticleList(const GaussianCloud& cloud, double sigma_k) : cloud_(cloud), sigma_k_(sigma_k) {}
  std::size_t size() const { return cloud_.size(); }
  template <typename VecT>
  void getPos(std::size_t n, VecT& xyz) const {
    xyz = VecT(cloud_[n].x, cloud_[n].y, cloud_[n].z);
  }
  template <typename VecT, typename RealT>
  void getPosRad(std::size_t n, VecT& xyz, RealT& radius) const {
    getPos(n, xyz);
    radius = static_cast<RealT>(sigma_k_ * ActivatedScales(cloud_[n]).maxCoeff());
  }
  const GaussianPoint& gaussian(std::size_t n) const { return cloud_[n]; }
  double sigma_k() const { return sigma_k_; }

 private:
  const GaussianCloud& cloud_;
  double sigma_k_;
};

/// \brief How a Gaussian cloud becomes occupied voxels.
enum class OccupancyMode {
  kEllipsoid,  ///< A voxel is occupied if its centre lies in some Gaussian's k-sigma ellipsoid.
  kDensity,    ///< A voxel is occupied if the summed opacity-weighted density at its centre,
               ///< sum_i alpha_i exp(-d_i^2 / 2) (d_i the Mahalanobis distance, each term
               ///< truncated at density_truncation_k), reaches density_threshold.
};

/// \brief "ellipsoid" / "density" (false if neither) and back.
bool ParseOccupancyMode(const std::string& text, OccupancyMode* mode);
const char* OccupancyModeName(OccupancyMode mode);

struct OccupancyOptions {
  OccupancyMode mode = OccupancyMode::kEllipsoid;
  double sigma_k = 2.0;           ///< Rasterise each Gaussian as its k-sigma ellipsoid (ellipsoid
                                  ///< mode); the automatic voxel size and closing use it in both modes.
  /// Density mode: a voxel is occupied where sum_i alpha_i G_i(centre) >= this (1 = the peak
  /// of one fully opaque Gaussian).
  double density_threshold = 0.5;
  /// Density mode: each Gaussian adds to the voxels within this many sigma (Mahalanobis).
  double density_truncation_k = 3.0;
  double voxel_size = 0.0;        ///< Finest voxel edge, metres; 0 = automatic (AutoVoxelSize).
  double closing_distance = 0.0;  ///< Gap the closing bridges (dilate/erode radius), metres;
                                  ///< 0 = automatic: the median k-sigma radius.
  int convergence_levels = 4;     ///< Table rows: voxel sizes 2^(L-1) h, ..., 2h, h.
  double max_memory_mb = 4096.0;  ///< Refuse a level whose grids would need more than this.
  /// Automatic voxel size only: AutoVoxelSize is a guess from the Gaussians' radii (a cloud of
  /// large Gaussians makes it coarse), so the voxel is halved while the headline volume
  /// (capped with capping, else enclosed) of the finest level still differs from the next
  /// coarser one's by more than this fraction; 0 = keep the starting size.
  double refine_tolerance = 0.02;
  /// Refinement stops before a level that would need more than this (MiB) or than
  /// max_memory_mb; only the starting size is refused when it passes max_memory_mb.
  double refine_max_memory_mb = 1024.0;
  int refine_max_halvings = 6;   ///< At most this many halvings of the starting size.
  /// Thin axes are widened to this many voxels (semi-axis), so flat Gaussians leave a
  /// continuous layer of voxel centres; the closing bridges what remains. Ellipsoid mode:
  /// the k-sigma semi-axis; density mode: sigma itself (the peak alpha is kept, so one opaque
  /// flat Gaussian still reaches the threshold at its voxel layer).
  double min_semi_axis_voxels = 0.5;
  /// Also OpenVDB's ParticlesToLevelSet volume of the union of k-sigma balls (largest axis)
  /// at the finest voxel size, through GaussianParticleList.
  bool particle_level_set = true;
  /// Capping of open vessels: the axis (0 = x, 1 = y, 2 = z) that points up out of an
  /// opening, -1 = no capping. With it, the enclosed volume is also given capped: exterior
  /// voxels that are enclosed within their slice normal to this axis (2-D flood fill from the
  /// slice border) and have shell below them in their column count as inside, i.e. a cavity
  /// capped at its rim (a mug's or a pan's interior) is filled, while through holes (a ring
  /// lying flat, the space between a stool's legs) are not.
  int cap_up_axis = -1;
  bool cap_up_negative = false;  ///< The opening faces -axis instead of +axis.
  /// A support the object stands on (a capture's table): the plane {axis coordinate =
  /// support_offset}, the object on its +axis side (-axis with support_negative); -1 = none.
  /// Voxels whose centres lie beyond the plane are a wall for the exterior flood fill and are
  /// never counted, so a bottom no camera sees (it rests on the table) is closed by the plane
  /// instead of letting the exterior in.
  int support_axis = -1;
  bool support_negative = false;
  double support_offset = 0.0;  ///< Metres.
  bool Check() const;
};

/// \brief Parses "+z", "z", "-y", "none" into cap_up_axis / cap_up_negative; false if not one.
bool ParseCapDirection(const std::string& text, OccupancyOptions* options);
/// \brief Parses the same forms into support_axis / support_negative (the side the object is
/// on: "+z" = it stands on the plane, above it); false if not one.
bool ParseSupportDirection(const std::string& text, OccupancyOptions* options);
/// \brief The inverse of the two parsers: "+z", "-y", ... for (axis, negative).
std::string DirectionName(int axis, bool negative);

/// \brief One voxel size of the convergence table.
struct OccupancyLevel {
  double voxel_size = 0.0;
  int closing_iterations = 0;           ///< Dilate/erode steps (face neighbours).
  std::size_t occupied_voxels = 0;      ///< Active voxels of the rasterised shell.
  std::size_t closed_voxels = 0;        ///< After the closing.
  std::size_t enclosed_voxels = 0;      ///< Not reachable from outside (shell included).
  std::size_t capped_voxels = 0;        ///< Enclosed with open cavities capped (0 = no capping).
  /// With a free-space predicate: empty voxels the exterior flood fill reached but could not
  /// enter because no view saw them free (they count as inside).
  std::size_t unseen_voxels = 0;
  double occupied_volume_m3 = 0.0;      ///< Shell volume.
  double closed_volume_m3 = 0.0;
  double enclosed_volume_m3 = 0.0;
  double capped_volume_m3 = 0.0;        ///< Only with capping.
  std::size_t too_small_count = 0;      ///< Gaussians whose k-sigma radius < half a voxel
                                        ///< (rasterised as the voxel holding their centre);
                                        ///< density mode: whose largest sigma is widened.
  std::size_t thin_count = 0;           ///< Gaussians with some axis widened to half a voxel.
  int dims[3] = {0, 0, 0};              ///< Dense flood-fill grid, voxels per axis.
  double memory_mb = 0.0;               ///< Estimated peak memory of this level.
  double seconds = 0.0;
};

/// \brief OpenVDB ParticlesToLevelSet + levelSetVolume of the union of balls of radius
/// k x the largest sigma: an isotropic upper bound of the ellipsoid union, with OpenVDB's own
/// counts of particles below its minimum radius (1.5 voxels) and above its maximum.
struct ParticleLevelSetVolume {
  double volume_m3 = 0.0;
  double voxel_size = 0.0;
  std::size_t min_count = 0;  ///< Skipped: radius below 1.5 voxels (getMinCount()).
  std::size_t max_count = 0;  ///< Radius above OpenVDB's maximum (getMaxCount()).
};

/// \brief One axis-normal slice of the finest level, through the middle of the grid, for
/// pictures: labels 0 = outside, 1 = enclosed (inside, not occupied), 2 = occupied shell,
/// 3 = cavity filled by the capping; row-major, `width` x `height`.
struct OccupancySlice {
  int normal_axis = 2;        ///< The slice is normal to this axis (0 x, 1 y, 2 z).
  double position_m = 0.0;    ///< Its coordinate along that axis.
  int width = 0, height = 0;  ///< Along the two other axes, in increasing axis order.
  double origin_m[2] = {0.0, 0.0};  ///< World coordinates of the first pixel's centre.
  std::vector<std::uint8_t> labels;
};

struct OccupancyResult {
  std::size_t gaussian_count = 0;  ///< Gaussians rasterised.
  OccupancyMode mode = OccupancyMode::kEllipsoid;
  double density_threshold = 0.0;     ///< Density mode only.
  double density_truncation_k = 0.0;  ///< Density mode only.
  double sigma_k = 0.0;
  double voxel_size = 0.0;        ///< Finest level's voxel size.
  bool voxel_size_automatic = false;
  double initial_voxel_size = 0.0;  ///< The automatic start (AutoVoxelSize), or the given size.
  int refinements = 0;              ///< Halvings of the start (0 for a given voxel size).
  /// Relative change of the headline volume between the two finest sizes tried (0 with one).
  double refine_change = 0.0;
  /// Why the voxel size is what it is: "given" (set, or refine_tolerance 0), "converged",
  /// "memory" (the next size would pass refine_max_memory_mb), "limit" (refine_max_halvings).
  std::string refine_stop = "given";
  double closing_distance = 0.0;
  bool closing_automatic = false;
  std::vector<OccupancyLevel> levels;  ///< Coarsest first; levels.back() is the finest.
  std::optional<ParticleLevelSetVolume> particle_level_set;
  bool capped = false;                 ///< Capping was on (levels carry capped volumes).
  int cap_up_axis = -1;
  bool cap_up_negative = false;
  int support_axis = -1;  ///< The support plane (OccupancyOptions), -1 = none.
  bool support_negative = false;
  double support_offset = 0.0;
  bool free_space = false;  ///< The exterior flood fill was gated by a SeenFree predicate.
  /// What the predicate was, for the reports; set by whoever built it (pugs_volume: the
  /// ObservedFreeSpace's tolerance and view count).
  double free_space_tolerance = 0.0;
  std::size_t free_space_views = 0;
  std::vector<OccupancySlice> slices;  ///< Finest level: normal to x, y and z.
  /// Finest level: centres (metres) of the enclosed (uncapped) voxels with a face neighbour
  /// outside it, i.e. the solid's surface layer (for surface-weighted estimates).
  std::vector<Eigen::Vector3f> surface_voxels;
  /// Finest level: centres (metres) of the enclosed (uncapped) voxels, every
  /// `enclosed_voxel_stride`-th along each axis so that at most about 2^21 are kept; each
  /// stands for `enclosed_voxel_volume_m3` (stride^3 voxels) of the solid (for per-material
  /// solid volumes).
  std::vector<Eigen::Vector3f> enclosed_voxels;
  int enclosed_voxel_stride = 1;
  double enclosed_voxel_volume_m3 = 0.0;
};

/// \brief Automatic voxel size: half the median k-sigma radius (largest axis) of the
/// Gaussians, so a typical Gaussian spans about four voxels. Throws DataError on an empty cloud.
double AutoVoxelSize(const GaussianCloud& cloud, double sigma_k);

/// \brief Median k-sigma radius (largest axis), the default closing distance.
double MedianSigmaRadius(const GaussianCloud& cloud, double sigma_k);

/// \brief Estimated peak memory (MiB) and dense grid size of one level; used to refuse.
double EstimateOccupancyMemoryMb(const GaussianCloud& cloud, double sigma_k, double voxel_size,
                                 int closing_iterations, int dims[3] = nullptr);

/// \brief Rasterises `cloud` (pass only the opaque Gaussians) at every level. If `vdb_path`
/// is not empty, the finest level's grids ("occupied", "closed", "enclosed", BoolGrids with
/// the voxel size as transform; "enclosed_capped" too with capping; in density mode also the
/// FloatGrid "density" of the summed field) are written there atomically. Throws OptionError when a
/// level would need more than max_memory_mb (naming the need and the smallest voxel size
/// that fits), DataError on an empty cloud or a non-finite Gaussian.
///
/// With `seen_free` (for example ObservedFreeSpace::SeenFree, carving.h), the exterior flood
/// fill enters an empty voxel only if the predicate holds at its centre: the exterior is what
/// is both connected to the outside and seen empty, so a hole in the Gaussians where no view
/// looked lets nothing in. The predicate is called at most once per voxel, from one thread.
using SeenFree = std::function<bool(const Eigen::Vector3d& world)>;
OccupancyResult ComputeOccupancy(const GaussianCloud& cloud, const OccupancyOptions& options,
                                 const std::filesystem::path& vdb_path = {}, const SeenFree& seen_free = {});

/// \brief Density mode's summed field sum_i alpha_i exp(-d_i^2 / 2) at the centres (i, j, k) h
/// of `voxels`, exactly as ComputeOccupancy rasterises it at voxel size h (same widening and
/// truncation; float accumulation); for tests and tools.
std::vector<double> SummedDensityAt(const GaussianCloud& cloud, const OccupancyOptions& options, double voxel_size,
                                    const std::vector<Eigen::Vector3i>& voxels);

/// \brief Active voxel count and voxel size of a named BoolGrid in a .vdb (for tests and
/// checks). Throws DataError if the file or grid is missing.
struct VdbGridSummary {
  std::size_t active_voxels = 0;
  double voxel_size = 0.0;
};
VdbGridSummary ReadVdbGridSummary(const std::filesystem::path& path, const std::string& grid_name);

/// \brief Centres (metres) of the active voxels of a named BoolGrid in a .vdb, keeping the
/// voxels whose index coordinates are all multiples of `stride` (1 = every voxel), for
/// measurements that label voxels. Throws DataError as ReadVdbGridSummary.
std::vector<Eigen::Vector3d> ReadVdbGridVoxelCentres(const std::filesystem::path& path, const std::string& grid_name,
                                                     int stride = 1);

}  // namespace pugs::volume
