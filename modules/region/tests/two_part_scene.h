// A two-part synthetic object for the region tests: two touching blobs of Gaussians (red and
// green), cameras around it, and the masks a user would get: each part where it is seen, and
// the whole object.
#pragma once

#include <opencv2/core.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "pugs/raster/gaussian_cloud.h"
#include "pugs/raster/rasterizer.h"
#include "pugs/region/region_features.h"

namespace pugs::region::testing {

inline raster::RasterCamera LookAtOrigin(double azimuth, double elevation, double distance, int size) {
  const double c[3] = {distance * std::cos(elevation) * std::cos(azimuth),
                       distance * std::cos(elevation) * std::sin(azimuth), distance * std::sin(elevation)};
  double z[3] = {-c[0] / distance, -c[1] / distance, -c[2] / distance};
  double y[3] = {z[2] * z[0], z[2] * z[1], z[2] * z[2] - 1};
  const double yn = std::sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
  for (double& v : y) v /= yn;
  const double x[3] = {y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0]};
  raster::RasterCamera cam;
  cam.width = cam.height = size;
  cam.fx = cam.fy = 1.2f * size;
  cam.cx = cam.cy = size / 2.f;
  const double* rows[3] = {x, y, z};
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) cam.R[3 * r + k] = float(rows[r][k]);
    cam.t[r] = float(-(rows[r][0] * c[0] + rows[r][1] * c[1] + rows[r][2] * c[2]));
  }
  return cam;
}

/// Part 0 (red) around x = -0.3, part 1 (green) around x = +0.3, `per_part` Gaussians each.
inline GaussianCloud TwoPartCloud(int per_part, std::vector<int>* parts, unsigned seed = 5) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.f, 1.f);
  GaussianCloud cloud;
  parts->clear();
  for (int part = 0; part < 2; ++part)
    for (int i = 0; i < per_part; ++i) {
      GaussianPoint p;
      Eigen::Vector3f d(g(rng), g(rng), g(rng));
      d = d.normalized() * 0.25f * std::cbrt(std::uniform_real_distribution<float>(0.f, 1.f)(rng));
      p.x = (part == 0 ? -0.3f : 0.3f) + 0.8f * d.x();
      p.y = d.y();
      p.z = d.z();
      SetActivated(p, 0.9f, Eigen::Vector3f::Constant(0.05f), Eigen::Quaternionf::Identity());
      SetDcColour(p, part == 0 ? Eigen::Vector3f(0.9f, 0.1f, 0.1f) : Eigen::Vector3f(0.1f, 0.9f, 0.1f));
      cloud.push_back(p);
      parts->push_back(part);
    }
  return cloud;
}

/// Views around the object with masks: red part, green part (where each is seen) and the whole.
inline std::vector<FeatureView> TwoPartViews(const GaussianCloud& cloud, int views, int size) {
  raster::Rasterizer rasterizer;
  raster::Gaussians g = raster::ToRasterGaussians(cloud, 0, false);
  g.sh_rest.clear();
  raster::RenderOptions ro;
  ro.alpha = true;
  std::vector<FeatureView> out;
  for (int v = 0; v < views; ++v) {
    FeatureView view;
    view.name = "view_" + std::to_string(v) + ".png";
    view.camera = LookAtOrigin(2 * M_PI * v / views, 0.4 * std::sin(1.7 * v), 3.0, size);
    raster::RenderImages images;
    rasterizer.Forward(view.camera, g, ro, &images);
    const std::size_t plane = static_cast<std::size_t>(size) * size;
    cv::Mat1b red(size, size, uchar(0)), green(size, size, uchar(0)), all(size, size, uchar(0));
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * size + x;
        if (images.alpha[i] < 0.5f) continue;
        all(y, x) = 255;
        (images.rgb[i] > images.rgb[plane + i] ? red : green)(y, x) = 255;
      }
    for (const cv::Mat1b& m : {red, green, all})
      if (cv::countNonZero(m) > 0) view.masks.push_back(ViewMask::FromFull(m));
    out.push_back(view);
  }
  return out;
}

}  // namespace pugs::region::testing
