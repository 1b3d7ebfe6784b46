/// \file classic.h
/// \brief The offline mask provider: SLICO superpixels (OpenCV ximgproc) inside the object's
/// alpha mask, merged hierarchically by the colour contrast along their shared boundary and the
/// difference of their mean colours (CIE Lab). The merge hierarchy is cut at several thresholds,
/// coarse to fine; every region of a cut (not seen at a coarser cut) becomes one mask, so the
/// masks are nested, part-like regions at several scales (docs/masks.md).
#pragma once

#include <opencv2/core.hpp>

#include <vector>

#include "pugs/masks/mask_set.h"

namespace pugs::masks {

struct ClassicOptions {
  /// Object pixels: alpha >= this (alpha in [0, 1]); masks never leave them.
  double alpha_threshold = 0.5;
  /// SLICO superpixel size in pixels (the finest possible region).
  int superpixel_size = 8;
  /// Gaussian blur of the Lab image before measuring contrast (pixels; 0 = none).
  double blur_sigma = 0.0;
  /// Merge thresholds in Lab units, one per level; sorted coarse (largest) to fine on use.
  std::vector<double> levels = {24.0, 12.0, 6.0};
  /// Weight of the mean-colour difference against the boundary contrast in the merge cost.
  double colour_weight = 1.0;
  /// Weight of the difference of the regions' lightness spreads (std of L: texture, shading).
  double texture_weight = 1.0;
  /// Regions smaller than this (pixels) are merged into their most similar neighbour first and
  /// never written as masks.
  int min_area = 32;
  /// superpixel_size and min_area are for images of this longer side (the samples' 256); on a
  /// larger image they grow with it (the size linearly, the area with its square), so that the
  /// number of masks per image, and their memory, do not grow with the resolution (an 800x800
  /// view gives 2,000 masks at 8 px superpixels). 0 = never scale.
  int reference_side = 256;
  /// Also write the whole object (alpha mask) as one mask at level 0; levels then start at 1.
  bool object_mask = false;
  bool Check() const;
};

/// \brief Part-like masks of one image. `rgb`: CV_32FC3 RGB in [0, 1]; `alpha`: CV_32FC1 in
/// [0, 1] or empty (whole image is the object). Masks come out coarse level first.
std::vector<Mask> ClassicMasks(const cv::Mat& rgb, const cv::Mat& alpha, const ClassicOptions& options);

}  // namespace pugs::masks
