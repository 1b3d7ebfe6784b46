#include "pugs/reconstruct/trainer.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/conventions.h"
#include "pugs/core/error.h"
#include "pugs/core/options.h"

namespace pugs::reconstruct {

bool TrainOptions::Check() const {
  PUGS_CHECK_OPTION_GT(iterations, 0);
  PUGS_CHECK_OPTION_GE(threads, 0);
  for (float c : background) PUGS_CHECK_OPTION(std::isfinite(c), "background must be finite");
  PUGS_CHECK_OPTION_GT(position_lr_init, 0.0);
  PUGS_CHECK_OPTION_GT(position_lr_final, 0.0);
  PUGS_CHECK_OPTION_GE(sh_dc_lr, 0.0);
  PUGS_CHECK_OPTION_GE(sh_rest_lr, 0.0);
  PUGS_CHECK_OPTION_GE(opacity_lr, 0.0);
  PUGS_CHECK_OPTION_GE(scaling_lr, 0.0);
  PUGS_CHECK_OPTION_GE(rotation_lr, 0.0);
  PUGS_CHECK_OPTION_GE(max_sh_degree, 0);
  PUGS_CHECK_OPTION_LE(max_sh_degree, 3);
  PUGS_CHECK_OPTION_GT(sh_increase_every, 0);
  PUGS_CHECK_OPTION_GE(ssim_weight, 0.0);
  PUGS_CHECK_OPTION_LE(ssim_weight, 1.0);
  PUGS_CHECK_OPTION_GT(densify_every, 0);
  PUGS_CHECK_OPTION_GT(opacity_reset_every, 0);
  PUGS_CHECK_OPTION_GT(densify_grad_threshold, 0.0);
  PUGS_CHECK_OPTION_GT(densify_abs_grad_threshold, 0.0);
  PUGS_CHECK_OPTION_GT(percent_dense, 0.0);
  PUGS_CHECK_OPTION_GE(prune_min_opacity, 0.0);
  PUGS_CHECK_OPTION_GT(opacity_reset_value, 0.0);
  PUGS_CHECK_OPTION_LT(opacity_reset_value, 1.0);
  PUGS_CHECK_OPTION_GT(max_gaussians, 0);
  PUGS_CHECK_OPTION_GE(floater_prune_from, 0);
  PUGS_CHECK_OPTION_GT(floater_prune_every, 0);
  PUGS_CHECK_OPTION_GT(floater_tolerance, 0.0);
  PUGS_CHECK_OPTION_GE(floater_free_fraction, 0.0);
  PUGS_CHECK_OPTION_LT(floater_free_fraction, 1.0);
  PUGS_CHECK_OPTION_GE(floater_min_views, 1);
  PUGS_CHECK_OPTION_GE(geometry_weight, 0.0);
  PUGS_CHECK_OPTION_GE(alpha_weight, 0.0);
  PUGS_CHECK_OPTION_GT(alpha_eps, 0.0);
  PUGS_CHECK_OPTION_LT(alpha_eps, 0.5);
  PUGS_CHECK_OPTION_GE(edge_exponent, 0);
  PUGS_CHECK_OPTION_GE(edge_erosion, 1);
  PUGS_CHECK_OPTION(edge_erosion % 2 == 1, "edge erosion must be odd");
  return true;
}

double CameraExtent(const std::vector<TrainingView>& views) {
  std::vector<double> centres;
  double mean[3] = {0, 0, 0};
  for (const TrainingView& v : views) {
    const float* R = v.camera.R;
    const float* t = v.camera.t;
    for (int k = 0; k < 3; ++k) {
      const double c = -(R[k] * t[0] + R[3 + k] * t[1] + R[6 + k] * t[2]);  // -R^T t
      centres.push_back(c);
      mean[k] += c / views.size();
    }
  }
  double radius = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) d2 += std::pow(centres[3 * i + k] - mean[k], 2);
    radius = std::max(radius, std::sqrt(d2));
  }
  return 1.1 * std::max(radius, 1e-6);
}

