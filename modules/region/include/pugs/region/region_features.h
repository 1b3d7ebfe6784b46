/// \file region_features.h
/// \brief Region-aware feature training (PUGS stage 3, reference-pipeline.md sections 1.4-1.5):
/// the 32-d feature of every Gaussian is trained with geometry frozen, by rendering feature
/// images with the CPU rasterizer and back-propagating the contrastive loss of
/// contrastive_loss.h through it.
///
/// \code
///   std::vector<pugs::region::FeatureView> views = pugs::region::MatchMasksToViews(scene, "out/masks");
///   pugs::region::RegionFeatureReport report;
///   pugs::GaussianCloud trained = pugs::region::TrainRegionFeatures(cloud, views, options, &report);
/// \endcode
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"
#include "pugs/io/scene.h"
#include "pugs/masks/mask_set.h"
#include "pugs/raster/types.h"
#include "pugs/region/contrastive_loss.h"

namespace pugs::region {

/// \brief A binary mask of an image kept as the crop of its tight box, so that a view's
/// hundreds of masks cost their boxes rather than hundreds of full images (a 100-view scene at
/// 800x800 with 300 masks per view is 19 GB as full masks; the NeRF-synthetic lego's whole
/// region stage peaks at 768 MB with crops).
struct ViewMask {
  int image_width = 0, image_height = 0;  ///< Size of the image the mask belongs to.
  cv::Rect box;                           ///< Tight box of the inside pixels; empty when none.
  cv::Mat1b pixels;                       ///< box.height x box.width, non-zero inside.

  /// \brief The crop of a full-image mask (any non-zero value is inside).
  static ViewMask FromFull(const cv::Mat1b& full);
  bool Contains(int x, int y) const {
    return box.contains(cv::Point(x, y)) && pixels(y - box.y, x - box.x) != 0;
  }
  int Area() const { return pixels.empty() ? 0 : cv::countNonZero(pixels); }
  /// \brief The mask as a full image (255 inside, 0 outside).
  cv::Mat1b Full() const;
};

/// \brief One posed view with its masks (each of an image camera.width x camera.height).
struct FeatureView {
  std::string name;
  raster::RasterCamera camera;
  std::vector<ViewMask> masks;
};

/// \brief Pairs each scene view with its mask set by image file name. Views without a mask
/// set are left out (with a warning). Throws DataError for an empty mask list, a mask set
/// naming no view, or masks whose size differs from their view's image (naming both sizes).
std::vector<FeatureView> MatchMasksToViews(const io::Scene& scene, const std::vector<masks::MaskSet>& sets,
                                           const std::string& masks_dir);

/// \brief The same, reading `masks_dir` (masks::ReadMaskSets, with its checks) one set at a
/// time and cropping each mask as it comes, so that the full-size masks are never all in memory.
std::vector<FeatureView> MatchMasksToViews(const io::Scene& scene, const std::string& masks_dir);

struct RegionFeatureOptions {
  ContrastiveLossOptions loss;
  int iterations = 300;             ///< One view per iteration (reference: 10000; see docs/region.md).
  int pixels_per_iteration = 500;   ///< Sampled mask-covered pixels per iteration (reference ~1000).
  int random_scales = 8;            ///< SAGA: random mask scales per iteration (+ smallest + above max).
  double learning_rate = 2.5e-3;    ///< Adam, features and scale gate (reference 2.5e-3).
  int neighbours = 16;              ///< k of the kNN smoothing (reference 16; 1 = none).
  int dropout_neighbours = 8;       ///< Random neighbours averaged per iteration (reference 8).
  double init_std = 0.01;           ///< Initial features ~ N(0, init_std^2) (reference 0.01).
  int min_mask_points = 10;         ///< Masks with fewer valid depth pixels (after erosion) are unused.
  double min_alpha = 0.5;           ///< Pixels with rendered alpha below this have no depth.
  double time_limit_s = 0;          ///< Stop training after this many seconds (0 = none).
  int num_threads = 0;              ///< Rasterizer threads (0 = all).
  std::uint64_t seed = 1;
  bool Check() const;
};

/// \brief What a training run did (written to region_features.json by the app).
struct RegionFeatureReport {
  int views = 0;
  int masks_total = 0;
  int masks_used = 0;            ///< With a valid 3D scale.
  std::vector<double> mask_scale_quantiles;  ///< Scales (m) at 0, 0.25, 0.5, 0.75, 1.
  int iterations_done = 0;
  bool stopped_by_time = false;
  std::vector<float> loss, pair_loss, norm_loss;  ///< Per iteration.
  std::vector<float> gate_weight, gate_bias;      ///< Trained SAGA scale gate.
  double setup_s = 0, train_s = 0, finalize_s = 0;
  double render_ms = 0, loss_ms = 0, backward_ms = 0, smoothing_ms = 0;  ///< Totals over training.
};

/// \brief Trains the features of `cloud` (geometry untouched) and returns the cloud with `feat`
/// set to the reference's saved form: the mean of the L2-normalised trained features of the
/// `neighbours` nearest Gaussians (norm <= 1). Throws DataError when no view has a usable mask.
GaussianCloud TrainRegionFeatures(const GaussianCloud& cloud, const std::vector<FeatureView>& views,
                                  const RegionFeatureOptions& options, RegionFeatureReport* report = nullptr);

/// \brief 3D scale of each mask (reference get_scale): the mask is eroded (3x3 count >= 5), its
/// pixels with alpha >= min_alpha are back-projected with depth / alpha, and the scale is
/// |2 std(points)|; NaN for masks with fewer than min_points such pixels. `depth` and `alpha`
/// are rendered images of `camera` (row-major).
std::vector<float> MaskScales(const std::vector<ViewMask>& masks, const std::vector<float>& depth,
                              const std::vector<float>& alpha, const raster::RasterCamera& camera,
                              double min_alpha, int min_points);

/// \brief Empirical CDF of fitted values with linear interpolation between order statistics
/// (as scikit-learn's QuantileTransformer with a uniform output): fitted values map to
/// rank / (n - 1); values outside the range clamp to 0 or 1.
class QuantileTransform {
 public:
  explicit QuantileTransform(std::vector<double> values);
  double operator()(double value) const;

 private:
  std::vector<double> sorted_;
};

/// \brief RGB visualisation of feature images: the first three principal components of the
/// Gaussians' features (of those with opacity >= 0.5), each mapped from its 2nd-98th
/// percentile over the Gaussians to [0, 1].
class FeaturePca {
 public:
  explicit FeaturePca(const GaussianCloud& cloud);
  /// \brief Renders `cloud`'s features in `camera` and returns an RGB image (CV_32FC3, RGB
  /// order, [0, 1]) on black where nothing is rendered.
  cv::Mat Render(const GaussianCloud& cloud, const raster::RasterCamera& camera, int num_threads = 0) const;

 private:
  Eigen::Matrix<float, kFeatureDim, 1> mean_;
  Eigen::Matrix<float, 3, kFeatureDim> basis_;
  Eigen::Vector3f lo_, hi_;
};

}  // namespace pugs::region
