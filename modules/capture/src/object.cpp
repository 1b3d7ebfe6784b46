#include "pugs/capture/object.h"

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "pugs/core/error.h"
#include "pugs/core/log.h"

namespace pugs::capture {
namespace {

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const std::size_t k = std::min(values.size() - 1, static_cast<std::size_t>(std::floor(q * (values.size() - 1) + 0.5)));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

bool Project(const PosedCamera& posed, const Eigen::Vector3d& world, Eigen::Vector2d* pixel, double* depth = nullptr) {
  const Eigen::Vector3d q = posed.cam_from_world * world;
  if (q.z() <= 1e-9) return false;
  *pixel = ProjectPinhole(q, posed.camera.fx(), posed.camera.fy(), posed.camera.cx(), posed.camera.cy());
  if (depth) *depth = q.z();
  return true;
}

// Keeps the connected components of `mask` at least `fraction` of the largest one's area.
void KeepLargeComponents(cv::Mat& mask, double fraction) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int largest = 0;
  for (int i = 1; i < n; ++i) largest = std::max(largest, stats.at<int>(i, cv::CC_STAT_AREA));
  std::vector<std::uint8_t> keep(n, 0);
  for (int i = 1; i < n; ++i) keep[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= fraction * largest;
  for (int r = 0; r < mask.rows; ++r)
    for (int c = 0; c < mask.cols; ++c) mask.at<std::uint8_t>(r, c) = keep[labels.at<int>(r, c)] ? 255 : 0;
}

}  // namespace

Eigen::Vector3d OpticalAxesIntersection(const std::vector<Rigid3d, Eigen::aligned_allocator<Rigid3d>>& cam_from_world) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Rigid3d& pose : cam_from_world) {
    const Eigen::Vector3d d = pose.linear().transpose() * Eigen::Vector3d::UnitZ();
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * CameraCentre(pose);
  }
  return a.ldlt().solve(b);
}

