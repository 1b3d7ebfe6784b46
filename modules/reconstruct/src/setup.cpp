#include "pugs/reconstruct/setup.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "pugs/core/error.h"
#include "pugs/core/options.h"
#include "pugs/io/image.h"

namespace pugs::reconstruct {

raster::RasterCamera ToRasterCamera(const io::Camera& camera, const Rigid3d& cam_from_world) {
  raster::RasterCamera c;
  c.width = camera.width;
  c.height = camera.height;
  c.fx = float(camera.fx());
  c.fy = float(camera.fy());
  c.cx = float(camera.cx());
  c.cy = float(camera.cy());
  const Eigen::Matrix3d R = cam_from_world.linear();
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) c.R[3 * r + k] = float(R(r, k));
    c.t[r] = float(cam_from_world.translation()[r]);
  }
  return c;
}

std::vector<TrainingView> LoadTrainingViews(const io::Scene& scene, int downscale,
                                            const float background[3]) {
  if (scene.views.empty()) throw DataError(scene.root, "the scene has no images");
  std::vector<TrainingView> views;
  for (const io::View& v : scene.views) {
    io::Camera camera;
    io::Image image = io::LoadViewImage(v, downscale, &camera);
    if (image.rgb.cols != camera.width || image.rgb.rows != camera.height)
      throw DataError(v.image_path, "image is " + std::to_string(image.rgb.cols) + "x" +
                                        std::to_string(image.rgb.rows) + " but its camera is " +
                                        std::to_string(camera.width) + "x" + std::to_string(camera.height));
    if (camera.width < 8 || camera.height < 8) throw DataError(v.image_path, "image is too small to train on (under 8 pixels)");
    io::CompositeOnBackground(image, cv::Vec3f(background[0], background[1], background[2]));
    TrainingView t;
    t.name = v.name;
    t.camera = ToRasterCamera(camera, v.cam_from_world);
    const size_t plane = size_t(camera.width) * camera.height;
    t.rgb.resize(3 * plane);
    for (int y = 0; y < camera.height; ++y)
      for (int x = 0; x < camera.width; ++x) {
        const cv::Vec3f p = image.rgb.at<cv::Vec3f>(y, x);
        for (int c = 0; c < 3; ++c) t.rgb[c * plane + size_t(y) * camera.width + x] = std::clamp(p[c], 0.f, 1.f);
      }
    if (image.has_alpha()) {
      t.alpha.resize(plane);
      for (int y = 0; y < camera.height; ++y)
        for (int x = 0; x < camera.width; ++x) t.alpha[size_t(y) * camera.width + x] = image.alpha.at<float>(y, x);
      if (std::none_of(t.alpha.begin(), t.alpha.end(), [](float a) { return a > 0.5f; }))
        throw DataError(v.image_path, "the alpha mask is empty: this camera sees nothing of the object");
    }
    views.push_back(std::move(t));
  }
  return views;
}

bool InitOptions::Check() const {
  PUGS_CHECK_OPTION(method == "auto" || method == "colmap" || method == "hull" || method == "volume",
                    "--init must be auto, colmap, hull or volume");
  PUGS_CHECK_OPTION_GT(num_points, 0);
  PUGS_CHECK_OPTION_GT(opacity, 0.f);
  PUGS_CHECK_OPTION_LT(opacity, 1.f);
  PUGS_CHECK_OPTION_GE(min_view_fraction, 0.0);
  PUGS_CHECK_OPTION_LE(min_view_fraction, 1.0);
  PUGS_CHECK_OPTION_GE(shell_px, 0.0);
  return true;
}

namespace {

// Pixel index of a world point in a view, or -1 when it is behind or outside the image.
long Project(const raster::RasterCamera& c, const float* p) {
  const float* R = c.R;
  const float z = R[6] * p[0] + R[7] * p[1] + R[8] * p[2] + c.t[2];
  if (z <= c.near_plane) return -1;
  const float x = R[0] * p[0] + R[1] * p[1] + R[2] * p[2] + c.t[0];
  const float y = R[3] * p[0] + R[4] * p[1] + R[5] * p[2] + c.t[1];
  const float u = c.fx * x / z + c.cx, v = c.fy * y / z + c.cy;
  if (!(u >= 0 && v >= 0 && u < c.width && v < c.height)) return -1;
  return long(v) * c.width + long(u);
}

// Whether a point is kept, and its mean colour over the views it falls in.
bool Survives(const std::vector<TrainingView>& views, bool use_masks, int min_seen, const float* p, float* rgb) {
  int seen = 0;
  double sum[3] = {0, 0, 0};
  for (const TrainingView& v : views) {
    const long i = Project(v.camera, p);
    if (i < 0) {
      if (!use_masks) return false;  // common view volume: inside every image
      continue;
    }
    if (use_masks && !v.alpha.empty() && v.alpha[i] <= 0.5f) return false;
    const size_t plane = size_t(v.camera.width) * v.camera.height;
    for (int c = 0; c < 3; ++c) sum[c] += v.rgb[c * plane + i];
    ++seen;
  }
  if (seen < std::max(1, min_seen)) return false;
  for (int c = 0; c < 3; ++c) rgb[c] = float(sum[c] / seen);
  return true;
}

// Whether a point projects within shell_px pixels of some view's mask boundary: distance[v]
// holds each mask pixel's distance to the nearest pixel outside the mask.
bool NearHullSurface(const std::vector<TrainingView>& views, const std::vector<cv::Mat>& distance,
                     double shell_px, const float* p) {
  for (size_t v = 0; v < views.size(); ++v) {
    const long i = Project(views[v].camera, p);
    if (i >= 0 && distance[v].ptr<float>()[i] <= shell_px) return true;
  }
  return false;
}

}  // namespace