raster::Gaussians InitialGaussians(const std::vector<float>& xyz, const std::vector<float>& rgb,
                                   float opacity) {
  const size_t n = xyz.size() / 3;
  raster::Gaussians g;
  g.sh_degree = 0;
  g.Resize(n);
  std::fill(g.sh_rest.begin(), g.sh_rest.end(), 0.f);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (size_t i = 0; i < n; ++i) cloud->push_back({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  if (n > 1) tree.setInputCloud(cloud);
  std::vector<int> idx;
  std::vector<float> d2;
  const float logit = std::log(opacity / (1 - opacity));
  for (size_t i = 0; i < n; ++i) {
    double mean_d2 = 1e-6;
    if (n > 1) {
      const int k = int(std::min<size_t>(4, n));
      tree.nearestKSearch(cloud->points[i], k, idx, d2);
      double sum = 0;
      int count = 0;
      for (size_t j = 0; j < idx.size(); ++j)
        if (size_t(idx[j]) != i) sum += d2[j], ++count;
      mean_d2 = std::max(count > 0 ? sum / count : 1e-6, 1e-7);  // simple-knn clamps too
    }
    const float log_scale = float(0.5 * std::log(mean_d2));  // log sqrt(mean d^2)
    for (int k = 0; k < 3; ++k) {
      g.positions[3 * i + k] = xyz[3 * i + k];
      g.log_scales[3 * i + k] = log_scale;
      g.sh_dc[3 * i + k] = float((rgb[3 * i + k] - 0.5) / 0.28209479177387814);
    }
    g.rotations[4 * i] = 1;
    g.rotations[4 * i + 1] = g.rotations[4 * i + 2] = g.rotations[4 * i + 3] = 0;
    g.opacity_logits[i] = logit;
  }
  return g;
}

namespace {

raster::RasterizerOptions RasterOptions(int threads) {
  raster::RasterizerOptions o;
  o.num_threads = threads;
  return o;
}

raster::ImageLossOptions LossOptions(double ssim_weight) {
  raster::ImageLossOptions o;
  o.ssim_weight = ssim_weight;
  return o;
}

float Sigmoidf(float v) { return 1.f / (1.f + std::exp(-v)); }

}  // namespace

Trainer::Trainer(const TrainOptions& options, std::vector<TrainingView> views, double extent,
                 raster::Gaussians initial)
    : options_(options),
      views_(std::move(views)),
      extent_(extent),
      gaussians_(std::move(initial)),
      rasterizer_(RasterOptions(options.threads)),
      image_loss_(LossOptions(options.ssim_weight)),
      rng_(options.seed) {
  CheckOptions(options_);
  if (views_.empty()) throw DataError("no training views");
  gaussians_.sh_degree = 0;
  gaussians_.sh_rest.resize(raster::kShRestSize * gaussians_.size(), 0.f);
  if (!gaussians_.Check() || gaussians_.size() == 0) throw DataError("no initial Gaussians");
  if (options_.geometry_loss)
    for (TrainingView& v : views_)
      if (v.edge_weight.empty())
        v.edge_weight = EdgeAwareWeight(v.rgb.data(), v.camera.width, v.camera.height,
                                        options_.edge_exponent, options_.edge_erosion,
                                        options_.edge_weight_form);
  const size_t n = gaussians_.size();
  grad_accum_.assign(n, 0.f);
  abs_grad_accum_.assign(n, 0.f);
  max_radii_.assign(n, 0.f);
  denom_.assign(n, 0);
}

int Trainer::active_sh_degree() const {
  return std::min(options_.max_sh_degree, iteration_ / options_.sh_increase_every);
}

double Trainer::PositionLr() const {
  // 3DGS get_expon_lr_func over the whole run, scaled by the scene extent.
  const double lr0 = options_.position_lr_init * extent_, lr1 = options_.position_lr_final * extent_;
  const double t = std::clamp(double(iteration_) / options_.iterations, 0.0, 1.0);
  double delay = 1.0;
  if (options_.position_lr_delay_steps > 0) {
    const double s = std::clamp(double(iteration_) / options_.position_lr_delay_steps, 0.0, 1.0);
    delay = options_.position_lr_delay_mult +
            (1 - options_.position_lr_delay_mult) * std::sin(0.5 * M_PI * s);
  }
  return delay * std::exp(std::log(lr0) * (1 - t) + std::log(lr1) * t);
}

int Trainer::NextView() {
  // 3DGS: pop a random view from a stack refilled with all views when empty.
  if (view_stack_.empty()) {
    view_stack_.resize(views_.size());
    std::iota(view_stack_.begin(), view_stack_.end(), 0);
  }
  std::uniform_int_distribution<size_t> pick(0, view_stack_.size() - 1);
  const size_t k = pick(rng_);
  const int v = view_stack_[k];
  view_stack_.erase(view_stack_.begin() + k);
  return v;
}

IterationRecord Trainer::Step() {
  const auto start = std::chrono::steady_clock::now();
  ++iteration_;  // 1-based, as 3DGS
  const int it = iteration_;
  gaussians_.sh_degree = active_sh_degree();
  const TrainingView& view = views_[NextView()];
  const int W = view.camera.width, H = view.camera.height;
  const size_t plane = size_t(W) * H;

  const bool geometry = options_.geometry_loss && it > options_.geometry_from;
  const bool alpha_image_loss = options_.alpha_loss && !options_.alpha_loss_on_opacities;
  raster::RenderOptions ro;
  std::copy_n(options_.background, 3, ro.background);
  ro.alpha = alpha_image_loss || geometry;
  ro.normal = ro.plane_depth = geometry;
  // Only the densification statistics below read it (the max screen radius).
  ro.observed = options_.radius_from_observed && it < options_.densify_until;
  ro.abs_mean2d = it < options_.densify_until;  // AbsGS's statistic, also read only below
  raster::RasterStatus st = rasterizer_.Forward(view.camera, gaussians_, ro, &images_);
  if (!st.ok()) throw DataError("rasterizer: " + st.message);

  IterationRecord rec;
  rec.iteration = it;
  image_grads_.width = W;
  image_grads_.height = H;
  image_grads_.rgb.resize(3 * plane);
  double loss = image_loss_.Compute(images_.rgb.data(), view.rgb.data(), 3, W, H, image_grads_.rgb.data());
  rec.ssim = image_loss_.last_ssim();
  rec.l1 = options_.ssim_weight < 1 ? (loss - options_.ssim_weight * (1 - rec.ssim)) / (1 - options_.ssim_weight) : 0;

  image_grads_.alpha.clear();
  image_grads_.normal.clear();
  image_grads_.plane_depth.clear();
  if (alpha_image_loss) {
    image_grads_.alpha.resize(plane);
    rec.zero_one = ZeroOneLoss<float>(images_.alpha.data(), plane, float(options_.alpha_eps), image_grads_.alpha.data());
    for (float& g : image_grads_.alpha) g *= float(options_.alpha_weight);
    loss += options_.alpha_weight * rec.zero_one;
  }
  if (geometry) {
    image_grads_.plane_depth.resize(plane);
    image_grads_.normal.resize(3 * plane);
    const BackProjection rays{view.camera.fx, view.camera.fy, view.camera.cx, view.camera.cy};
    rec.geometry = DepthNormalLoss<float>(images_.plane_depth.data(), images_.normal.data(),
                                          images_.alpha.data(), view.edge_weight.data(), W, H, rays,
                                          image_grads_.plane_depth.data(), image_grads_.normal.data());
    const float w = float(options_.geometry_weight);
    for (float& g : image_grads_.plane_depth) g *= w;
    for (float& g : image_grads_.normal) g *= w;
    loss += options_.geometry_weight * rec.geometry;
  }
  st = rasterizer_.Backward(view.camera, gaussians_, image_grads_, &grads_);
  if (!st.ok()) throw DataError("rasterizer: " + st.message);
  const size_t n = gaussians_.size();
  raster::Gaussians& gp = grads_.params;
  if (options_.alpha_loss && options_.alpha_loss_on_opacities) {
    std::vector<float> g(n);
    rec.zero_one = ZeroOneOpacityLoss<float>(gaussians_.opacity_logits.data(), n, float(options_.alpha_eps), g.data());
    for (size_t i = 0; i < n; ++i) gp.opacity_logits[i] += float(options_.alpha_weight) * g[i];
    loss += options_.alpha_weight * rec.zero_one;
  }
  rec.loss = loss;

  // Densification statistics in 3DGS's NDC units (pixel gradient x W/2, H/2).
  if (it < options_.densify_until) {
    const float sx = 0.5f * W, sy = 0.5f * H;
    for (size_t i = 0; i < n; ++i) {
      if (grads_.radii[i] <= 0) continue;
      grad_accum_[i] += std::hypot(grads_.mean2d[2 * i] * sx, grads_.mean2d[2 * i + 1] * sy);
      abs_grad_accum_[i] += std::hypot(grads_.mean2d_abs[2 * i] * sx, grads_.mean2d_abs[2 * i + 1] * sy);
      denom_[i] += 1;
      if (!options_.radius_from_observed || grads_.observed[i] != 0)
        max_radii_[i] = std::max(max_radii_[i], float(grads_.radii[i]));
    }
  }

  // Adam per parameter group.
  const raster::AdamOptions adam;
  auto step = [&](int group, double lr, const std::vector<float>& g, std::vector<float>& p) {
    if (g.size() != p.size() || p.empty()) return;
    raster::AdamStep(adam, float(lr), g.data(), p.size(), p.data(), &moments_[group]);
  };
  step(0, PositionLr(), gp.positions, gaussians_.positions);
  step(1, options_.scaling_lr, gp.log_scales, gaussians_.log_scales);
  step(2, options_.rotation_lr, gp.rotations, gaussians_.rotations);
  step(3, options_.opacity_lr, gp.opacity_logits, gaussians_.opacity_logits);
  step(4, options_.sh_dc_lr, gp.sh_dc, gaussians_.sh_dc);
  step(5, options_.sh_rest_lr, gp.sh_rest, gaussians_.sh_rest);

  if (it < options_.densify_until && it > options_.densify_from && it % options_.densify_every == 0)
    DensifyAndPrune(it > options_.opacity_reset_every);
  // Before the opacity reset of the same iteration: the depth must come from trained opacities.
  if (options_.floater_prune_from > 0 && it >= options_.floater_prune_from && it <= options_.densify_until &&
      (it - options_.floater_prune_from) % options_.floater_prune_every == 0) {
    const size_t before = gaussians_.size();
    PruneFloaters();
    rec.floaters_pruned = before - gaussians_.size();
  }
  if (it < options_.densify_until && it % options_.opacity_reset_every == 0) ResetOpacity();
  rec.num_gaussians = gaussians_.size();
  rec.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  history_.push_back(rec);
  return rec;
}

void Trainer::ResetOpacity() {
  const float cap = std::log(float(options_.opacity_reset_value) / (1 - float(options_.opacity_reset_value)));
  for (float& l : gaussians_.opacity_logits) l = std::min(l, cap);  // logit is monotone
  // 3DGS replaces the tensor in the optimiser with zeroed moments.
  std::fill(moments_[3].m.begin(), moments_[3].m.end(), 0.f);
  std::fill(moments_[3].v.begin(), moments_[3].v.end(), 0.f);
}

void Trainer::DensifyAndPrune(bool prune_big) {
  const size_t n = gaussians_.size();
  raster::Gaussians& g = gaussians_;
  std::vector<float>* params[kGroups] = {&g.positions, &g.log_scales, &g.rotations,
                                         &g.opacity_logits, &g.sh_dc, &g.sh_rest};
  for (int k = 0; k < kGroups; ++k) {
    moments_[k].m.resize(params[k]->size(), 0.f);
    moments_[k].v.resize(params[k]->size(), 0.f);
  }
  const double small = options_.percent_dense * extent_;
  std::vector<float> max_scale(n), grad(n), abs_grad(n);
  for (size_t i = 0; i < n; ++i) {
    max_scale[i] = std::exp(std::max({g.log_scales[3 * i], g.log_scales[3 * i + 1], g.log_scales[3 * i + 2]}));
    grad[i] = denom_[i] > 0 ? grad_accum_[i] / denom_[i] : 0.f;
    abs_grad[i] = denom_[i] > 0 ? abs_grad_accum_[i] / denom_[i] : 0.f;
  }
  // Candidates: clone small high-gradient Gaussians, split large ones (also on the AbsGS
  // abs-gradient when their screen radius is big), in decreasing priority under the cap.
  struct Candidate { size_t index; bool split; float priority; };
  std::vector<Candidate> candidates;
  int abs_splits = 0;
  for (size_t i = 0; i < n; ++i) {
    const bool high = grad[i] >= options_.densify_grad_threshold;
    if (max_scale[i] <= small) {
      if (high) candidates.push_back({i, false, float(grad[i] / options_.densify_grad_threshold)});
    } else {
      const bool abs_high = abs_grad[i] >= options_.densify_abs_grad_threshold &&
                            max_radii_[i] > options_.abs_split_min_radius;
      if (high || (abs_high && abs_splits < options_.abs_split_cap)) {
        if (!high) ++abs_splits;
        candidates.push_back({i, true, float(std::max(grad[i] / options_.densify_grad_threshold,
                                                      abs_grad[i] / options_.densify_abs_grad_threshold))});
      }
    }
  }
  const long budget = std::max<long>(0, long(options_.max_gaussians) - long(n));
  if (long(candidates.size()) > budget) {
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const Candidate& a, const Candidate& b) { return a.priority > b.priority; });
    candidates.resize(budget);
    std::sort(candidates.begin(), candidates.end(),
              [](const Candidate& a, const Candidate& b) { return a.index < b.index; });
  }
  std::vector<uint8_t> remove(n, 0);
  std::normal_distribution<float> normal(0.f, 1.f);
  auto append = [&](size_t i, const float* xyz, float log_scale_offset) {
    for (int k = 0; k < 3; ++k) {
      g.positions.push_back(xyz[k]);
      g.log_scales.push_back(g.log_scales[3 * i + k] + log_scale_offset);
      g.sh_dc.push_back(g.sh_dc[3 * i + k]);
    }
    for (int k = 0; k < 4; ++k) g.rotations.push_back(g.rotations[4 * i + k]);
    g.opacity_logits.push_back(g.opacity_logits[i]);
    for (int k = 0; k < raster::kShRestSize; ++k) g.sh_rest.push_back(g.sh_rest[raster::kShRestSize * i + k]);
  };
  auto sample = [&](size_t i, float* out) {
    // x = mu + R (s * z), z ~ N(0, I).
    const float* q = &g.rotations[4 * i];
    const float qn = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    const float w = q[0] / qn, x = q[1] / qn, y = q[2] / qn, z = q[3] / qn;
    const float R[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)};
    float local[3];
    for (int k = 0; k < 3; ++k) local[k] = std::exp(g.log_scales[3 * i + k]) * normal(rng_);
    for (int r = 0; r < 3; ++r)
      out[r] = g.positions[3 * i + r] + R[3 * r] * local[0] + R[3 * r + 1] * local[1] + R[3 * r + 2] * local[2];
  };
  for (const Candidate& c : candidates) {
    float xyz[3];
    if (!c.split) {
      sample(c.index, xyz);
      append(c.index, xyz, 0.f);
    } else {
      for (int s = 0; s < 2; ++s) {
        sample(c.index, xyz);
        append(c.index, xyz, -std::log(1.6f));  // scale / (0.8 N), N = 2
      }
      remove[c.index] = 1;
    }
  }
  const size_t total = g.opacity_logits.size();
  remove.resize(total, 0);
  for (size_t i = 0; i < total; ++i) {
    if (Sigmoidf(g.opacity_logits[i]) < options_.prune_min_opacity) remove[i] = 1;
    if (prune_big && i < n &&
        (max_radii_[i] > options_.prune_max_screen_radius || max_scale[i] > options_.prune_max_world_scale * extent_))
      remove[i] = 1;
  }
  RemoveGaussians(remove);
}