double MaskIou(const cv::Mat& a, const cv::Mat& b) {
  const int inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

ObjectExtraction ExtractObject(const std::vector<CaptureView, Eigen::aligned_allocator<CaptureView>>& views,
                               const PointMap& points, const ObjectOptions& options, const std::string& what) {
  CheckOptions(options);
  if (views.size() < 2) throw DataError(what, "need at least 2 registered views to find the object");
  ObjectExtraction result;
  std::vector<Rigid3d, Eigen::aligned_allocator<Rigid3d>> poses;
  for (const CaptureView& v : views) poses.push_back(v.posed.cam_from_world);
  result.axes_point = OpticalAxesIntersection(poses);
  std::vector<double> distances;
  Eigen::Vector3d mean_centre = Eigen::Vector3d::Zero();
  for (const Rigid3d& pose : poses) {
    distances.push_back((CameraCentre(pose) - result.axes_point).norm());
    mean_centre += CameraCentre(pose) / poses.size();
  }
  const double d = result.camera_distance = Percentile(distances, 0.5);

  // 2. The table.
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> xyz;
  std::vector<std::uint64_t> ids;
  for (const auto& [id, p] : points) {
    xyz.push_back(p);
    ids.push_back(id);
  }
  const double threshold = options.plane_threshold * d;
  if (!FitPlaneNear(xyz, threshold, result.axes_point, 0.5 * d, 4, &result.table))
    throw DataError(what, "no table plane found among the " + std::to_string(xyz.size()) +
                              " sparse points near the point the cameras look at (the object must stand on a flat, "
                              "textured surface that is in view)");
  if (result.table.SignedDistance(mean_centre) < 0) {
    result.table.normal = -result.table.normal;
    result.table.offset = -result.table.offset;
  }
  const Eigen::Vector3d n = result.table.normal;
  const Eigen::Vector3d e1 = (std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).cross(n).normalized();
  const Eigen::Vector3d e2 = n.cross(e1);
  result.table_from_world << e1.transpose(), e2.transpose(), n.transpose();
  auto to_table = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d {
    return result.table_from_world * (x - result.axes_point) + Eigen::Vector3d(0, 0, result.table.SignedDistance(result.axes_point));
  };  // table frame: z = height above the table, x/y around the target's foot point
  std::vector<double> camera_heights;
  for (const Rigid3d& pose : poses) camera_heights.push_back(result.table.SignedDistance(CameraCentre(pose)));
  const double camera_height = Percentile(camera_heights, 0.5);

  // 3. The object's sparse points and their bounding cylinder.
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> local(xyz.size());
  for (std::size_t i = 0; i < xyz.size(); ++i) local[i] = to_table(xyz[i]);
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = options.search_radius * d;
  std::vector<int> object;
  for (int iteration = 0; iteration < 4; ++iteration) {
    object.clear();
    for (std::size_t i = 0; i < local.size(); ++i) {
      const double h = local[i].z();
      if (h > options.min_height * d && h < 0.9 * camera_height && (local[i].head<2>() - centre).norm() < radius)
        object.push_back(static_cast<int>(i));
    }
    if (static_cast<int>(object.size()) < options.min_object_points) break;
    std::vector<double> xs, ys, rs;
    for (int i : object) {
      xs.push_back(local[i].x());
      ys.push_back(local[i].y());
    }
    centre = Eigen::Vector2d(Percentile(xs, 0.5), Percentile(ys, 0.5));
    for (int i : object) rs.push_back((local[i].head<2>() - centre).norm());
    radius = std::min(radius, 1.5 * Percentile(rs, 0.9) + threshold);
  }
  result.object_points = static_cast<int>(object.size());
  if (result.object_points < options.min_object_points)
    throw DataError(what, "only " + std::to_string(object.size()) + " sparse points above the table near the point the "
                              "cameras look at (need " + std::to_string(options.min_object_points) +
                              "): keep the object in the middle of every frame, and give it or its surroundings more texture");
  std::vector<double> rs, hs;
  for (int i : object) {
    rs.push_back((local[i].head<2>() - centre).norm());
    hs.push_back(local[i].z());
  }
  result.radius = 1.15 * Percentile(rs, 0.97) + 2 * threshold;
  result.height = 1.1 * Percentile(hs, 0.99) + 2 * threshold;
  const Eigen::Matrix3d world_from_table = result.table_from_world.transpose();
  const Eigen::Vector3d foot = result.axes_point - result.table.SignedDistance(result.axes_point) * n;
  result.base_centre = foot + world_from_table * Eigen::Vector3d(centre.x(), centre.y(), 0);
  auto to_world = [&](double x, double y, double z) -> Eigen::Vector3d {
    return result.base_centre + world_from_table * Eigen::Vector3d(x, y, z);
  };
  std::vector<bool> is_object(xyz.size(), false), is_background(xyz.size(), false);
  for (int i : object) is_object[i] = true;
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    const Eigen::Vector3d q = to_table(xyz[i]);
    const double r = (q.head<2>() - centre).norm();
    is_background[i] = !is_object[i] && (std::abs(q.z()) < threshold || r > 1.2 * result.radius);
  }
  std::map<std::uint64_t, int> index_of;
  for (std::size_t i = 0; i < ids.size(); ++i) index_of[ids[i]] = static_cast<int>(i);

  // 4. GrabCut per view.
  const int nviews = static_cast<int>(views.size());
  std::vector<cv::Mat> grabcut(nviews);
  result.stats.resize(nviews);
  ProgressReporter progress("GrabCut", nviews);
  for (int v = 0; v < nviews; ++v) {
    const CaptureView& view = views[v];
    ViewMaskStats& stats = result.stats[v];
    stats.name = view.name;
    const double factor = std::min(1.0, static_cast<double>(options.grabcut_max_size) / std::max(view.image.cols, view.image.rows));
    cv::Mat image;
    if (factor < 1.0) cv::resize(view.image, image, cv::Size(), factor, factor, cv::INTER_AREA);
    else image = view.image;
    auto to_px = [&](const Eigen::Vector2d& p) { return cv::Point(std::lround(p.x() * factor - 0.5), std::lround(p.y() * factor - 0.5)); };
    cv::Mat mask(image.size(), CV_8UC1, cv::Scalar(cv::GC_BGD));
    std::vector<cv::Point> cylinder, hull_points;
    for (int k = 0; k < 48; ++k) {
      const double a = 2 * M_PI * k / 48;
      for (double z : {0.0, result.height}) {
        Eigen::Vector2d px;
        if (Project(view.posed, to_world(result.radius * std::cos(a) + 0, result.radius * std::sin(a), z), &px))
          cylinder.push_back(to_px(px));
      }
    }
    if (cylinder.size() >= 3) {
      std::vector<cv::Point> hull;
      cv::convexHull(cylinder, hull);
      const cv::Rect box = cv::boundingRect(hull);
      const int margin = std::max(3, static_cast<int>(0.1 * std::max(box.width, box.height)));
      cv::Mat region(mask.size(), CV_8UC1, cv::Scalar(0));
      cv::fillConvexPoly(region, hull, cv::Scalar(255));
      cv::dilate(region, region, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * margin + 1, 2 * margin + 1)));
      mask.setTo(cv::GC_PR_BGD, region);
    }
    for (int i : object) {
      Eigen::Vector2d px;
      if (Project(view.posed, xyz[i], &px)) hull_points.push_back(to_px(px));
    }
    if (hull_points.size() >= 3) {
      std::vector<cv::Point> hull;
      cv::convexHull(hull_points, hull);
      cv::Mat inside(mask.size(), CV_8UC1, cv::Scalar(0));
      cv::fillConvexPoly(inside, hull, cv::Scalar(255));
      mask.setTo(cv::GC_PR_FGD, inside & (mask != cv::GC_BGD));
    }
    for (const auto& [pixel, id] : view.observations) {
      const auto it = index_of.find(id);
      if (it == index_of.end()) continue;
      const cv::Point p = to_px(pixel);
      if (is_object[it->second]) {
        cv::circle(mask, p, 1, cv::Scalar(cv::GC_FGD), cv::FILLED);
        ++stats.foreground_seeds;
      } else if (is_background[it->second]) {
        cv::circle(mask, p, 1, cv::Scalar(cv::GC_BGD), cv::FILLED);
        ++stats.background_seeds;
      }
    }
    cv::Mat out(image.size(), CV_8UC1, cv::Scalar(0));
    if (cv::countNonZero(mask == cv::GC_PR_FGD) + cv::countNonZero(mask == cv::GC_FGD) > 0 &&
        cv::countNonZero(mask == cv::GC_BGD) + cv::countNonZero(mask == cv::GC_PR_BGD) > 0) {
      cv::Mat bgd_model, fgd_model;
      cv::grabCut(image, mask, cv::Rect(), bgd_model, fgd_model, options.grabcut_iterations, cv::GC_INIT_WITH_MASK);
      out = (mask == cv::GC_FGD) | (mask == cv::GC_PR_FGD);
      KeepLargeComponents(out, 0.2);
    }
    if (factor < 1.0) {
      cv::resize(out, out, view.image.size(), 0, 0, cv::INTER_LINEAR);
      out = out >= 128;
    }
    grabcut[v] = out;
    stats.grabcut_fraction = static_cast<double>(cv::countNonZero(out)) / out.total();
    progress.Update(v + 1);
  }
  progress.Finish();

  // 5. Visual hull inside the cylinder, above the table.
  const double side = std::max(2 * result.radius, result.height);
  const double voxel = result.voxel_size = side / options.hull_resolution;
  const int nx = std::max(1, static_cast<int>(std::ceil(2 * result.radius / voxel)));
  const double z0 = 0.3 * threshold;
  const int nz = std::max(1, static_cast<int>(std::ceil((result.height - z0) / voxel)));
  std::vector<std::uint8_t> kept(static_cast<std::size_t>(nx) * nx * nz, 0);
  auto index = [&](int i, int j, int k) { return (static_cast<std::size_t>(k) * nx + j) * nx + i; };
  auto voxel_centre = [&](int i, int j, int k) {
    return to_world(-result.radius + (i + 0.5) * voxel, -result.radius + (j + 0.5) * voxel, z0 + (k + 0.5) * voxel);
  };
  int kept_count = 0, top = -1;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < nx; ++j)
      for (int i = 0; i < nx; ++i) {
        const double x = -result.radius + (i + 0.5) * voxel, y = -result.radius + (j + 0.5) * voxel;
        if (x * x + y * y > result.radius * result.radius) continue;
        const Eigen::Vector3d c = voxel_centre(i, j, k);
        int seen = 0, inside = 0;
        for (int v = 0; v < nviews; ++v) {
          Eigen::Vector2d px;
          if (!Project(views[v].posed, c, &px)) continue;
          const int col = static_cast<int>(std::floor(px.x())), row = static_cast<int>(std::floor(px.y()));
          if (col < 0 || row < 0 || col >= grabcut[v].cols || row >= grabcut[v].rows) continue;
          ++seen;
          inside += grabcut[v].at<std::uint8_t>(row, col) != 0;
        }
        if (seen >= 2 && seen - inside <= std::floor(options.hull_tolerance * seen)) {
          kept[index(i, j, k)] = 1;
          ++kept_count;
          top = std::max(top, k);
        }
      }
  result.hull_voxels = kept_count;
  result.hull_height = top < 0 ? 0.0 : z0 + (top + 1) * voxel;
  {
    // Footprint extents: the kept voxels' (x, y) along the principal axes of their covariance.
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
    std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>> xy;
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < nx; ++j)
        for (int i = 0; i < nx; ++i)
          if (kept[index(i, j, k)]) xy.emplace_back(-result.radius + (i + 0.5) * voxel, -result.radius + (j + 0.5) * voxel);
    for (const auto& p : xy) mean += p / static_cast<double>(std::max<std::size_t>(1, xy.size()));
    for (const auto& p : xy) covariance += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(covariance);
    const Eigen::Vector2d major = solver.eigenvectors().col(1), minor = solver.eigenvectors().col(0);
    double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
    for (const auto& p : xy) {
      const double a = major.dot(p), b = minor.dot(p);
      lo[0] = std::min(lo[0], a), hi[0] = std::max(hi[0], a), lo[1] = std::min(lo[1], b), hi[1] = std::max(hi[1], b);
    }
    if (!xy.empty()) {
      result.hull_width = hi[0] - lo[0] + voxel;
      result.hull_depth = hi[1] - lo[1] + voxel;
    }
  }
  if (kept_count == 0)
    throw DataError(what, "the views' object masks do not agree on any voxel (the visual hull is empty): the "
                          "reconstruction or the segmentation failed; check the frames show one object on a table");
  // Silhouettes of the hull's surface voxels.
  std::vector<cv::Mat> silhouettes(nviews);
  for (int v = 0; v < nviews; ++v) silhouettes[v] = cv::Mat(grabcut[v].size(), CV_8UC1, cv::Scalar(0));
  auto is_kept = [&](int i, int j, int k) {
    return i >= 0 && j >= 0 && k >= 0 && i < nx && j < nx && k < nz && kept[index(i, j, k)];
  };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < nx; ++j)
      for (int i = 0; i < nx; ++i) {
        if (!kept[index(i, j, k)]) continue;
        if (is_kept(i - 1, j, k) && is_kept(i + 1, j, k) && is_kept(i, j - 1, k) && is_kept(i, j + 1, k) &&
            is_kept(i, j, k - 1) && is_kept(i, j, k + 1))
          continue;
        const Eigen::Vector3d c = voxel_centre(i, j, k);
        for (int v = 0; v < nviews; ++v) {
          Eigen::Vector2d px;
          double depth = 0;
          if (!Project(views[v].posed, c, &px, &depth)) continue;
          const double r = 0.87 * voxel * views[v].posed.camera.fx() / depth;
          cv::circle(silhouettes[v], cv::Point2d(px.x() - 0.5, px.y() - 0.5), std::max(1, static_cast<int>(std::lround(r))),
                     cv::Scalar(255), cv::FILLED);
        }
      }
  result.masks.resize(nviews);
  for (int v = 0; v < nviews; ++v) {
    const double voxel_px = voxel * views[v].posed.camera.fx() /
                            std::max(1e-9, (views[v].posed.cam_from_world * result.base_centre).z());
    const int e = std::max(1, static_cast<int>(std::lround(2 * voxel_px)));
    cv::Mat interior;
    cv::erode(silhouettes[v], interior, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * e + 1, 2 * e + 1)));
    cv::Mat mask = (grabcut[v] & silhouettes[v]) | interior;
    KeepLargeComponents(mask, 0.2);
    result.masks[v] = mask;
    result.stats[v].hull_iou = MaskIou(grabcut[v], silhouettes[v]);
    result.stats[v].mask_fraction = static_cast<double>(cv::countNonZero(mask)) / mask.total();
  }
  return result;
}

}  // namespace pugs::capture
