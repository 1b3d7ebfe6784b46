/// \file losses.h
/// \brief The geometry-aware regularisers of PUGS training (reference-pipeline.md 1.2 and 8):
/// the PGSR single-view depth-normal loss with its edge weight, and the 0/1 ("sparse") loss,
/// each with its exact gradient. Planar images, img[c * H * W + y * W + x].
#pragma once

#include <cstddef>
#include <vector>

namespace pugs::reconstruct {

/// \brief Which formula the edge weight of the depth-normal loss uses.
enum class EdgeWeightForm {
  kCode,   ///< Reference code: (1 - g)^p after a 5x5 erosion; flat regions ~1, edges ~0.
  kPaper,  ///< Paper's text: g^p (the opposite sense; kept for ablations).
};

/// \brief Per-pixel weight of the depth-normal loss from the ground-truth image (3 planes):
/// g = max over x/y of the channel-mean absolute central difference (2-pixel span), min-max
/// normalised to [0, 1], border set to 1; then (1 - g) eroded with an erosion x erosion min
/// filter (reflect padding) and raised to `exponent` (kCode), or g^exponent (kPaper).
std::vector<float> EdgeAwareWeight(const float* rgb, int width, int height, int exponent = 5,
                                   int erosion = 5, EdgeWeightForm form = EdgeWeightForm::kCode);

/// \brief Intrinsics used to back-project the plane depth (same rays as the rasterizer:
/// through pixel centres, r = ((x + 0.5 - cx) / fx, (y + 0.5 - cy) / fy, 1)).
struct BackProjection {
  double fx = 1, fy = 1, cx = 0, cy = 0;
};

/// \brief Normal of the depth map: P = Z r per pixel, N_d = normalise((P[x+1] - P[x-1]) x
/// (P[y-1] - P[y+1])), zero on the 1-pixel border (camera axes, faces the camera).
template <typename T>
void DepthNormals(const T* depth, int width, int height, const BackProjection& rays, T* normals);

/// \brief PGSR single-view loss L = mean_p w(p) sum_c |N_d(p)_c alpha(p) - N(p)_c| with N_d
/// from `plane_depth` (DepthNormals) and `alpha` treated as a constant (detached). Writes
/// dL/d(plane_depth) and dL/d(normal) when the pointers are not null (overwritten).
template <typename T>
T DepthNormalLoss(const T* plane_depth, const T* normal, const T* alpha, const float* weight,
                  int width, int height, const BackProjection& rays, T* grad_plane_depth,
                  T* grad_normal);

/// \brief 0/1 loss of the reference code: mean over n values of log(a) + log(1 - a), a clamped
/// to [eps, 1 - eps] (zero gradient where clamped). Writes dL/da when grad is not null.
template <typename T>
T ZeroOneLoss(const T* values, size_t n, T eps, T* grad);

/// \brief Paper form of the 0/1 loss, on per-Gaussian opacities sigmoid(logit): the same
/// mean of log(o) + log(1 - o) over Gaussians; writes dL/d(logit).
template <typename T>
T ZeroOneOpacityLoss(const T* opacity_logits, size_t n, T eps, T* grad_logits);

}  // namespace pugs::reconstruct
