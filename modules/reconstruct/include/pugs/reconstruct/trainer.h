/// \file trainer.h
/// \brief CPU 3D Gaussian Splatting training with the PUGS/PGSR geometry regularisers:
/// options (reference defaults scaled to a 3000-iteration budget), the training views, and
/// the Trainer that runs one iteration at a time and checkpoints its full state.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "pugs/raster/adam.h"
#include "pugs/raster/image_loss.h"
#include "pugs/raster/rasterizer.h"
#include "pugs/reconstruct/losses.h"

namespace pugs::reconstruct {

/// \brief Training options. Reference values (30k iterations) are in the comments; schedule
/// points are scaled to our default 3000 iterations (see docs/reconstruct.md).
struct TrainOptions {
  int iterations = 3000;  ///< Reference 30000.
  uint64_t seed = 0;
  int threads = 0;  ///< Rasterizer threads (0 = all cores).
  float background[3] = {0, 0, 0};  ///< Reference trains on black.

  // Learning rates (reference values; position ones are multiplied by the scene extent).
  double position_lr_init = 1.6e-4;
  double position_lr_final = 1.6e-6;
  double position_lr_delay_mult = 0.01;
  int position_lr_delay_steps = 0;
  double sh_dc_lr = 2.5e-3;
  double sh_rest_lr = 2.5e-3 / 20;
  double opacity_lr = 0.05;
  double scaling_lr = 5e-3;
  double rotation_lr = 1e-3;

  int max_sh_degree = 3;
  int sh_increase_every = 300;  ///< Reference 1000 (of 30000).
  double ssim_weight = 0.2;

  // Densification (reference: 500 < it < 15000 every 100; reset every 3000).
  int densify_from = 100;
  int densify_until = 1500;
  int densify_every = 25;
  double densify_grad_threshold = 2e-4;      ///< Mean NDC ("view-space") gradient.
  double densify_abs_grad_threshold = 8e-4;  ///< AbsGS.
  double percent_dense = 0.01;               ///< Clone if max scale <= this x extent.
  int abs_split_min_radius = 20;             ///< Pixels; abs-gradient splits need more.
  int abs_split_cap = 50000;                 ///< Abs-gradient splits per step at most.
  /// PGSR ("out_observe"): a view updates a Gaussian's max screen radius (used by the
  /// abs-gradient split and the screen-size pruning) only when the Gaussian contributes to
  /// some pixel while the transmittance in front of it is > 0.5; false = every visible one (3DGS).
  bool radius_from_observed = true;
  double prune_min_opacity = 0.005;
  int prune_max_screen_radius = 20;  ///< Pixels, after the first opacity reset.
  double prune_max_world_scale = 0.1;  ///< x extent, after the first opacity reset.
  int opacity_reset_every = 500;
  double opacity_reset_value = 0.01;
  int max_gaussians = 100000;  ///< Hard cap (reference 6,000,000).
  /// Floater pruning (ours; not in 3DGS or PGSR; off by default: measured in
  /// docs/reconstruct.md): at these iterations (from, then every `every`, up to
  /// densify_until; from = 0: never) every training view renders its expected depth,
  /// and a Gaussian whose centre lies more than `floater_tolerance` x extent in front of the
  /// rendered surface in more than `floater_free_fraction` of the views where it is in view
  /// and not occluded (rendered alpha >= 0.5, inside the view's mask) is removed: it is seen
  /// through from most directions, so it is not surface (docs/reconstruct.md).
  int floater_prune_from = 0;
  int floater_prune_every = 500;
  double floater_tolerance = 0.01;
  double floater_free_fraction = 0.5;
  int floater_min_views = 3;  ///< Views (free + on surface) needed before a Gaussian is judged.

  // Geometry-aware regularisation (reference code forms by default).
  bool geometry_loss = true;
  double geometry_weight = 0.015;
  int geometry_from = 700;  ///< Reference: iteration > 7000.
  EdgeWeightForm edge_weight_form = EdgeWeightForm::kCode;
  int edge_exponent = 5;
  int edge_erosion = 5;
  bool alpha_loss = true;
  double alpha_weight = 1e-3;
  double alpha_eps = 1e-3;
  bool alpha_loss_on_opacities = false;  ///< Paper form: per-Gaussian opacities, not alpha image.