void Trainer::PruneFloaters() {
  const size_t n = gaussians_.size();
  if (n == 0) return;
  raster::RenderOptions ro;
  ro.rgb = false;
  ro.alpha = ro.depth = true;
  gaussians_.sh_degree = active_sh_degree();
  const float tolerance = float(options_.floater_tolerance * extent_);
  std::vector<uint32_t> free_views(n, 0), surface_views(n, 0);
  raster::RenderImages out;
  const Eigen::Map<const Eigen::Matrix3Xf> xyz(gaussians_.positions.data(), 3, Eigen::Index(n));
  for (const TrainingView& view : views_) {
    const raster::RasterStatus st = rasterizer_.Forward(view.camera, gaussians_, ro, &out);
    if (!st.ok()) throw DataError("rasterizer: " + st.message);
    const raster::RasterCamera& c = view.camera;
    const Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(c.R).cast<double>();
    const Eigen::Vector3d t = Eigen::Map<const Eigen::Vector3f>(c.t).cast<double>();
    const int W = c.width, H = c.height;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d in_cam = R * xyz.col(Eigen::Index(i)).cast<double>() + t;
      const double z = in_cam.z();
      if (!(z > c.near_plane)) continue;
      const Eigen::Vector2d uv = ProjectPinhole(in_cam, c.fx, c.fy, c.cx, c.cy);
      if (!(uv.x() >= 0 && uv.y() >= 0 && uv.x() < W && uv.y() < H)) continue;
      const size_t pixel = size_t(uv.y()) * W + size_t(uv.x());
      if (!view.alpha.empty() && view.alpha[pixel] < 0.5f) continue;
      const float a = out.alpha[pixel];
      if (a < 0.5f) continue;
      const double surface = out.depth[pixel] / a;
      if (z < surface - tolerance) {
        ++free_views[i];
      } else if (z <= surface + tolerance) {
        ++surface_views[i];
      }
    }
  }
  std::vector<uint8_t> remove(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const int judged = free_views[i] + surface_views[i];
    if (judged >= options_.floater_min_views && free_views[i] > options_.floater_free_fraction * judged)
      remove[i] = 1;
  }
  RemoveGaussians(remove);
}

