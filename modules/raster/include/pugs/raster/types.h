// Plain-data types of the CPU Gaussian rasterizer. No Eigen or PCL here on purpose: these
// headers are included by the wide-SIMD kernel translation units (see deps.md section 10).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace pugs::raster {

/// \brief Pinhole camera in OpenCV axes (X right, Y down, Z forward), COLMAP pixel convention:
/// integer pixel (i, j) has its centre at continuous image coordinates (i + 0.5, j + 0.5) and a
/// camera point (x, y, z) projects to u = fx * x / z + cx, v = fy * y / z + cy.
struct RasterCamera {
  int width = 0;
  int height = 0;
  float fx = 0.f, fy = 0.f, cx = 0.f, cy = 0.f;
  /// Row-major rotation of cam_from_world.
  float R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  /// Translation of cam_from_world.
  float t[3] = {0, 0, 0};
  float near_plane = 0.01f;
  float far_plane = 1e4f;

  /// \brief True when sizes are non-negative, focal lengths positive and everything finite.
  bool Check() const;
};

/// Number of SH coefficients per channel beyond the DC term for degree 3.
constexpr int kShRestPerChannel = 15;
constexpr int kShRestSize = 3 * kShRestPerChannel;

/// \brief Gaussians as structure-of-arrays (one array per attribute, N entries each).
///
/// Layouts per Gaussian i: positions[3i..3i+2] (world x, y, z); log_scales[3i..] (log of the
/// standard deviations); rotations[4i..] (w, x, y, z, need not be normalised); opacity_logits[i]
/// (opacity = sigmoid); sh_dc[3i + c]; sh_rest[45i + c * 15 + (k - 1)] for SH coefficient
/// k = 1..15 of channel c (INRIA 3DGS PLY order), may be empty when sh_degree == 0;
/// features[D i + d], D = feature_dim, may be empty when feature_dim == 0.
template <typename T>
struct BasicGaussians {
  int sh_degree = 0;    ///< Active SH degree, 0..3.
  int feature_dim = 0;  ///< D of the feature channel (0 = none).
  std::vector<T> positions, log_scales, rotations, opacity_logits, sh_dc, sh_rest, features;

  size_t size() const { return opacity_logits.size(); }
  /// \brief Resizes every array for n Gaussians (sh_rest always gets 45 per Gaussian).
  void Resize(size_t n);
  /// \brief True when all array sizes agree with size(), sh_degree and feature_dim.
  bool Check() const;
};
using Gaussians = BasicGaussians<float>;

/// \brief Which images Forward renders and with what background.
struct RenderOptions {
  bool rgb = true;
  bool alpha = false;                     ///< Accumulated opacity sum_i T_i alpha_i.
  bool depth = false;                     ///< Alpha-blended camera z (not normalised by alpha).
  bool normal = false;                    ///< PGSR: alpha-blended camera-space normal (not renormalised).
  bool plane_distance = false;            ///< PGSR: alpha-blended |n . mu_cam|.
  bool plane_depth = false;               ///< PGSR unbiased depth D / -(N . r + 1e-8).
  bool features = false;                  ///< D-channel feature image (background 0).
  /// Median depth: camera z of the Gaussian at which the pixel's transmittance first falls to
  /// 0.5 or below (accumulated opacity reaches 0.5; the ray's median termination, as in 2DGS
  /// and gsplat); 0 where it never does. A discrete choice, so forward only: Backward refuses
  /// a gradient on it.
  bool median_depth = false;
  /// Track PGSR's out_observe for the next Backward (GaussianGradients::observed). Off by
  /// default: it costs 5-7 % of the forward blend; the trainer asks for it only while it
  /// densifies.
  bool observed = false;
  /// Sum |dL/d(mean2d)| pixel by pixel in the next Backward (GaussianGradients::mean2d_abs,
  /// AbsGS's densification statistic). The only gradient that cannot be summed per tile row:
  /// without it the backward blend does about a fifth less work. A trainer needs it only
  /// while it densifies.
  bool abs_mean2d = true;
  float background[3] = {0.f, 0.f, 0.f};  ///< RGB background colour.

