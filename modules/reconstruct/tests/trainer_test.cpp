// Training on a tiny synthetic scene: convergence, determinism, resume, densification.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "pugs/core/error.h"
#include "pugs/reconstruct/evaluation.h"
#include "pugs/reconstruct/trainer.h"

namespace pugs::reconstruct {
namespace {

constexpr int kSize = 40;

raster::RasterCamera LookAtOrigin(double azimuth, double elevation, double distance) {
  const double c[3] = {distance * std::cos(elevation) * std::cos(azimuth),
                       distance * std::cos(elevation) * std::sin(azimuth), distance * std::sin(elevation)};
  double z[3] = {-c[0] / distance, -c[1] / distance, -c[2] / distance};
  // y = -(up - (up . z) z), normalised; x = y cross z.
  double y[3] = {z[2] * z[0], z[2] * z[1], z[2] * z[2] - 1};
  const double yn = std::sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
  for (double& v : y) v /= yn;
  const double x[3] = {y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0]};
  raster::RasterCamera cam;
  cam.width = cam.height = kSize;
  cam.fx = cam.fy = 50;
  cam.cx = cam.cy = kSize / 2.f;
  const double* rows[3] = {x, y, z};
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) cam.R[3 * r + k] = float(rows[r][k]);
    cam.t[r] = float(-(rows[r][0] * c[0] + rows[r][1] * c[1] + rows[r][2] * c[2]));
  }
  return cam;
}

// A colourful flat-ish blob of 40 Gaussians near the origin, rendered from 10 views.
std::vector<TrainingView> SyntheticViews(raster::Gaussians* truth_out = nullptr) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  raster::Gaussians truth;
  truth.Resize(40);
  for (size_t i = 0; i < truth.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      truth.positions[3 * i + k] = 0.6f * u(rng);
      truth.log_scales[3 * i + k] = std::log(0.12f + 0.05f * u(rng));
      truth.sh_dc[3 * i + k] = 1.5f * u(rng);
    }
    truth.rotations[4 * i] = 1;
    truth.rotations[4 * i + 1] = 0.3f * u(rng);
    truth.rotations[4 * i + 2] = truth.rotations[4 * i + 3] = 0;
    truth.opacity_logits[i] = 3;
  }
  truth.sh_rest.clear();
  raster::Rasterizer rasterizer;
  std::vector<TrainingView> views;
  for (int v = 0; v < 10; ++v) {
    TrainingView view;
    view.name = "view" + std::to_string(v);
    view.camera = LookAtOrigin(0.63 * v, (v % 3 - 1) * 0.5, 4.0);
    raster::RenderOptions ro;
    ro.alpha = true;
    raster::RenderImages im;
    EXPECT_TRUE(rasterizer.Forward(view.camera, truth, ro, &im).ok());
    view.rgb = im.rgb;
    view.alpha = im.alpha;
    views.push_back(std::move(view));
  }
  if (truth_out) *truth_out = truth;
  return views;
}

raster::Gaussians RandomStart(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.7f, 0.7f);
  std::vector<float> xyz, rgb;
  for (int i = 0; i < 150; ++i) {
    for (int k = 0; k < 3; ++k) xyz.push_back(u(rng)), rgb.push_back(0.5f);
  }
  return InitialGaussians(xyz, rgb, 0.1f);
}

TrainOptions TinyOptions() {
  TrainOptions o;
  o.iterations = 400;
  o.threads = 1;
  o.sh_increase_every = 150;
  o.densify_from = 20;
  o.densify_until = 250;
  o.densify_every = 20;
  o.opacity_reset_every = 200;
  o.geometry_from = 150;
  o.max_gaussians = 2000;
  o.position_lr_init = 1.6e-3;  // tiny scene: converge in a few hundred steps
  o.position_lr_final = 1.6e-5;
  o.sh_dc_lr = 1e-2;
  return o;
}

double MeanPsnr(Trainer& trainer, const std::vector<TrainingView>& views) {
  double sum = 0;
  for (const TrainingView& v : views) {
    const raster::RenderImages im = trainer.Render(v.camera);
    sum += Psnr(im.rgb.data(), v.rgb.data(), v.rgb.size());
  }
  return sum / views.size();
}

