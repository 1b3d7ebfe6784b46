/// \file segmentation.h
/// \brief Parts from region features: k-means++ on the L2-normalised Gaussian features with
/// the scaled centres appended (or on the centres alone, the baseline), the number of parts
/// chosen by the silhouette when not given; clusters of one chromatic colour (and, optionally,
/// of close CIELAB colour) merged; then an optional majority vote over each Gaussian's nearest
/// neighbours in space.
/// Deterministic for a given seed.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "pugs/core/gaussian_point.h"

namespace pugs::region {

struct SegmentOptions {
  int clusters = 0;                ///< Number of parts; 0 = choose by the silhouette.
  int min_clusters = 2;            ///< Range searched when clusters = 0.
  int max_clusters = 8;
  bool position_only = false;      ///< Cluster the centres (x, y, z) instead of the features.
  /// Feature clustering also sees each centre, scaled so that the robust diagonal (1st-99th
  /// percentile box) of the fitted centres is this long; 0 = features alone. Unit features
  /// differ by at most 2, so at 1.5 the object's extent weighs about as much as the features:
  /// a region that the masks blur onto a neighbouring part (a pan's handle region spilling onto
  /// its body) is split where it is far from the rest. 1.5 was chosen on the samples
  /// (docs/region.md).
  double position_weight = 1.5;
  double fit_min_opacity = 0.5;    ///< Clusters are fitted on these Gaussians; all are then labelled.
  int silhouette_samples = 2000;   ///< Random Gaussians the silhouette is computed on.
  int restarts = 4;                ///< k-means++ seeds tried; the lowest inertia wins.
  int max_iterations = 100;        ///< Lloyd iterations per seed.
  int vote_neighbours = 0;         ///< Majority vote over this many nearest centres (0 = off).
  /// Merge parts of one chromatic colour that differ only in brightness: their mean
  /// chromaticities (each Gaussian's linear rgb / (r + g + b), averaged) closer than this,
  /// closest pair first (0 = off). Shading scales a diffuse surface's linear colour and keeps
  /// its chromaticity, so a surface that the masks split by shading (a stool's lit seat top and
  /// its darker rim) is one part again; two materials of one hue that differ only in lightness
  /// are merged too. 0.04 was chosen on the samples (the stool seat's shading regions lie 0.02
  /// apart; docs/region.md).
  double merge_chromaticity = 0.04;
  /// Only parts at least this saturated (1 - 3 x the smallest mean chromaticity, as in HSI) take part
  /// in the chromaticity merge: greys and blacks all share one chromaticity, which says nothing
  /// about their material (a pan's black steel body and its black plastic handle).
  double merge_min_saturation = 0.1;
  /// Merge parts whose mean base colours (CIELAB, D65) are closer than this Delta E (CIE76),
  /// closest pair first (0 = off). Regions are what the masks separate (each leg of a stool is
  /// its own region); merging same-looking regions gives material parts.
  double merge_colour = 0.0;
  std::uint64_t seed = 1;
  bool Check() const;
};

struct Segmentation {
  std::vector<int> labels;   ///< Part per Gaussian, 0..clusters-1, largest part first.
  int clusters = 0;
  std::vector<int> counts;   ///< Gaussians per part.
  std::vector<std::pair<int, double>> silhouette;  ///< (k, mean silhouette) of each k tried.
  int fitted = 0;            ///< Gaussians the clusters were fitted on.
  int regions = 0;           ///< Clusters before the colour merges (= clusters without them).
};

/// \brief Segments a cloud into parts. Throws DataError for an empty cloud, or (features) when no
/// Gaussian has a non-zero feature; OptionError for more clusters than fitted Gaussians.
Segmentation SegmentGaussians(const GaussianCloud& cloud, const SegmentOptions& options);

/// \brief k-means++ (Arthur and Vassilvitskii) with Lloyd iterations on row-major points
/// (n x dim); returns a label per point and, optionally, the centroids (k x dim) and inertia.
std::vector<int> KMeans(const std::vector<float>& points, int dim, int k, int restarts, int max_iterations,
                        std::uint64_t seed, std::vector<float>* centroids = nullptr, double* inertia = nullptr);

/// \brief Linear RGB of an sRGB colour in [0, 1] (IEC 61966-2-1; clamped to [0, 1]).
Eigen::Vector3d SrgbToLinear(const Eigen::Vector3d& rgb);

/// \brief CIELAB (D65) of an sRGB colour in [0, 1].
Eigen::Vector3d SrgbToLab(const Eigen::Vector3d& rgb);

/// \brief Mean silhouette (Rousseeuw 1987) of a labelling, Euclidean distance, over all points.
double MeanSilhouette(const std::vector<float>& points, int dim, const std::vector<int>& labels);

}  // namespace pugs::region
