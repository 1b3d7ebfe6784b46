/// \file marker.h
/// \brief Metric scale from a printed ArUco marker: the marker's four corners are detected in
/// every undistorted view (OpenCV contrib aruco, sub-pixel corner refinement), triangulated
/// with the reconstruction's cameras (linear multi-view DLT, then Gauss-Newton on the
/// reprojection error), and the mean of the four side lengths in model units is compared with
/// the printed side length the user gives.
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <opencv2/core.hpp>

#include <array>
#include <string>
#include <vector>

#include "pugs/core/conventions.h"
#include "pugs/core/options.h"
#include "pugs/io/camera.h"

namespace pugs::capture {

struct MarkerOptions {
  double length_m = 0.0;                 ///< Side of the printed black square, metres (0 = no marker).
  std::string dictionary = "DICT_4X4_50";  ///< OpenCV predefined dictionary name.
  int id = -1;                           ///< Marker id to use; -1 = the id seen in most views.
  int min_views = 3;                     ///< Views the marker must be found in.
  bool Check() const {
    PUGS_CHECK_OPTION_GE(length_m, 0.0);
    PUGS_CHECK_OPTION_GE(min_views, 2);
    PUGS_CHECK_OPTION_GE(id, -1);
    return true;
  }
};

/// \brief OpenCV's predefined dictionary id for a name such as "DICT_4X4_50" or
/// "DICT_ARUCO_ORIGINAL"; -1 for an unknown name.
int ArucoDictionaryId(const std::string& name);

/// \brief One detected marker in one view; corners in pugs pixel coordinates (pixel centres at
/// +0.5), in ArUco's order (top-left, top-right, bottom-right, bottom-left of the marker).
struct MarkerObservation {
  int view = 0;  ///< Index of the view it was found in.
  int id = 0;
  std::array<Eigen::Vector2d, 4> corners;
};

/// \brief Detects the markers of `dictionary` in an 8-bit BGR or grey image.
std::vector<MarkerObservation> DetectMarkers(const cv::Mat& image, const std::string& dictionary, int view);

/// \brief A posed pinhole view for triangulation.
struct PosedCamera {
  io::Camera camera;  ///< Pinhole intrinsics.
  Rigid3d cam_from_world = Rigid3d::Identity();
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

/// \brief Triangulates one point seen at `pixels[i]` by `cameras[i]` (at least two): linear DLT,
/// then Gauss-Newton refinement of the reprojection error. `rms_px` (optional) receives the RMS
/// reprojection error.
Eigen::Vector3d TriangulatePoint(const std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>>& cameras,
                                 const std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>>& pixels,
                                 double* rms_px = nullptr);

struct MarkerScale {
  int id = -1;
  int views = 0;                           ///< Views the marker was found in.
  std::array<Eigen::Vector3d, 4> corners;  ///< Triangulated, model units.
  std::array<double, 4> sides{};           ///< Side lengths, model units.
  double side_model = 0.0;                 ///< Mean side, model units.
  double side_spread = 0.0;                ///< (max - min) / mean of the four sides.
  double diagonal_ratio = 0.0;             ///< Mean diagonal / mean side (sqrt 2 for a square).
  double reprojection_rms_px = 0.0;
  double scale = 0.0;                      ///< Metres per model unit: length_m / side_model.
};

/// \brief Scale from the observations of all views (`cameras` indexed by MarkerObservation::view).
/// Throws DataError (naming `what`, e.g. the image folder) when the marker is found in fewer
/// than `min_views` views.
MarkerScale ScaleFromMarker(const std::vector<MarkerObservation>& observations,
                            const std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>>& cameras,
                            const MarkerOptions& options, const std::string& what);

}  // namespace pugs::capture