TEST(ReconstructTrainer, TinySceneConverges) {
  const std::vector<TrainingView> views = SyntheticViews();
  Trainer trainer(TinyOptions(), views, CameraExtent(views), RandomStart(1));
  const double psnr_before = MeanPsnr(trainer, views);
  while (!trainer.done()) trainer.Step();
  const double psnr_after = MeanPsnr(trainer, views);
  const auto& h = trainer.history();
  ASSERT_EQ(h.size(), 400u);
  double first = 0, last = 0;
  for (int i = 0; i < 20; ++i) first += h[i].loss, last += h[h.size() - 1 - i].loss;
  EXPECT_LT(last, 0.5 * first);
  EXPECT_GT(psnr_after, 24.0) << "before " << psnr_before;
  EXPECT_GT(psnr_after, psnr_before + 8);
  EXPECT_NE(h.back().num_gaussians, 150u);  // densification and pruning changed the count
  EXPECT_GT(h.back().geometry, 0.0);        // the geometry term was active at the end
  EXPECT_EQ(trainer.active_sh_degree(), 2);
}

TEST(ReconstructTrainer, DeterministicAndResumeEqualsUninterrupted) {
  const std::vector<TrainingView> views = SyntheticViews();
  TrainOptions o = TinyOptions();
  o.iterations = 120;
  o.threads = 2;
  Trainer straight(o, views, CameraExtent(views), RandomStart(3));
  while (!straight.done()) straight.Step();

  const std::filesystem::path ckpt = std::filesystem::path(PUGS_BINARY_DIR) / "reconstruct_test_checkpoint.bin";
  {
    Trainer first(o, views, CameraExtent(views), RandomStart(3));
    for (int i = 0; i < 50; ++i) first.Step();  // stops between densification steps
    first.SaveCheckpoint(ckpt);
  }
  // A fresh trainer with a different start: everything must come from the checkpoint.
  Trainer resumed(o, views, CameraExtent(views), RandomStart(99));
  resumed.LoadCheckpoint(ckpt);
  EXPECT_EQ(resumed.iteration(), 50);
  while (!resumed.done()) resumed.Step();
  std::filesystem::remove(ckpt);

  const raster::Gaussians& a = straight.gaussians();
  const raster::Gaussians& b = resumed.gaussians();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.log_scales, b.log_scales);
  EXPECT_EQ(a.opacity_logits, b.opacity_logits);
  EXPECT_EQ(a.sh_dc, b.sh_dc);
  EXPECT_EQ(a.sh_rest, b.sh_rest);
  ASSERT_EQ(straight.history().size(), resumed.history().size());
  EXPECT_EQ(straight.history().back().loss, resumed.history().back().loss);

  // Same seed, different thread count: identical too (the rasterizer is thread-invariant).
  o.threads = 1;
  Trainer single(o, views, CameraExtent(views), RandomStart(3));
  while (!single.done()) single.Step();
  EXPECT_EQ(single.gaussians().positions, a.positions);
}

TEST(ReconstructTrainer, RejectsForeignCheckpoint) {
  const std::vector<TrainingView> views = SyntheticViews();
  Trainer trainer(TinyOptions(), views, CameraExtent(views), RandomStart(1));
  const std::filesystem::path bad = std::filesystem::path(PUGS_BINARY_DIR) / "reconstruct_test_bad.bin";
  {
    std::ofstream(bad) << "not a checkpoint";
  }
  EXPECT_THROW(trainer.LoadCheckpoint(bad), DataError);
  std::filesystem::remove(bad);
}

TEST(ReconstructTrainer, MaxGaussiansIsAHardCap) {
  const std::vector<TrainingView> views = SyntheticViews();
  TrainOptions o = TinyOptions();
  o.iterations = 200;
  o.max_gaussians = 180;
  o.densify_grad_threshold = 1e-6;  // everything wants to densify
  Trainer trainer(o, views, CameraExtent(views), RandomStart(1));
  size_t largest = 0;
  while (!trainer.done()) largest = std::max(largest, trainer.Step().num_gaussians);
  EXPECT_LE(largest, 180u);
  EXPECT_GT(largest, 150u);
}

