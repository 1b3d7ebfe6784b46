// Slow, per-pixel, double-precision reference renderer for the tests: every Gaussian is
// evaluated at every pixel (no tiles, no extents), sorted by (float depth, index).
#pragma once

#include "pugs/raster/types.h"

namespace pugs::raster::testing {

BasicRenderImages<double> ReferenceRender(const RasterCamera& camera, const BasicGaussians<double>& gaussians,
                                          const RenderOptions& options);

BasicGaussians<double> ToDouble(const Gaussians& g);
Gaussians ToFloat(const BasicGaussians<double>& g);

}  // namespace pugs::raster::testing
