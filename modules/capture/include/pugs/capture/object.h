/// \file object.h
/// \brief Object masks without a learned segmenter, for captures where the object stands on a
/// table and the cameras look at it:
/// 1. the point the cameras look at: the least-squares intersection of their optical axes;
/// 2. the table: a RANSAC plane through the sparse points (PCL SACSegmentation), oriented
///    towards the cameras, near that point;
/// 3. the object's sparse points: above the table, near the vertical through that point, with
///    a robust radius and height; they bound a cylinder in the table's frame;
/// 4. per view, GrabCut seeded from the projected cylinder (outside = background), the
///    projected convex hull of the object points (probable foreground), the object points the
///    view observes (foreground) and the table/background points it observes (background);
/// 5. multi-view consistency: a visual hull carved from the GrabCut masks inside the cylinder,
///    above the table (a voxel stays if at most `hull_tolerance` of the views that see it
///    disagree); each view's mask is its GrabCut mask inside the hull's silhouette, with the
///    hull's silhouette interior (eroded by two voxels) filled in where GrabCut missed it.
/// All lengths are in the reconstruction's units, given relative to the median camera distance.
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "pugs/capture/marker.h"
#include "pugs/core/options.h"

namespace pugs::capture {

struct ObjectOptions {
  double plane_threshold = 0.01;  ///< RANSAC inlier distance, fraction of the median camera distance D.
  double min_height = 0.02;       ///< Object points lie at least this far above the table (fraction of D).
  double search_radius = 0.5;     ///< Object points lie this close to the cameras' target's vertical (fraction of D).
  int grabcut_iterations = 5;
  int grabcut_max_size = 640;     ///< GrabCut runs on images downscaled to this longer side.
  int hull_resolution = 96;       ///< Visual hull voxels along the cylinder's longest side.
  double hull_tolerance = 0.1;    ///< Fraction of the views seeing a voxel that may call it background.
  int min_object_points = 10;
  bool Check() const {
    PUGS_CHECK_OPTION_GT(plane_threshold, 0.0);
    PUGS_CHECK_OPTION_GT(min_height, 0.0);
    PUGS_CHECK_OPTION_GT(search_radius, 0.0);
    PUGS_CHECK_OPTION_GE(grabcut_iterations, 1);
    PUGS_CHECK_OPTION_GE(grabcut_max_size, 64);
    PUGS_CHECK_OPTION_GE(hull_resolution, 8);
    PUGS_CHECK_OPTION_LE(hull_resolution, 512);
    PUGS_CHECK_OPTION_GE(hull_tolerance, 0.0);
    PUGS_CHECK_OPTION_LT(hull_tolerance, 0.5);
    PUGS_CHECK_OPTION_GE(min_object_points, 3);
    return true;
  }
};

/// \brief A view for object extraction: undistorted BGR image, pinhole camera and pose, and the
/// sparse points it observes (pixel, point id).
struct CaptureView {
  std::string name;
  PosedCamera posed;
  cv::Mat image;  ///< 8-bit BGR, the camera's size.
  std::vector<std::pair<Eigen::Vector2d, std::uint64_t>> observations;
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

using PointMap = std::map<std::uint64_t, Eigen::Vector3d, std::less<std::uint64_t>,
                          Eigen::aligned_allocator<std::pair<const std::uint64_t, Eigen::Vector3d>>>;

/// \brief A plane n.x + d = 0 with |n| = 1.
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;
  int inliers = 0;
  double SignedDistance(const Eigen::Vector3d& x) const { return normal.dot(x) + offset; }
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

/// \brief Least-squares point nearest to all the cameras' optical axes (the point they look at).
Eigen::Vector3d OpticalAxesIntersection(const std::vector<Rigid3d, Eigen::aligned_allocator<Rigid3d>>& cam_from_world);

/// \brief The dominant plane through `points` (PCL SACSegmentation, RANSAC, SACMODEL_PLANE,
/// inlier distance `threshold`) among those passing within `max_distance` of `near`: planes
/// farther away (walls) are removed and the search repeated, up to `attempts` times. Returns
/// false when no plane with at least 3 % of the points (and 10) is found.
bool FitPlaneNear(const std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>& points, double threshold,
                  const Eigen::Vector3d& near, double max_distance, int attempts, Plane* plane);

struct ViewMaskStats {
  std::string name;
  int foreground_seeds = 0;  ///< Observed object points used as sure foreground.
  int background_seeds = 0;  ///< Observed table/background points used as sure background.
  double grabcut_fraction = 0.0;  ///< Image fraction GrabCut called object.
  double mask_fraction = 0.0;     ///< Image fraction of the final mask.
  double hull_iou = 0.0;          ///< IoU of the GrabCut mask and the hull's silhouette.
};

struct ObjectExtraction {
  Eigen::Vector3d axes_point = Eigen::Vector3d::Zero();  ///< Optical axes' intersection.
  double camera_distance = 0.0;   ///< Median camera distance D to axes_point.
  Plane table;                    ///< Normal towards the cameras.
  Eigen::Vector3d base_centre = Eigen::Vector3d::Zero();  ///< Object's foot point on the table.
  Eigen::Matrix3d table_from_world = Eigen::Matrix3d::Identity();  ///< Rows e1, e2, normal.
  double radius = 0.0;            ///< Bounding cylinder, model units.
  double height = 0.0;
  int object_points = 0;
  double voxel_size = 0.0;
  int hull_voxels = 0;
  double hull_height = 0.0;       ///< Top of the visual hull above the table, model units.
  double hull_width = 0.0;        ///< Hull footprint along its major horizontal axis, model units.
  double hull_depth = 0.0;        ///< ... along the minor axis.
  std::vector<cv::Mat> masks;     ///< Per view, 8-bit 0/255, the view's size.
  std::vector<ViewMaskStats> stats;
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

/// \brief Runs steps 1-5. Throws DataError (naming `what`) when no table plane is found or too
/// few sparse points lie on the object.
ObjectExtraction ExtractObject(const std::vector<CaptureView, Eigen::aligned_allocator<CaptureView>>& views,
                               const PointMap& points, const ObjectOptions& options, const std::string& what);

/// \brief Intersection over union of two 8-bit masks (non-zero = inside); 1 when both are empty.
double MaskIou(const cv::Mat& a, const cv::Mat& b);

}  // namespace pugs::capture