void Trainer::RemoveGaussians(const std::vector<uint8_t>& remove) {
  raster::Gaussians& g = gaussians_;
  std::vector<float>* params[kGroups] = {&g.positions, &g.log_scales, &g.rotations,
                                         &g.opacity_logits, &g.sh_dc, &g.sh_rest};
  const size_t total = remove.size();
  // Compact every array (parameters and moments; new ones start with zero moments).
  const int widths[kGroups] = {3, 3, 4, 1, 3, raster::kShRestSize};
  for (int k = 0; k < kGroups; ++k) {
    std::vector<float>* arrays[3] = {params[k], &moments_[k].m, &moments_[k].v};
    for (std::vector<float>* a : arrays) {
      a->resize(total * widths[k], 0.f);
      size_t out = 0;
      for (size_t i = 0; i < total; ++i) {
        if (remove[i]) continue;
        if (out != i) std::memmove(&(*a)[out * widths[k]], &(*a)[i * widths[k]], widths[k] * sizeof(float));
        ++out;
      }
      a->resize(out * widths[k]);
    }
  }
  const size_t kept = g.opacity_logits.size();
  grad_accum_.assign(kept, 0.f);
  abs_grad_accum_.assign(kept, 0.f);
  max_radii_.assign(kept, 0.f);
  denom_.assign(kept, 0);
}