std::string InitialPoints(const io::Scene& scene, const std::vector<TrainingView>& views,
                          const InitOptions& options, std::vector<float>* xyz,
                          std::vector<float>* rgb) {
  CheckOptions(options);
  xyz->clear();
  rgb->clear();
  std::string method = options.method;
  const bool all_masked = std::all_of(views.begin(), views.end(), [](const TrainingView& v) { return !v.alpha.empty(); });
  if (method == "auto") method = !scene.points.empty() ? "colmap" : (all_masked ? "hull" : "volume");
  if (method == "colmap") {
    if (scene.points.empty()) throw DataError(scene.root, "--init colmap but the scene has no sparse points");
    for (const io::ScenePoint& p : scene.points)
      for (int k = 0; k < 3; ++k) xyz->push_back(float(p.xyz[k])), rgb->push_back(p.rgb[k]);
    return method;
  }
  if (method == "hull" && !all_masked) throw DataError(scene.root, "--init hull needs an alpha mask in every image");
  const bool use_masks = method == "hull";
  // Points outside most frustums are not on an object that every camera is aimed at.
  const int min_seen = int(std::ceil(options.min_view_fraction * double(views.size())));

  // Search box: a cube around the mean camera centre reaching the nearest camera (the object
  // is inside the ring of cameras); refined to the bounding box of a coarse grid's survivors.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centres;
  for (const TrainingView& v : views) {
    Eigen::Vector3d c;
    for (int k = 0; k < 3; ++k) c[k] = -(v.camera.R[k] * v.camera.t[0] + v.camera.R[3 + k] * v.camera.t[1] + v.camera.R[6 + k] * v.camera.t[2]);
    centres.push_back(c);
    mean += c / double(views.size());
  }
  double reach = 1e30;
  for (const auto& c : centres) reach = std::min(reach, (c - mean).norm());
  if (!(reach > 1e-9)) reach = 1.0;
  Eigen::Vector3d lo = mean.array() - reach, hi = mean.array() + reach;
  constexpr int kGrid = 48;
  Eigen::Vector3d found_lo = Eigen::Vector3d::Constant(1e30), found_hi = Eigen::Vector3d::Constant(-1e30);
  const Eigen::Vector3d cell = (hi - lo) / kGrid;
  float colour[3];
  for (int i = 0; i < kGrid; ++i)
    for (int j = 0; j < kGrid; ++j)
      for (int k = 0; k < kGrid; ++k) {
        const Eigen::Vector3d p = lo + cell.cwiseProduct(Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5));
        const float pf[3] = {float(p.x()), float(p.y()), float(p.z())};
        if (!Survives(views, use_masks, min_seen, pf, colour)) continue;
        found_lo = found_lo.cwiseMin(p);
        found_hi = found_hi.cwiseMax(p);
      }
  if (found_lo.x() > found_hi.x())
    throw DataError(scene.root, use_masks ? "the visual hull of the alpha masks is empty (do the cameras see the object?)"
                                          : "the cameras have no common view volume (do they see the same object?)");
  lo = found_lo - cell;
  hi = found_hi + cell;
  std::vector<cv::Mat> distance;
  if (use_masks && options.shell_px > 0)
    for (const TrainingView& v : views) {
      cv::Mat inside(v.camera.height, v.camera.width, CV_8U);
      for (size_t i = 0; i < inside.total(); ++i) inside.data[i] = v.alpha[i] > 0.5f ? 255 : 0;
      cv::Mat d;
      cv::distanceTransform(inside, d, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
      distance.push_back(d);
    }
  std::mt19937_64 rng(options.seed ^ 0x9e3779b97f4a7c15ull);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const long max_tries = 400L * options.num_points;
  for (long t = 0; t < max_tries && xyz->size() < 3 * size_t(options.num_points); ++t) {
    const float pf[3] = {float(lo.x() + unit(rng) * (hi.x() - lo.x())), float(lo.y() + unit(rng) * (hi.y() - lo.y())),
                         float(lo.z() + unit(rng) * (hi.z() - lo.z()))};
    if (!Survives(views, use_masks, min_seen, pf, colour)) continue;
    if (!distance.empty() && !NearHullSurface(views, distance, options.shell_px, pf)) continue;
    xyz->insert(xyz->end(), pf, pf + 3);
    rgb->insert(rgb->end(), colour, colour + 3);
  }
  if (xyz->empty()) throw DataError(scene.root, "no initial point survived the " + method + " test");
  return method;
}

std::vector<size_t> ViewsSeeingNothing(const std::vector<TrainingView>& views, const std::vector<float>& xyz) {
  std::vector<size_t> blind;
  for (size_t v = 0; v < views.size(); ++v) {
    bool sees = false;
    for (size_t i = 0; i + 2 < xyz.size() && !sees; i += 3) sees = Project(views[v].camera, &xyz[i]) >= 0;
    if (!sees) blind.push_back(v);
  }
  return blind;
}

}  // namespace pugs::reconstruct
