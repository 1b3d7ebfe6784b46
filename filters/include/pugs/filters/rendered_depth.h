/// \file rendered_depth.h
/// \brief The depth of a view rendered from the Gaussians by our rasterizer (pugs::raster),
/// the surface the visibility filter tests points against.
#pragma once

#include <string>
#include <vector>

#include "pugs/core/conventions.h"
#include "pugs/core/gaussian_point.h"
#include "pugs/core/options.h"
#include "pugs/io/camera.h"

namespace pugs::raster {
template <typename T>
class BasicRasterizer;
}

namespace pugs::filters {

/// \brief How a per-pixel surface depth is read from the rasterizer's outputs.
enum class DepthEstimator {
  /// Alpha-normalised blended camera z: depth / alpha (the expected depth of the ray's
  /// termination given that it terminates).
  kExpected,
  /// PGSR's unbiased plane depth: the ray's intersection with the blended local plane.
  kPlane,
  /// The median termination depth: camera z of the Gaussian at which the pixel's accumulated
  /// opacity reaches 0.5 (RenderOptions::median_depth); no surface where it never does. Not
  /// pulled behind a thin or semi-transparent front surface by what lies behind it.
  kMedian,
};

/// \brief "expected" / "plane" / "median"; false for anything else.
bool ParseDepthEstimator(const std::string& name, DepthEstimator* estimator);
const char* DepthEstimatorName(DepthEstimator estimator);

struct DepthRenderOptions {
  DepthEstimator estimator = DepthEstimator::kExpected;
  /// Pixels whose accumulated opacity is below this hold no surface (depth NaN).
  double min_alpha = 0.5;
  /// Only Gaussians with activated opacity >= this are rendered (0 = all).
  double min_opacity = 0.0;
  /// Rasterizer threads (0 = all).
  int threads = 0;

  bool Check() const {
    PUGS_CHECK_OPTION_GT(min_alpha, 0.0);
    PUGS_CHECK_OPTION_LE(min_alpha, 1.0);
    PUGS_CHECK_OPTION_GE(min_opacity, 0.0);
    PUGS_CHECK_OPTION_LT(min_opacity, 1.0);
    PUGS_CHECK_OPTION_GE(threads, 0);
    return true;
  }
};

/// \brief A depth map: camera z (OpenCV axes) in metres per pixel, row-major; NaN where the
/// pixel holds no surface.
struct DepthMap {
  int width = 0;
  int height = 0;
  std::vector<float> depth;
  std::vector<float> alpha;  ///< Accumulated opacity per pixel.
  float At(int x, int y) const { return depth[static_cast<std::size_t>(y) * width + x]; }
};

/// \brief Standard deviation of Gaussian `p` along the viewing ray from the camera centre of
/// `cam_from_world` through its centre, metres: sqrt(r^T Sigma r). A Gaussian's splat starts
/// in front of its centre, so the rendered surface lies up to about this much in front of the
/// centres of the Gaussians that form it.
double RayStdDev(const GaussianPoint& p, const Rigid3d& cam_from_world);

/// \brief Renders `cloud` through a pinhole `camera` at `cam_from_world` and reads the surface
/// depth. Throws DataError for a non-pinhole camera or a rasterizer error.
DepthMap RenderDepth(const GaussianCloud& cloud, const io::Camera& camera, const Rigid3d& cam_from_world,
                     const DepthRenderOptions& options = {});

}  // namespace pugs::filters