raster::RenderImages Trainer::Render(const raster::RasterCamera& camera) {
  raster::RenderOptions ro;
  std::copy_n(options_.background, 3, ro.background);
  ro.alpha = ro.depth = ro.normal = true;
  gaussians_.sh_degree = active_sh_degree();
  raster::RenderImages out;
  const raster::RasterStatus st = rasterizer_.Forward(camera, gaussians_, ro, &out);
  if (!st.ok()) throw DataError("rasterizer: " + st.message);
  return out;
}

// --- checkpoints --------------------------------------------------------------------------

namespace {

// Version 2: IterationRecord gained floaters_pruned (the history is stored as raw records).
constexpr char kMagic[8] = {'P', 'U', 'G', 'S', 'C', 'K', 'P', '2'};

template <typename V>
void WriteVector(std::ostream& out, const std::vector<V>& v) {
  const uint64_t n = v.size();
  out.write(reinterpret_cast<const char*>(&n), sizeof n);
  out.write(reinterpret_cast<const char*>(v.data()), std::streamsize(n * sizeof(V)));
}
template <typename V>
void WritePod(std::ostream& out, const V& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename V>
void ReadPod(std::istream& in, V& v) {
  in.read(reinterpret_cast<char*>(&v), sizeof v);
}
template <typename V>
void ReadVector(std::istream& in, std::vector<V>& v) {
  uint64_t n = 0;
  ReadPod(in, n);
  if (!in || n > (uint64_t(1) << 33)) throw std::runtime_error("bad array length");
  v.resize(n);
  in.read(reinterpret_cast<char*>(v.data()), std::streamsize(n * sizeof(V)));
}

}  // namespace

void Trainer::SaveCheckpoint(const std::filesystem::path& path) const {
  std::ostringstream out(std::ios::binary);
  out.write(kMagic, sizeof kMagic);
  WritePod(out, iteration_);
  WritePod(out, uint64_t(views_.size()));
  WritePod(out, options_.seed);
  WritePod(out, extent_);
  const raster::Gaussians& g = gaussians_;
  for (const auto* v : {&g.positions, &g.log_scales, &g.rotations, &g.opacity_logits, &g.sh_dc, &g.sh_rest})
    WriteVector(out, *v);
  for (const raster::AdamMoments& m : moments_) {
    WriteVector(out, m.m);
    WriteVector(out, m.v);
    WritePod(out, m.step);
  }
  WriteVector(out, grad_accum_);
  WriteVector(out, abs_grad_accum_);
  WriteVector(out, max_radii_);
  WriteVector(out, denom_);
  WriteVector(out, view_stack_);
  WriteVector(out, history_);
  std::ostringstream rng;
  rng << rng_;
  const std::string rng_text = rng.str();
  WriteVector(out, std::vector<char>(rng_text.begin(), rng_text.end()));
  WriteTextAtomically(path, out.str());
}

void Trainer::LoadCheckpoint(const std::filesystem::path& path) {
  std::istringstream in(ReadTextFile(path), std::ios::binary);
  try {
    char magic[8] = {};
    in.read(magic, sizeof magic);
    if (!in || std::memcmp(magic, kMagic, sizeof magic) != 0) throw std::runtime_error("not a pugs_reconstruct checkpoint");
    int iteration = 0;
    uint64_t num_views = 0, seed = 0;
    double extent = 0;
    ReadPod(in, iteration);
    ReadPod(in, num_views);
    ReadPod(in, seed);
    ReadPod(in, extent);
    if (num_views != views_.size()) throw std::runtime_error("checkpoint was made with " + std::to_string(num_views) + " training views, not " + std::to_string(views_.size()));
    raster::Gaussians g;
    for (auto* v : {&g.positions, &g.log_scales, &g.rotations, &g.opacity_logits, &g.sh_dc, &g.sh_rest}) ReadVector(in, *v);
    raster::AdamMoments moments[kGroups];
    for (raster::AdamMoments& m : moments) {
      ReadVector(in, m.m);
      ReadVector(in, m.v);
      ReadPod(in, m.step);
    }
    std::vector<float> grad_accum, abs_grad_accum, max_radii;
    std::vector<int> denom, view_stack;
    std::vector<IterationRecord> history;
    std::vector<char> rng_text;
    ReadVector(in, grad_accum);
    ReadVector(in, abs_grad_accum);
    ReadVector(in, max_radii);
    ReadVector(in, denom);
    ReadVector(in, view_stack);
    ReadVector(in, history);
    ReadVector(in, rng_text);
    if (!in) throw std::runtime_error("truncated checkpoint");
    const size_t n = g.opacity_logits.size();
    g.sh_degree = 0;
    if (!g.Check() || g.sh_rest.size() != raster::kShRestSize * n || grad_accum.size() != n || denom.size() != n)
      throw std::runtime_error("inconsistent array sizes");
    for (int v : view_stack)
      if (v < 0 || size_t(v) >= views_.size()) throw std::runtime_error("bad view index");
    std::istringstream rng_in(std::string(rng_text.begin(), rng_text.end()));
    std::mt19937_64 rng;
    rng_in >> rng;
    if (!rng_in) throw std::runtime_error("bad random generator state");
    gaussians_ = std::move(g);
    for (int k = 0; k < kGroups; ++k) moments_[k] = std::move(moments[k]);
    grad_accum_ = std::move(grad_accum);
    abs_grad_accum_ = std::move(abs_grad_accum);
    max_radii_ = std::move(max_radii);
    denom_ = std::move(denom);
    view_stack_ = std::move(view_stack);
    history_ = std::move(history);
    rng_ = rng;
    iteration_ = iteration;
    extent_ = extent;
    options_.seed = seed;
  } catch (const std::runtime_error& e) {
    throw DataError(path, e.what());
  }
}

}  // namespace pugs::reconstruct
