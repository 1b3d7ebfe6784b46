#include "pugs/filters/rendered_depth.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "pugs/core/error.h"
#include "pugs/raster/gaussian_cloud.h"
#include "pugs/raster/rasterizer.h"

namespace pugs::filters {

bool ParseDepthEstimator(const std::string& name, DepthEstimator* estimator) {
  if (name == "expected") {
    *estimator = DepthEstimator::kExpected;
  } else if (name == "plane") {
    *estimator = DepthEstimator::kPlane;
  } else if (name == "median") {
    *estimator = DepthEstimator::kMedian;
  } else {
    return false;
  }
  return true;
}

const char* DepthEstimatorName(DepthEstimator estimator) {
  switch (estimator) {
    case DepthEstimator::kExpected:
      return "expected";
    case DepthEstimator::kPlane:
      return "plane";
    case DepthEstimator::kMedian:
      return "median";
  }
  return "?";
}

double RayStdDev(const GaussianPoint& p, const Rigid3d& cam_from_world) {
  const Eigen::Vector3d centre = CameraCentre(cam_from_world);
  const Eigen::Vector3d ray = (Eigen::Vector3d(p.x, p.y, p.z) - centre).normalized();
  const Eigen::Matrix3d sigma = Covariance(p).cast<double>();
  const double variance = ray.dot(sigma * ray);
  return std::isfinite(variance) && variance > 0 ? std::sqrt(variance) : 0.0;
}

DepthMap RenderDepth(const GaussianCloud& cloud, const io::Camera& camera, const Rigid3d& cam_from_world,
                     const DepthRenderOptions& options) {
  CheckOptions(options);
  raster::RasterCamera raster_camera;
  try {
    raster_camera = raster::ToRasterCamera(camera, cam_from_world);
  } catch (const std::invalid_argument& e) {
    throw DataError(std::string("RenderDepth: ") + e.what());
  }
  raster::RasterizerOptions rasterizer_options;
  rasterizer_options.num_threads = options.threads;
  raster::Rasterizer rasterizer(rasterizer_options);
  raster::Gaussians gaussians;
  if (options.min_opacity > 0.0) {
    GaussianCloud opaque;
    for (const auto& p : cloud)
      if (ActivatedOpacity(p) >= options.min_opacity) opaque.push_back(p);
    gaussians = raster::ToRasterGaussians(opaque, 0, false);
  } else {
    gaussians = raster::ToRasterGaussians(cloud, 0, false);
  }
  raster::RenderOptions render;
  render.rgb = false;
  render.alpha = true;
  render.depth = options.estimator == DepthEstimator::kExpected;
  render.plane_depth = options.estimator == DepthEstimator::kPlane;
  render.median_depth = options.estimator == DepthEstimator::kMedian;
  raster::RenderImages images;
  const raster::RasterStatus status = rasterizer.Forward(raster_camera, gaussians, render, &images);
  if (!status.ok()) throw DataError("RenderDepth: rasterizer: " + status.message);
  DepthMap map;
  map.width = camera.width;
  map.height = camera.height;
  const std::size_t n = static_cast<std::size_t>(map.width) * map.height;
  map.depth.assign(n, std::numeric_limits<float>::quiet_NaN());
  map.alpha = images.alpha;
  if (map.alpha.size() != n) throw DataError("RenderDepth: rasterizer returned an image of the wrong size");
  for (std::size_t i = 0; i < n; ++i) {
    const float a = map.alpha[i];
    if (!(a >= options.min_alpha)) continue;
    float d = 0.f;  // the median is 0 where the opacity never reached 0.5: no surface
    switch (options.estimator) {
      case DepthEstimator::kExpected:
        d = images.depth[i] / a;
        break;
      case DepthEstimator::kPlane:
        d = images.plane_depth[i];
        break;
      case DepthEstimator::kMedian:
        d = images.median_depth[i];
        break;
    }
    if (std::isfinite(d) && d > 0.f) map.depth[i] = d;
  }
  return map;
}

}  // namespace pugs::filters
