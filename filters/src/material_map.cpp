#include "pugs/filters/material_map.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "pugs/core/error.h"
#include "pugs/filters/material_fields.h"
#include "pugs/filters/robust_bounds.h"
#include "pugs/raster/gaussian_cloud.h"
#include "pugs/raster/rasterizer.h"

namespace pugs::filters {

Eigen::Vector3f MaterialColour(std::uint32_t index) {
  // Okabe-Ito-like palette, distinguishable for common colour-vision deficiencies.
  static const float kPalette[kMaxMaterials][3] = {
      {0.90f, 0.62f, 0.00f}, {0.34f, 0.71f, 0.91f}, {0.00f, 0.62f, 0.45f}, {0.80f, 0.47f, 0.65f},
      {0.84f, 0.37f, 0.00f}, {0.00f, 0.45f, 0.70f}, {0.94f, 0.89f, 0.26f}, {0.20f, 0.20f, 0.20f}};
  if (index >= static_cast<std::uint32_t>(kMaxMaterials)) return {0.6f, 0.6f, 0.6f};
  return {kPalette[index][0], kPalette[index][1], kPalette[index][2]};
}

io::Image RenderMaterialMap(const GaussianCloud& cloud, const io::Camera& camera, const Rigid3d& cam_from_world,
                            const std::vector<LegendEntry>& legend, int threads) {
  GaussianCloud coloured;
  coloured.reserve(cloud.size());
  for (const auto& p : cloud) {
    if (p.material == kNoMaterial) continue;
    GaussianPoint q = p;
    SetDcColour(q, MaterialColour(MaterialIsTied(p) ? kNoMaterial : p.material));
    for (float& c : q.f_rest) c = 0.f;
    coloured.push_back(q);
  }
  raster::RasterCamera raster_camera;
  try {
    raster_camera = raster::ToRasterCamera(camera, cam_from_world);
  } catch (const std::invalid_argument& e) {
    throw DataError(std::string("RenderMaterialMap: ") + e.what());
  }
  raster::RasterizerOptions rasterizer_options;
  rasterizer_options.num_threads = threads;
  raster::Rasterizer rasterizer(rasterizer_options);
  raster::RenderOptions render;
  render.background[0] = render.background[1] = render.background[2] = 1.f;
  raster::RenderImages images;
  const auto status = rasterizer.Forward(raster_camera, raster::ToRasterGaussians(coloured, 0, false), render, &images);
  if (!status.ok()) throw DataError("RenderMaterialMap: rasterizer: " + status.message);

  const int w = camera.width, h = camera.height;
  const int panel = 190;
  const int rows = static_cast<int>(legend.size());
  const int height = std::max(h, 16 + 22 * rows);
  cv::Mat rgb(height, w + panel, CV_32FC3, cv::Scalar(1, 1, 1));
  const std::size_t plane = static_cast<std::size_t>(w) * h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      rgb.at<cv::Vec3f>(y, x) = cv::Vec3f(std::min(1.f, images.rgb[i]), std::min(1.f, images.rgb[plane + i]),
                                          std::min(1.f, images.rgb[2 * plane + i]));
    }
  cv::line(rgb, {w, 0}, {w, height - 1}, cv::Scalar(0.7, 0.7, 0.7));
  for (int r = 0; r < rows; ++r) {
    const Eigen::Vector3f c = MaterialColour(legend[r].tied ? kNoMaterial : static_cast<std::uint32_t>(r));
    const int y0 = 10 + 22 * r;
    cv::rectangle(rgb, {w + 10, y0}, {w + 26, y0 + 16}, cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
    cv::rectangle(rgb, {w + 10, y0}, {w + 26, y0 + 16}, cv::Scalar(0, 0, 0));
    char text[128];
    if (legend[r].tied)
      std::snprintf(text, sizeof text, "%s %.1f%%", legend[r].name.c_str(), 100.0 * legend[r].share);
    else
      std::snprintf(text, sizeof text, "%d %s %.1f%%", r, legend[r].name.c_str(), 100.0 * legend[r].share);
    cv::putText(rgb, text, {w + 32, y0 + 13}, cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  io::Image image;
  image.rgb = rgb;
  return image;
}

std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>> OrbitCameras(const GaussianCloud& cloud, int count,
                                                                            int size, int up) {
  if (count < 0 || size <= 0 || up < 0 || up > 2) throw std::invalid_argument("OrbitCameras: bad arguments");
  const RobustBounds bounds = ComputeRobustBounds(cloud, nullptr, 0.01);
  const Eigen::Vector3d centre = 0.5 * (bounds.min + bounds.max);
  const double radius = 1.6 * std::max(bounds.Diagonal(), 1e-6);
  const Eigen::Vector3d up_axis = Eigen::Vector3d::Unit(up);
  const Eigen::Vector3d a = Eigen::Vector3d::Unit((up + 1) % 3), b = Eigen::Vector3d::Unit((up + 2) % 3);
  const double elevation = 25.0 * M_PI / 180.0;
  const double focal = 0.5 * size / std::tan(0.5 * 40.0 * M_PI / 180.0);
  std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>> cameras;
  for (int i = 0; i < count; ++i) {
    const double azimuth = 2.0 * M_PI * i / std::max(count, 1);
    const Eigen::Vector3d eye = centre + radius * (std::cos(elevation) * (std::cos(azimuth) * a + std::sin(azimuth) * b) +
                                                   std::sin(elevation) * up_axis);
    const Eigen::Vector3d z = (centre - eye).normalized();       // forward
    const Eigen::Vector3d x = z.cross(up_axis).normalized();     // right
    const Eigen::Vector3d y = z.cross(x);                        // down
    Eigen::Matrix3d cam_from_world_rotation;
    cam_from_world_rotation.row(0) = x;
    cam_from_world_rotation.row(1) = y;
    cam_from_world_rotation.row(2) = z;
    PosedCamera posed;
    char name[32];
    std::snprintf(name, sizeof name, "orbit_%02d", i);
    posed.name = name;
    posed.camera = io::Camera::Pinhole(size, size, focal, focal, 0.5 * size, 0.5 * size);
    posed.cam_from_world.linear() = cam_from_world_rotation;
    posed.cam_from_world.translation() = -cam_from_world_rotation * eye;
    cameras.push_back(posed);
  }
  return cameras;
}

}  // namespace pugs::filters
