// Slow, per-pixel, double-precision reference renderer for the tests: every Gaussian is
// evaluated at every pixel (no tiles, no extents), sorted by (float depth, index).
#pragma once

#include "pugs/raster/types.h"

namespace pugs::raster::testing {

/// With observed != null, also fills it with PGSR's out_observe > 0 per Gaussian: 1 when it
/// contributes to some pixel while the transmittance in front of it is > 0.5.
BasicRenderImages<double> ReferenceRender(const RasterCamera& camera, const BasicGaussians<double>& gaussians,
                                          const RenderOptions& options,
                                          std::vector<uint8_t>* observed = nullptr);

BasicGaussians<double> ToDouble(const Gaussians& g);
Gaussians ToFloat(const BasicGaussians<double>& g);

}  // namespace pugs::raster::testing
