// Conversion between the project's PCL Gaussian cloud and the rasterizer's structure of
// arrays. Separate from the rasterizer proper (target pugs::raster_pcl) because it includes
// PCL/Eigen headers.
#pragma once

#include "pugs/core/conventions.h"
#include "pugs/core/gaussian_point.h"
#include "pugs/io/camera.h"
#include "pugs/raster/types.h"

namespace pugs::raster {

/// \brief Copies a cloud into rasterizer arrays. sh_degree is the active degree (0..3); with
/// with_features the 32-d feature is copied (feature_dim = kFeatureDim), otherwise none.
Gaussians ToRasterGaussians(const GaussianCloud& cloud, int sh_degree, bool with_features);

/// \brief Writes the optimisable parameters back into an existing cloud of the same size
/// (positions, log-scales, rotations, opacity logits, SH, and features when present). Other
/// fields (normals, materials, physics) are kept. Returns false on a size mismatch.
bool CopyToCloud(const Gaussians& gaussians, GaussianCloud* cloud);

/// \brief The rasterizer's camera for a pinhole io camera and pose (both in the internal
/// convention of pugs/core/conventions.h, so only the types change). Throws
/// std::invalid_argument for a camera that is not pinhole (undistort first).
RasterCamera ToRasterCamera(const io::Camera& camera, const Rigid3d& cam_from_world);

}  // namespace pugs::raster
