/// \file visibility_filter.h
/// \brief VisibilityFilter: the indices of the points one camera sees — in front of it,
/// projecting inside the image (and inside the object mask), and not occluded.
///
/// Two occlusion tests:
/// - OcclusionTest::kRenderedDepth (default): the point's camera z against the surface depth
///   rendered from the Gaussians by our rasterizer (rendered_depth.h), at the pixel that
///   contains its projection: visible if z <= depth + tolerance, or if the pixel holds no
///   rendered surface.
/// - OcclusionTest::kZBuffer: the reference code's test (`PUGS:clip_feature_fusion.py`): a
///   z-buffer of Euclidean camera distances built by splatting the *filtered points
///   themselves* to single pixels, written at the truncated and read at the rounded pixel
///   coordinates, empty pixels 0; visible if distance <= buffer + tolerance. It drops many
///   visible points (a point whose rounded pixel differs from its truncated one and is empty
///   reads 0); ported faithfully to reproduce the reference.
/// - OcclusionTest::kNone: only the frustum (and mask) test.
///
/// Pixel convention: pixel (i, j) covers [i, i+1) x [j, j+1) of the continuous image
/// coordinates of pugs/core/conventions.h (centre at +0.5). The tolerance is absolute
/// (setTolerance) or a fraction of the robust diagonal of the input (setRelativeTolerance;
/// the reference uses 0.02 of the full diagonal).
///
/// \code
///   pugs::filters::VisibilityFilter<pugs::GaussianPoint> visible;
///   visible.setInputCloud(sources);
///   visible.setCamera(view.camera, view.cam_from_world);
///   visible.setMask(image.alpha);                                  // optional
///   visible.setDepthMap(pugs::filters::RenderDepth(*gaussians, view.camera, view.cam_from_world));
///   visible.setTolerance(0.01);
///   pcl::Indices seen;
///   visible.filter(seen);    // chains with pcl::ExtractIndices; setNegative(true) = occluded
/// \endcode
#pragma once

#include <pcl/filters/filter_indices.h>

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "pugs/core/conventions.h"
#include "pugs/core/options.h"
#include "pugs/filters/rendered_depth.h"
#include "pugs/io/camera.h"

namespace pugs::filters {

enum class OcclusionTest { kRenderedDepth, kZBuffer, kNone };

/// \brief "rendered-depth", "zbuffer", "none".
const char* OcclusionTestName(OcclusionTest test);
bool ParseOcclusionTest(const std::string& name, OcclusionTest* test);

struct VisibilityOptions {
  OcclusionTest occlusion = OcclusionTest::kRenderedDepth;
  /// Absolute occlusion tolerance, metres; > 0 overrides relative_tolerance.
  double tolerance = 0.0;
  /// Tolerance as a fraction of the robust diagonal of the input points.
  double relative_tolerance = 0.02;
  /// Lower quantile of the robust box the relative tolerance is measured on.
  double bounds_fraction = 0.01;
  /// A mask pixel counts as object when its value is >= this (alpha in [0,1], or 8-bit/255).
  double mask_threshold = 0.5;

  bool Check() const {
    PUGS_CHECK_OPTION_GE(tolerance, 0.0);
    PUGS_CHECK_OPTION_GE(relative_tolerance, 0.0);
    PUGS_CHECK_OPTION_GE(bounds_fraction, 0.0);
    PUGS_CHECK_OPTION_LT(bounds_fraction, 0.5);
    PUGS_CHECK_OPTION_GE(mask_threshold, 0.0);
    PUGS_CHECK_OPTION_LE(mask_threshold, 1.0);
    return true;
  }
};

/// \brief Indices of the points one camera sees. Throws pugs::OptionError for invalid options
/// or a camera that is not pinhole, and pugs::DataError for a mask or depth map whose size is
/// not the camera's, or rendered-depth mode without a depth map.
template <typename PointT>
class VisibilityFilter : public pcl::FilterIndices<PointT> {
 public:
  using PointCloud = typename pcl::FilterIndices<PointT>::PointCloud;

  explicit VisibilityFilter(bool extract_removed_indices = false)
      : pcl::FilterIndices<PointT>(extract_removed_indices) {
    this->filter_name_ = "VisibilityFilter";
  }

  void setOptions(const VisibilityOptions& options) { options_ = options; }
  const VisibilityOptions& getOptions() const { return options_; }
  /// \brief Pinhole camera and its pose (pugs conventions: OpenCV axes, cam_from_world).
  void setCamera(const io::Camera& camera, const Rigid3d& cam_from_world) {
    camera_ = camera;
    cam_from_world_ = cam_from_world;
    has_camera_ = true;
  }
  /// \brief Object mask of the camera's image (CV_32FC1 alpha in [0,1] or CV_8UC1); empty = none.
  void setMask(const cv::Mat& mask) { mask_ = mask; }
  /// \brief Surface depth for OcclusionTest::kRenderedDepth.
  void setDepthMap(DepthMap depth) { depth_ = std::move(depth); }
  void setOcclusionTest(OcclusionTest test) { options_.occlusion = test; }
  void setTolerance(double metres) { options_.tolerance = metres; }
  void setRelativeTolerance(double fraction) { options_.relative_tolerance = fraction; }
  void setMaskThreshold(double threshold) { options_.mask_threshold = threshold; }
  /// \brief Extra tolerance per input point (indexed like the input cloud, metres), added to
  /// the tolerance of that point; empty = none. See RayStdDev() in rendered_depth.h.
  void setPointTolerances(std::vector<float> extra) { point_tolerances_ = std::move(extra); }
  /// \brief Tolerance used by the last filter() call, metres.
  double getUsedTolerance() const { return used_tolerance_; }

 protected:
  using pcl::FilterIndices<PointT>::input_;
  using pcl::FilterIndices<PointT>::indices_;
  using pcl::FilterIndices<PointT>::negative_;
  using pcl::FilterIndices<PointT>::removed_indices_;
  using pcl::FilterIndices<PointT>::extract_removed_indices_;
  void applyFilter(pcl::Indices& indices) override;

 private:
  VisibilityOptions options_;
  io::Camera camera_;
  Rigid3d cam_from_world_ = Rigid3d::Identity();
  bool has_camera_ = false;
  cv::Mat mask_;
  DepthMap depth_;
  std::vector<float> point_tolerances_;
  double used_tolerance_ = 0.0;
};

}  // namespace pugs::filters
