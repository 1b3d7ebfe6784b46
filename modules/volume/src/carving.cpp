#include "pugs/volume/carving.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/filters/rendered_depth.h"
#include "pugs/io/image.h"

namespace pugs::volume {

bool CarvingOptions::Check() const {
  PUGS_CHECK_OPTION_GE(resolution, 8);
  PUGS_CHECK_OPTION_LE(resolution, 1024);
  PUGS_CHECK_OPTION_GE(alpha_threshold, 0.0);
  PUGS_CHECK_OPTION_LT(alpha_threshold, 1.0);
  PUGS_CHECK_OPTION_GE(box_percentile, 0.0);
  PUGS_CHECK_OPTION_LT(box_percentile, 0.5);
  PUGS_CHECK_OPTION_GE(box_margin, 0.0);
  PUGS_CHECK_OPTION_GE(downscale, 1);
  return true;
}

namespace {

double Percentile(std::vector<double> values, double q) {
  const std::size_t i = std::min(values.size() - 1, static_cast<std::size_t>(std::floor(q * (values.size() - 1))));
  std::nth_element(values.begin(), values.begin() + i, values.end());
  return values[i];
}

struct MaskView {
  cv::Mat mask;  // CV_8U, 1 = object
  Rigid3d cam_from_world;
  double fx, fy, cx, cy;
};

// The view's mask (alpha above `alpha_threshold`) and pinhole at `downscale`; `camera` gets the
// loaded camera. `purpose` names who needs the mask in the error for a view without alpha.
MaskView LoadMaskView(const io::View& view, int downscale, double alpha_threshold, const char* purpose,
                      io::Camera* camera) {
  const io::Image image = io::LoadViewImage(view, downscale, camera);
  if (!image.has_alpha())
    throw DataError(view.image_path,
                    std::string("has no alpha channel: ") + purpose + " needs the object mask as alpha");
  MaskView m;
  m.mask = image.alpha > alpha_threshold;  // 255 where object
  m.cam_from_world = view.cam_from_world;
  m.fx = camera->fx();
  m.fy = camera->fy();
  m.cx = camera->cx();
  m.cy = camera->cy();
  return m;
}

// The pixel (u, w) of the mask that world point x projects into, with its camera point c;
// false when the view has no evidence on x (behind the camera or outside the image).
bool PixelOf(const MaskView& v, const Eigen::Vector3d& x, Eigen::Vector3d* c, int* u, int* w) {
  *c = v.cam_from_world * x;
  if (!(c->z() > 0.0)) return false;
  const Eigen::Vector2d uv = ProjectPinhole(*c, v.fx, v.fy, v.cx, v.cy);
  // Compared as doubles first, so that a point near the camera plane cannot overflow the casts.
  if (!(uv.x() >= 0.0 && uv.y() >= 0.0 && uv.x() < v.mask.cols && uv.y() < v.mask.rows)) return false;
  *u = static_cast<int>(uv.x());
  *w = static_cast<int>(uv.y());
  return true;
}

}  // namespace

CarvingResult CarveVisualHull(const GaussianCloud& centres, const io::Scene& scene, const CarvingOptions& options) {
  CheckOptions(options);
  if (centres.empty()) throw DataError("carving: no Gaussians to carve around");
  if (scene.views.empty()) throw DataError(scene.root, "the scene has no views to carve with");
  CarvingResult result;
  // The box of the Gaussians' 3-sigma extents (centres lie inside the surface they draw).
  std::vector<double> lows[3], highs[3];
  for (const auto& p : centres) {
    const double extent = 3.0 * ActivatedScales(p).maxCoeff();
    const double c[3] = {p.x, p.y, p.z};
    for (int j = 0; j < 3; ++j) {
      lows[j].push_back(c[j] - extent);
      highs[j].push_back(c[j] + extent);
    }
  }
  for (int j = 0; j < 3; ++j) {
    const double lo = Percentile(lows[j], options.box_percentile);
    const double hi = Percentile(highs[j], 1.0 - options.box_percentile);
    const double margin = options.box_margin * (hi - lo);
    result.box_min[j] = lo - margin;
    result.box_max[j] = hi + margin;
  }
  const Eigen::Vector3d size = result.box_max - result.box_min;
  if (!(size.maxCoeff() > 0.0)) throw DataError("carving: the Gaussian centres span no volume");
  result.voxel_size = size.maxCoeff() / options.resolution;
  for (int j = 0; j < 3; ++j) result.dims[j] = std::max(1, static_cast<int>(std::ceil(size[j] / result.voxel_size)));

  std::vector<MaskView> views;
  for (const auto& view : scene.views) {
    io::Camera camera;
    views.push_back(LoadMaskView(view, options.downscale, options.alpha_threshold, "carving", &camera));
  }
  result.views = views.size();

  const int nx = result.dims[0], ny = result.dims[1], nz = result.dims[2];
  std::size_t kept = 0;
  bool touches = false;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        const Eigen::Vector3d x = result.box_min + result.voxel_size * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
        bool inside = true;
        for (const MaskView& v : views) {
          Eigen::Vector3d c;
          int u, w;
          if (!PixelOf(v, x, &c, &u, &w)) continue;  // no evidence
          if (!v.mask.at<std::uint8_t>(w, u)) {
            inside = false;
            break;
          }
        }
        if (!inside) continue;
        ++kept;
        if (i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1) touches = true;
      }
  result.kept_voxels = kept;
  result.touches_box = touches;
  result.volume_m3 = kept * result.voxel_size * result.voxel_size * result.voxel_size;
  return result;
}