  bool Check() const;
};

/// \brief Rendered images, planar (channel-major): image[c * H * W + y * W + x]. Vectors of
/// outputs that were not requested are left empty. The same struct carries dL/d(image) into
/// Backward, where an empty vector means "no gradient on this output".
template <typename T>
struct BasicRenderImages {
  int width = 0, height = 0, feature_dim = 0;
  std::vector<T> rgb;             ///< 3 planes.
  std::vector<T> alpha;           ///< 1 plane.
  std::vector<T> depth;           ///< 1 plane.
  std::vector<T> normal;          ///< 3 planes.
  std::vector<T> plane_distance;  ///< 1 plane.
  std::vector<T> plane_depth;     ///< 1 plane.
  std::vector<T> features;        ///< feature_dim planes.
  std::vector<T> median_depth;    ///< 1 plane (no gradient: must stay empty in Backward).
};
using RenderImages = BasicRenderImages<float>;

/// \brief Gradients of the loss w.r.t. all Gaussian parameters (same layouts as the parameters,
/// overwritten by each Backward) plus densification statistics of that view.
template <typename T>
struct BasicGaussianGradients {
  BasicGaussians<T> params;
  /// dL/d(projected mean) in pixels, 2 per Gaussian. 3DGS's "viewspace" (NDC) gradient is
  /// this times (W / 2, H / 2).
  std::vector<T> mean2d;
  /// AbsGS: per Gaussian, sum over pixels of |dL/d(mean2d)| per pixel, 2 per Gaussian. Empty
  /// unless the forward pass had RenderOptions::abs_mean2d.
  std::vector<T> mean2d_abs;
  /// Screen radius in pixels of each Gaussian in the last forward (0 = not visible).
  std::vector<int> radii;
  /// PGSR's out_observe > 0: 1 when the Gaussian contributed (alpha >= 1/255) to at least one
  /// pixel while the transmittance in front of it was above 0.5, else 0. A Gaussian hidden
  /// behind opaque ones has radii > 0 but observed == 0. Empty unless the forward pass had
  /// RenderOptions::observed.
  std::vector<uint8_t> observed;
};
using GaussianGradients = BasicGaussianGradients<float>;

/// \brief Blend weights of chosen pixels (BasicRasterizer::PixelWeights): the contributors of
/// pixel j are gaussian[begin[j] .. begin[j + 1]), front to back, with weights T_i alpha_i.
template <typename T>
struct BasicPixelWeights {
  std::vector<uint32_t> begin;     ///< Pixels + 1 offsets into gaussian / weight.
  std::vector<uint32_t> gaussian;  ///< Index of the contributing Gaussian.
  std::vector<T> weight;           ///< Its weight T_i alpha_i in that pixel.
  std::vector<T> transmittance;    ///< Per pixel, the final transmittance (1 - accumulated alpha).
};
using PixelWeights = BasicPixelWeights<float>;

/// \brief Counters of the last Forward (for logging and benchmarks).
struct RenderStats {
  size_t num_visible = 0;               ///< Gaussians that reach at least one tile.
  size_t num_invalid = 0;               ///< Gaussians skipped for NaN/Inf parameters.
  size_t num_pairs = 0;                 ///< Gaussian-tile pairs.
  size_t num_forward_evaluations = 0;   ///< Gaussian-pixel evaluations in Forward.
  size_t num_backward_evaluations = 0;  ///< Gaussian-pixel evaluations in Backward.
  // Wall times of the stages of the last Forward / Backward, milliseconds.
  double preprocess_ms = 0, binning_ms = 0, forward_blend_ms = 0;
  double backward_blend_ms = 0, backward_gaussian_ms = 0;
};

/// \brief Outcome of an operation: ok() or an explanation.
struct RasterStatus {
  std::string message;
  bool ok() const { return message.empty(); }
  static RasterStatus Ok() { return {}; }
  static RasterStatus Error(std::string m) { return {std::move(m)}; }
};

}  // namespace pugs::raster
