/// \file carving.h
/// \brief Space carving (visual hull) of an object from its posed views' alpha masks, the
/// upper bound NeRF2Physics puts on its thickness mass (`N2P:carving.py`, reference-pipeline.md
/// section 2): a voxel grid over a box around the Gaussians, expanded by 10% per side; a voxel
/// survives if its centre projects inside the mask (alpha above a threshold) in every view
/// that sees it.
///
/// Differences from the reference, on purpose: the box spans the Gaussians' 3-sigma extents
/// (all of them by default; the reference takes the 1st-99th percentile of its NeRF surface
/// points, which for Gaussian centres, lying inside the surface they draw, clips thin parts such
/// as a stool's feet; carving removes what the box holds beyond the object); no rendered-depth test (the reference also
/// carves voxels in front of the NeRF's depth; we have no depth for every model, and a
/// silhouette-only hull is still an upper bound, which is all the cap needs); a voxel that
/// projects outside an image, or behind its camera, is kept (no evidence) instead of carved;
/// the default grid is 128 voxels on the longest side instead of 512 (CPU time; the
/// convergence is in docs/volume.md).
#pragma once

#include <cstddef>
#include <vector>

#include "pugs/core/gaussian_point.h"
#include "pugs/io/scene.h"

namespace pugs::volume {

struct CarvingOptions {
  int resolution = 128;          ///< Voxels along the longest side of the box.
  double alpha_threshold = 0.5;  ///< A pixel is object if its alpha is above this.
  double box_percentile = 0.0;   ///< Box = this to 1 - this percentile of the 3-sigma extents.
  double box_margin = 0.1;       ///< Expand the box by this fraction of its size per side.
  int downscale = 1;             ///< Load the views downscaled by this factor.
  bool Check() const;
};

struct CarvingResult {
  double volume_m3 = 0.0;         ///< Surviving voxels x voxel volume.
  double voxel_size = 0.0;
  int dims[3] = {0, 0, 0};
  std::size_t kept_voxels = 0;
  std::size_t views = 0;          ///< Views used (all of the scene's).
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero(), box_max = Eigen::Vector3d::Zero();
  bool touches_box = false;       ///< Some surviving voxel lies on the box boundary (the hull
                                  ///< may extend beyond it: the volume is then a lower bound).
};

/// \brief Carves the box around `centres` (the opaque Gaussians) with every view of `scene`.
/// Throws DataError when the scene has no views or a view's image has no alpha channel
/// (naming the image), OptionError for bad options.
CarvingResult CarveVisualHull(const GaussianCloud& centres, const io::Scene& scene, const CarvingOptions& options);

/// \brief Options of ObservedFreeSpace.
struct FreeSpaceOptions {
  double alpha_threshold = 0.5;  ///< A pixel is object if its alpha is above this (as carving).
  /// A point counts as seen free in front of the rendered surface only if it lies more than
  /// this far (metres, along the camera's z) in front of it, so that the surface's own voxels,
  /// which the rendered depth places up to a splat's depth in front of the Gaussians, are not.
  double tolerance = 0.0;
  /// Load the views (and render) downscaled by the smallest integer factor that brings the
  /// longer image side to at most this many pixels (memory: 5 bytes per pixel and view).
  int max_image_side = 1024;
  int threads = 0;  ///< Rasterizer threads (0 = all).
  bool Check() const;
};

/// \brief The space the views have seen to be empty, for the occupancy's exterior flood fill
/// (OccupancyOptions has no say; ComputeOccupancy takes it as a predicate). A point is seen
/// free when some view that sees it finds it outside the object's mask (silhouette carving, as
/// CarveVisualHull), or inside the mask but more than `tolerance` in front of the surface the
/// Gaussians render there (median depth: where the pixel's opacity reaches 0.5; a pixel that
/// never reaches it gives no evidence). This is the reference's rendered-depth carving
/// (`N2P:carving.py`) with our rasterizer's depth. A point no view sees, or that every view
/// sees behind (or within the tolerance of) the surface, is not seen free: a gap in the
/// Gaussians there (a barely seen underside) is a gap in the evidence, not a way in.
class ObservedFreeSpace {
 public:
  /// Renders `cloud` (all Gaussians: what the cameras see) from every view of `scene` and
  /// loads the views' masks. Throws DataError when the scene has no views, a view has no alpha
  /// channel (naming the image) or a camera is not a pinhole; OptionError for bad options.
  ObservedFreeSpace(const GaussianCloud& cloud, const io::Scene& scene, const FreeSpaceOptions& options);
  ~ObservedFreeSpace();
  ObservedFreeSpace(ObservedFreeSpace&&) noexcept;
  ObservedFreeSpace& operator=(ObservedFreeSpace&&) noexcept;

  /// \brief Is the world point `x` seen free by some view? Thread-safe (read-only).
  bool SeenFree(const Eigen::Vector3d& x) const;
  std::size_t views() const;
  double tolerance() const { return tolerance_; }

 private:
  struct View;
  std::vector<View> views_;
  double tolerance_ = 0.0;
};

}  // namespace pugs::volume