  bool Check() const;
};

/// \brief One training (or held-out) view: camera and ground-truth image composited on the
/// background, planar RGB, plus the alpha mask when the image has one.
struct TrainingView {
  std::string name;
  raster::RasterCamera camera;
  std::vector<float> rgb;    ///< 3 planes, composited on the background.
  std::vector<float> alpha;  ///< 1 plane or empty.
  std::vector<float> edge_weight;  ///< Depth-normal loss weight (filled by the Trainer).
};

/// \brief Loss terms of one iteration.
struct IterationRecord {
  int iteration = 0;
  double loss = 0, l1 = 0, ssim = 0, geometry = 0, zero_one = 0;
  size_t num_gaussians = 0;
  size_t floaters_pruned = 0;  ///< Removed by PruneFloaters in this iteration.
  double ms = 0;
};

/// \brief 1.1 x the largest distance of a camera centre from their mean (3DGS's extent).
double CameraExtent(const std::vector<TrainingView>& views);

/// \brief Initial Gaussians from points (colours in [0, 1]): isotropic scale = sqrt of the
/// mean squared distance to the 3 nearest neighbours, identity rotation, given opacity.
raster::Gaussians InitialGaussians(const std::vector<float>& xyz, const std::vector<float>& rgb,
                                   float opacity);

/// \brief Runs the optimisation. Deterministic given the options (seed, threads), the views and
/// the initial Gaussians; the state saved by SaveCheckpoint is complete, so a run resumed from
/// a checkpoint equals the uninterrupted one bit for bit.
class Trainer {
 public:
  Trainer(const TrainOptions& options, std::vector<TrainingView> views, double extent,
          raster::Gaussians initial);

  /// \brief One iteration (random view without replacement, loss, backward, Adam,
  /// densification). Returns its record (also appended to history()).
  IterationRecord Step();
  /// \brief Iterations done so far.
  int iteration() const { return iteration_; }
  bool done() const { return iteration_ >= options_.iterations; }
  const raster::Gaussians& gaussians() const { return gaussians_; }
  const std::vector<IterationRecord>& history() const { return history_; }
  int active_sh_degree() const;
  double extent() const { return extent_; }

  /// \brief Renders a camera with the current Gaussians (rgb, alpha, depth, normal).
  raster::RenderImages Render(const raster::RasterCamera& camera);

  /// \brief Full state: parameters, Adam moments, densification statistics, RNG, view order,
  /// history. Written atomically.
  void SaveCheckpoint(const std::filesystem::path& path) const;
  /// \brief Restores SaveCheckpoint's state; throws DataError for a bad or foreign file.
  void LoadCheckpoint(const std::filesystem::path& path);

 private:
  double PositionLr() const;
  void DensifyAndPrune(bool prune_big);
  /// Removes the Gaussians whose centres lie in front of the rendered surface in most views.
  void PruneFloaters();
  /// Removes the flagged Gaussians from the parameters and their Adam moments (`remove` may be
  /// longer than the moments: appended Gaussians start with zero moments) and clears the
  /// densification statistics.
  void RemoveGaussians(const std::vector<uint8_t>& remove);
  void ResetOpacity();
  int NextView();

  TrainOptions options_;
  std::vector<TrainingView> views_;
  double extent_;
  raster::Gaussians gaussians_;
  raster::Rasterizer rasterizer_;
  raster::ImageLoss image_loss_;
  // Adam state per parameter group: positions, scales, rotations, opacities, dc, rest.
  static constexpr int kGroups = 6;
  raster::AdamMoments moments_[kGroups];
  // Densification statistics (3DGS xyz_gradient_accum, denom, max_radii2D; AbsGS abs accum).
  std::vector<float> grad_accum_, abs_grad_accum_, max_radii_;
  std::vector<int> denom_;
  std::mt19937_64 rng_;
  std::vector<int> view_stack_;
  int iteration_ = 0;
  std::vector<IterationRecord> history_;
  // Reused buffers.
  raster::RenderImages images_, image_grads_;
  raster::GaussianGradients grads_;
};

}  // namespace pugs::reconstruct
