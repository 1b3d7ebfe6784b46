/// \file setup.h
/// \brief From a loaded scene to what the Trainer needs: training views (images composited on
/// the background, validated against their cameras) and initial points without external
/// metadata (COLMAP points, else the visual hull of the alpha masks, else the cameras' common
/// view volume).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pugs/io/scene.h"
#include "pugs/reconstruct/trainer.h"

namespace pugs::reconstruct {

/// \brief Rasterizer camera of a pinhole camera and pose.
raster::RasterCamera ToRasterCamera(const io::Camera& camera, const Rigid3d& cam_from_world);

/// \brief Loads every view's image (downscaled), checks its size against its camera and
/// composites it on `background`. Throws DataError for no views, unreadable images or a size
/// mismatch.
std::vector<TrainingView> LoadTrainingViews(const io::Scene& scene, int downscale,
                                            const float background[3]);

/// \brief How the initial points are chosen.
struct InitOptions {
  std::string method = "auto";  ///< auto | colmap | hull | volume
  int num_points = 5000;        ///< Random points for hull / volume (reference: 2000).
  float opacity = 0.1f;         ///< Reference 0.1.
  /// Hull: a point must also fall inside the images of at least this fraction of the views
  /// (the reference keeps points seen inside one mask, which admits far-away points).
  double min_view_fraction = 0.5;
  /// Hull: when > 0, keep only points near the hull's surface, i.e. that project within this
  /// many pixels of the mask's boundary in at least one view (0 = the whole hull). Masks cannot
  /// carve a concavity, so points spread through the whole hull seed a vessel's interior with
  /// Gaussians that the photometric loss keeps (docs/reconstruct.md, "Initialising near the
  /// hull's surface").
  double shell_px = 3.0;
  uint64_t seed = 0;

  bool Check() const;
};

/// \brief Initial points and colours in [0, 1]. "auto" = the scene's sparse points if any,
/// else the visual hull when every view has an alpha mask, else the common view volume.
/// Hull: a point survives if it projects inside the mask (alpha > 0.5) in every view whose
/// image it falls in, falls in at least min_view_fraction of the images and, with shell_px > 0,
/// lies within shell_px pixels of some view's mask boundary; volume: if it
/// falls inside every view's image. Colours are the mean of
/// the images at the projections. Returns the method used; throws DataError when nothing
/// survives.
std::string InitialPoints(const io::Scene& scene, const std::vector<TrainingView>& views,
                          const InitOptions& options, std::vector<float>* xyz,
                          std::vector<float>* rgb);

/// \brief Views that see none of the points (index list), for the "camera sees nothing" check.
std::vector<size_t> ViewsSeeingNothing(const std::vector<TrainingView>& views,
                                       const std::vector<float>& xyz);

}  // namespace pugs::reconstruct