bool FreeSpaceOptions::Check() const {
  PUGS_CHECK_OPTION_GE(alpha_threshold, 0.0);
  PUGS_CHECK_OPTION_LT(alpha_threshold, 1.0);
  PUGS_CHECK_OPTION_GE(tolerance, 0.0);
  PUGS_CHECK_OPTION(std::isfinite(tolerance), "tolerance must be finite");
  PUGS_CHECK_OPTION_GE(max_image_side, 16);
  PUGS_CHECK_OPTION_GE(threads, 0);
  return true;
}

struct ObservedFreeSpace::View {
  MaskView mask;
  filters::DepthMap depth;  // median depth, NaN where the pixel never reaches opacity 0.5 (no alpha kept)
};

ObservedFreeSpace::ObservedFreeSpace(const GaussianCloud& cloud, const io::Scene& scene,
                                     const FreeSpaceOptions& options) {
  CheckOptions(options);
  if (scene.views.empty()) throw DataError(scene.root, "the scene has no views to see free space with");
  tolerance_ = options.tolerance;
  filters::DepthRenderOptions depth_options;
  depth_options.estimator = filters::DepthEstimator::kMedian;
  depth_options.threads = options.threads;
  for (const auto& view : scene.views) {
    const int downscale = io::DownscaleToFit(view.camera.width, view.camera.height, options.max_image_side);
    io::Camera camera;
    View v;
    v.mask = LoadMaskView(view, downscale, options.alpha_threshold, "the free space", &camera);
    v.depth = filters::RenderDepth(cloud, camera, view.cam_from_world, depth_options);
    if (v.depth.width != v.mask.mask.cols || v.depth.height != v.mask.mask.rows)
      throw DataError(view.image_path, "the rendered depth and the mask differ in size");
    std::vector<float>().swap(v.depth.alpha);
    views_.push_back(std::move(v));
  }
}

ObservedFreeSpace::~ObservedFreeSpace() = default;
ObservedFreeSpace::ObservedFreeSpace(ObservedFreeSpace&&) noexcept = default;
ObservedFreeSpace& ObservedFreeSpace::operator=(ObservedFreeSpace&&) noexcept = default;

std::size_t ObservedFreeSpace::views() const { return views_.size(); }

bool ObservedFreeSpace::SeenFree(const Eigen::Vector3d& x) const {
  for (const View& v : views_) {
    Eigen::Vector3d c;
    int u, w;
    if (!PixelOf(v.mask, x, &c, &u, &w)) continue;         // no evidence
    if (!v.mask.mask.at<std::uint8_t>(w, u)) return true;  // outside the silhouette
    const float surface = v.depth.At(u, w);
    if (std::isfinite(surface) && c.z() < surface - tolerance_) return true;  // in front of the surface
  }
  return false;
}

}  // namespace pugs::volume