TEST(ReconstructTrainer, FloaterPruningRemovesGaussiansSeenThroughAndKeepsTheSurface) {
  raster::Gaussians truth;
  const std::vector<TrainingView> views = SyntheticViews(&truth);
  // Start from the true blob plus semi-transparent floaters between three cameras and it,
  // far enough in front of the blob's surface (radius ~0.7) to be in free space there.
  const size_t blob = truth.size();
  raster::Gaussians start;
  start.Resize(blob + 3);  // SH rest zero, as the trainer keeps it
  std::copy(truth.positions.begin(), truth.positions.end(), start.positions.begin());
  std::copy(truth.log_scales.begin(), truth.log_scales.end(), start.log_scales.begin());
  std::copy(truth.rotations.begin(), truth.rotations.end(), start.rotations.begin());
  std::copy(truth.opacity_logits.begin(), truth.opacity_logits.end(), start.opacity_logits.begin());
  std::copy(truth.sh_dc.begin(), truth.sh_dc.end(), start.sh_dc.begin());
  const int floater_views[3] = {0, 3, 6};
  for (size_t f = 0; f < 3; ++f) {
    const int v = floater_views[f];
    const size_t i = blob + f;
    const double azimuth = 0.63 * v, elevation = (v % 3 - 1) * 0.5;
    start.positions[3 * i] = float(1.8 * std::cos(elevation) * std::cos(azimuth));
    start.positions[3 * i + 1] = float(1.8 * std::cos(elevation) * std::sin(azimuth));
    start.positions[3 * i + 2] = float(1.8 * std::sin(elevation));
    for (int k = 0; k < 3; ++k) start.log_scales[3 * i + k] = std::log(0.05f), start.sh_dc[3 * i + k] = 1;
    start.rotations[4 * i] = 1;
    start.opacity_logits[i] = -1;  // opacity 0.27: the blob behind stays the rendered surface
  }
  TrainOptions o = TinyOptions();
  o.iterations = 1;
  o.floater_prune_from = 1;  // prune in the first step, before anything moves much
  o.floater_min_views = 1;   // each floater is in front of the blob in one or two views only
  o.floater_tolerance = 0.1;  // x extent (4.4): 0.44, beyond the blob's own depth spread
  Trainer pruning(o, views, CameraExtent(views), start);
  const IterationRecord rec = pruning.Step();
  EXPECT_EQ(rec.floaters_pruned, 3u);
  ASSERT_EQ(pruning.gaussians().size(), blob);
  // The survivors are the blob's Gaussians (the floaters were appended last).
  for (size_t i = 0; i < 3 * blob; ++i)
    EXPECT_NEAR(pruning.gaussians().positions[i], truth.positions[i], 0.05f) << i;

  o.floater_prune_from = 0;  // the default: never
  Trainer plain(o, views, CameraExtent(views), start);
  EXPECT_EQ(plain.Step().floaters_pruned, 0u);
  EXPECT_EQ(plain.gaussians().size(), blob + 3);
}

TEST(ReconstructTrainer, ChamferOfMeshVerticesIsSmall) {
  io::TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  mesh.triangles = {{0, 1, 2}, {1, 3, 2}};
  std::vector<float> on_plane, off_plane;
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 10; ++j) {
      on_plane.insert(on_plane.end(), {i / 10.f, j / 10.f, 0.f});
      off_plane.insert(off_plane.end(), {i / 10.f, j / 10.f, 0.2f});
    }
  const ChamferResult on = ChamferToMesh(on_plane, mesh, 20000);
  const ChamferResult off = ChamferToMesh(off_plane, mesh, 20000);
  EXPECT_LT(on.points_to_mesh, 0.01);
  EXPECT_NEAR(off.points_to_mesh, 0.2, 0.01);
  EXPECT_GT(off.chamfer, on.chamfer);
}

}  // namespace
}  // namespace pugs::reconstruct
