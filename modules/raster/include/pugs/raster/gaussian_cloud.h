// Conversion between the project's PCL Gaussian cloud and the rasterizer's structure of
// arrays. Separate from the rasterizer proper (target pugs::raster_pcl) because it includes
// PCL/Eigen headers.
#pragma once

#include "pugs/core/gaussian_point.h"
#include "pugs/raster/types.h"

namespace pugs::raster {

/// \brief Copies a cloud into rasterizer arrays. sh_degree is the active degree (0..3); with
/// with_features the 32-d feature is copied (feature_dim = kFeatureDim), otherwise none.
Gaussians ToRasterGaussians(const GaussianCloud& cloud, int sh_degree, bool with_features);

/// \brief Writes the optimisable parameters back into an existing cloud of the same size
/// (positions, log-scales, rotations, opacity logits, SH, and features when present). Other
/// fields (normals, materials, physics) are kept. Returns false on a size mismatch.
bool CopyToCloud(const Gaussians& gaussians, GaussianCloud* cloud);

}  // namespace pugs::raster
