#include "pugs/capture/marker.h"

#include <Eigen/Dense>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>

#include "pugs/core/error.h"

namespace pugs::capture {

int ArucoDictionaryId(const std::string& name) {
  static const std::map<std::string, int> kIds = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},       {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},     {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},       {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},     {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},       {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},     {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},       {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},     {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
      {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5}, {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
      {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10}, {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11}};
  const auto it = kIds.find(name);
  return it == kIds.end() ? -1 : it->second;
}

std::vector<MarkerObservation> DetectMarkers(const cv::Mat& image, const std::string& dictionary, int view) {
  const int dictionary_id = ArucoDictionaryId(dictionary);
  if (dictionary_id < 0) throw OptionError("unknown ArUco dictionary '" + dictionary + "'");
  cv::Mat grey;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else grey = image;
  const cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  parameters->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(grey, cv::aruco::getPredefinedDictionary(dictionary_id), corners, ids, parameters);
  std::vector<MarkerObservation> out;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    MarkerObservation o;
    o.view = view;
    o.id = ids[i];
    // OpenCV puts pixel centres at integer coordinates; pugs (COLMAP) at +0.5.
    for (int k = 0; k < 4; ++k) o.corners[k] = Eigen::Vector2d(corners[i][k].x + 0.5, corners[i][k].y + 0.5);
    out.push_back(o);
  }
  return out;
}

Eigen::Vector3d TriangulatePoint(const std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>>& cameras,
                                 const std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>>& pixels,
                                 double* rms_px) {
  const int n = static_cast<int>(cameras.size());
  Eigen::MatrixXd a(2 * n, 4);
  for (int i = 0; i < n; ++i) {
    const io::Camera& c = cameras[i].camera;
    Eigen::Matrix3d k;
    k << c.fx(), 0, c.cx(), 0, c.fy(), c.cy(), 0, 0, 1;
    const Eigen::Matrix<double, 3, 4> p = k * cameras[i].cam_from_world.matrix().topRows<3>();
    a.row(2 * i) = pixels[i].x() * p.row(2) - p.row(0);
    a.row(2 * i + 1) = pixels[i].y() * p.row(2) - p.row(1);
  }
  const Eigen::Vector4d h = Eigen::JacobiSVD<Eigen::MatrixXd>(a, Eigen::ComputeFullV).matrixV().col(3);
  Eigen::Vector3d x = h.head<3>() / h(3);
  auto residuals = [&](const Eigen::Vector3d& point, Eigen::MatrixXd* jacobian) {
    Eigen::VectorXd r(2 * n);
    if (jacobian) jacobian->resize(2 * n, 3);
    for (int i = 0; i < n; ++i) {
      const io::Camera& c = cameras[i].camera;
      const Eigen::Vector3d q = cameras[i].cam_from_world * point;
      r(2 * i) = c.fx() * q.x() / q.z() + c.cx() - pixels[i].x();
      r(2 * i + 1) = c.fy() * q.y() / q.z() + c.cy() - pixels[i].y();
      if (jacobian) {
        const Eigen::Matrix3d rot = cameras[i].cam_from_world.linear();
        Eigen::Matrix<double, 2, 3> dq;
        dq << c.fx() / q.z(), 0, -c.fx() * q.x() / (q.z() * q.z()), 0, c.fy() / q.z(), -c.fy() * q.y() / (q.z() * q.z());
        jacobian->middleRows<2>(2 * i) = dq * rot;
      }
    }
    return r;
  };
  for (int iteration = 0; iteration < 10; ++iteration) {
    Eigen::MatrixXd j;
    const Eigen::VectorXd r = residuals(x, &j);
    const Eigen::Vector3d step = (j.transpose() * j).ldlt().solve(-j.transpose() * r);
    x += step;
    if (step.norm() < 1e-12 * (1.0 + x.norm())) break;
  }
  if (rms_px) *rms_px = std::sqrt(residuals(x, nullptr).squaredNorm() / n);
  return x;
}

MarkerScale ScaleFromMarker(const std::vector<MarkerObservation>& observations,
                            const std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>>& cameras,
                            const MarkerOptions& options, const std::string& what) {
  CheckOptions(options);
  std::map<int, int> views_per_id;
  for (const MarkerObservation& o : observations) ++views_per_id[o.id];
  MarkerScale result;
  result.id = options.id;
  if (result.id < 0) {
    int best = 0;
    for (const auto& [id, count] : views_per_id)
      if (count > best) best = count, result.id = id;
  }
  std::vector<const MarkerObservation*> used;
  std::vector<bool> seen(cameras.size(), false);
  for (const MarkerObservation& o : observations) {
    if (o.id != result.id || o.view < 0 || o.view >= static_cast<int>(cameras.size()) || seen[o.view]) continue;
    seen[o.view] = true;  // a marker id twice in one view is ambiguous: first one only
    used.push_back(&o);
  }
  result.views = static_cast<int>(used.size());
  if (result.views < options.min_views) {
    std::string found;
    for (const auto& [id, count] : views_per_id) found += (found.empty() ? "" : ", ") + std::to_string(id) + " in " + std::to_string(count);
    throw DataError(what, "ArUco marker " + (options.id >= 0 ? "id " + std::to_string(options.id) + " " : std::string()) +
                              "(" + options.dictionary + ") found in " + std::to_string(result.views) + " of " +
                              std::to_string(cameras.size()) + " views, need " + std::to_string(options.min_views) +
                              (found.empty() ? std::string(" (no marker of this dictionary at all)") : " (ids found: " + found + " views)") +
                              "; check --marker-dict and --marker-id, print the marker larger, or give --object-height instead");
  }
  double squared_error = 0;
  for (int k = 0; k < 4; ++k) {
    std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>> cams;
    std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>> pixels;
    for (const MarkerObservation* o : used) {
      cams.push_back(cameras[o->view]);
      pixels.push_back(o->corners[k]);
    }
    double rms = 0;
    result.corners[k] = TriangulatePoint(cams, pixels, &rms);
    squared_error += rms * rms;
  }
  result.reprojection_rms_px = std::sqrt(squared_error / 4);
  double sum = 0, lo = 1e300, hi = 0;
  for (int k = 0; k < 4; ++k) {
    result.sides[k] = (result.corners[(k + 1) % 4] - result.corners[k]).norm();
    sum += result.sides[k];
    lo = std::min(lo, result.sides[k]);
    hi = std::max(hi, result.sides[k]);
  }
  result.side_model = sum / 4;
  result.side_spread = (hi - lo) / result.side_model;
  result.diagonal_ratio = 0.5 * ((result.corners[2] - result.corners[0]).norm() + (result.corners[3] - result.corners[1]).norm()) /
                          result.side_model;
  if (!(result.side_model > 0)) throw DataError(what, "the marker's corners triangulate to one point");
  result.scale = options.length_m / result.side_model;
  return result;
}

}  // namespace pugs::capture
