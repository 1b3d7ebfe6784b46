#include "pugs/region/region_features.h"

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>

#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/core/parallel.h"
#include "pugs/raster/adam.h"
#include "pugs/raster/gaussian_cloud.h"
#include "pugs/raster/rasterizer.h"
#include "pugs/region/feature_smoothing.h"

namespace pugs::region {

bool RegionFeatureOptions::Check() const {
  if (!loss.Check()) return false;
  PUGS_CHECK_OPTION_GE(iterations, 0);
  PUGS_CHECK_OPTION_GE(pixels_per_iteration, 2);
  PUGS_CHECK_OPTION_GE(random_scales, 0);
  PUGS_CHECK_OPTION_GT(learning_rate, 0.0);
  PUGS_CHECK_OPTION_GE(neighbours, 1);
  PUGS_CHECK_OPTION_GE(dropout_neighbours, 1);
  PUGS_CHECK_OPTION(neighbours == 1 || dropout_neighbours <= neighbours,
                    "dropout_neighbours must be <= neighbours (or neighbours = 1: no smoothing)");
  PUGS_CHECK_OPTION_GE(init_std, 0.0);
  PUGS_CHECK_OPTION_GE(min_mask_points, 2);
  PUGS_CHECK_OPTION(min_alpha > 0 && min_alpha <= 1, "min_alpha must be in (0, 1]");
  PUGS_CHECK_OPTION_GE(time_limit_s, 0.0);
  PUGS_CHECK_OPTION_GE(num_threads, 0);
  return true;
}

ViewMask ViewMask::FromFull(const cv::Mat1b& full) {
  ViewMask mask;
  mask.image_width = full.cols;
  mask.image_height = full.rows;
  mask.box = cv::boundingRect(full);
  if (!mask.box.empty()) mask.pixels = full(mask.box).clone();
  return mask;
}

cv::Mat1b ViewMask::Full() const {
  cv::Mat1b full(image_height, image_width, uchar(0));
  if (!pixels.empty()) full(box).setTo(255, pixels);
  return full;
}

namespace {

// A mask set with its masks cropped (ViewMask), as the matching below keeps it.
struct CroppedSet {
  std::string image;
  int width = 0, height = 0;
  std::vector<ViewMask> masks;
  std::vector<cv::Size> full_sizes;  // each mask's pixel size as read (checked against the set)
};

CroppedSet Crop(const masks::MaskSet& set) {
  CroppedSet cropped;
  cropped.image = set.image;
  cropped.width = set.width;
  cropped.height = set.height;
  // One pass over each full-size mask: in parallel, kept in the set's order.
  std::vector<ViewMask> crops(set.masks.size());
  ParallelFor(std::size_t(0), set.masks.size(), [&](std::size_t m) {
    if (set.masks[m].area > 0) crops[m] = ViewMask::FromFull(set.masks[m].pixels);
  });
  for (std::size_t m = 0; m < set.masks.size(); ++m) {
    cropped.full_sizes.push_back(set.masks[m].pixels.size());
    if (set.masks[m].area > 0) cropped.masks.push_back(std::move(crops[m]));
  }
  return cropped;
}

std::vector<FeatureView> MatchCroppedSets(const io::Scene& scene, std::vector<CroppedSet> sets,
                                          const std::string& masks_dir) {
  if (sets.empty()) throw DataError(masks_dir, "no mask sets: the mask folder lists no images");
  std::map<std::string, CroppedSet*> by_name;
  for (auto& set : sets) by_name[set.image] = &set;
  std::size_t total_masks = 0;
  std::vector<FeatureView> views;
  std::map<std::string, bool> used;
  for (const io::View& view : scene.views) {
    auto it = by_name.find(view.name);
    if (it == by_name.end()) {
      // Also accept a set named by the view's file name without folders.
      it = by_name.find(std::filesystem::path(view.name).filename().string());
    }
    if (it == by_name.end()) {
      LogWarn("no masks for view " + view.name + ": left out of the feature training");
      continue;
    }
    const CroppedSet& set = *it->second;
    used[set.image] = true;
    if (set.width != view.camera.width || set.height != view.camera.height)
      throw DataError(std::filesystem::path(masks_dir) / masks::MaskSetDirName(set.image),
                      "masks are " + std::to_string(set.width) + "x" + std::to_string(set.height) + " but image " +
                          view.name + " is " + std::to_string(view.camera.width) + "x" +
                          std::to_string(view.camera.height));
    for (const cv::Size& size : set.full_sizes)
      if (size.width != set.width || size.height != set.height)
        throw DataError(std::filesystem::path(masks_dir) / masks::MaskSetDirName(set.image),
                        "a mask is " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                            ", the set " + std::to_string(set.width) + "x" + std::to_string(set.height));
    FeatureView fv;
    fv.name = view.name;
    fv.camera = raster::ToRasterCamera(view.camera, view.cam_from_world);
    fv.masks = set.masks;  // shares the crops' pixels (cv::Mat)
    total_masks += fv.masks.size();
    views.push_back(std::move(fv));
  }
  for (const auto& set : sets)
    if (!used.count(set.image))
      throw DataError(std::filesystem::path(masks_dir), "mask set for image " + set.image + " matches no view of the scene");
  if (total_masks == 0) throw DataError(masks_dir, "the mask sets hold no non-empty mask");
  return views;
}

}  // namespace

std::vector<FeatureView> MatchMasksToViews(const io::Scene& scene, const std::vector<masks::MaskSet>& sets,
                                           const std::string& masks_dir) {
  std::vector<CroppedSet> cropped;
  for (const auto& set : sets) cropped.push_back(Crop(set));
  return MatchCroppedSets(scene, std::move(cropped), masks_dir);
}

std::vector<FeatureView> MatchMasksToViews(const io::Scene& scene, const std::string& masks_dir) {
  std::vector<CroppedSet> cropped;
  masks::ReadMaskSets(masks_dir, [&](masks::MaskSet&& set) { cropped.push_back(Crop(set)); });
  return MatchCroppedSets(scene, std::move(cropped), masks_dir);
}

std::vector<float> MaskScales(const std::vector<ViewMask>& masks, const std::vector<float>& depth,
                              const std::vector<float>& alpha, const raster::RasterCamera& camera,
                              double min_alpha, int min_points) {
  const int W = camera.width;
  std::vector<float> scales(masks.size(), std::numeric_limits<float>::quiet_NaN());
  for (std::size_t m = 0; m < masks.size(); ++m) {
    const ViewMask& mask = masks[m];
    if (mask.pixels.empty()) continue;
    // The erosion's 3x3 count over the crop with a one-pixel frame: outside the tight box the
    // mask is empty, as the full image's constant border is.
    cv::Mat1f inside;
    mask.pixels.convertTo(inside, CV_32F, 1.0 / 255.0);
    cv::threshold(inside, inside, 0.0, 1.0, cv::THRESH_BINARY);
    cv::Mat1f framed;
    cv::copyMakeBorder(inside, framed, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0.0);
    cv::Mat1f count;
    cv::boxFilter(framed, count, CV_32F, cv::Size(3, 3), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
    double n = 0;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
    for (int cy = 0; cy < mask.box.height; ++cy)
      for (int cx = 0; cx < mask.box.width; ++cx) {
        if (inside(cy, cx) == 0 || count(cy + 1, cx + 1) < 4.5f) continue;
        const int x = mask.box.x + cx, y = mask.box.y + cy;
        const float a = alpha[static_cast<std::size_t>(y) * W + x];
        if (a < min_alpha) continue;
        const double z = depth[static_cast<std::size_t>(y) * W + x] / a;
        const Eigen::Vector3d p((x + 0.5 - camera.cx) / camera.fx * z, (y + 0.5 - camera.cy) / camera.fy * z, z);
        sum += p;
        sum2 += p.cwiseProduct(p);
        n += 1;
      }
    if (n < min_points) continue;
    const Eigen::Vector3d mean = sum / n;
    const Eigen::Vector3d var = (sum2 / n - mean.cwiseProduct(mean)).cwiseMax(0.0);
    scales[m] = static_cast<float>(2.0 * var.cwiseSqrt().norm());
  }
  return scales;
}

QuantileTransform::QuantileTransform(std::vector<double> values) : sorted_(std::move(values)) {
  std::sort(sorted_.begin(), sorted_.end());
}

double QuantileTransform::operator()(double value) const {
  const std::size_t n = sorted_.size();
  if (n == 0) return 0.5;
  if (n == 1) return value < sorted_[0] ? 0.0 : (value > sorted_[0] ? 1.0 : 0.5);
  if (value <= sorted_.front()) return 0.0;
  if (value >= sorted_.back()) return 1.0;
  // Mean of the interpolation from below and from above (ties map to their middle rank).
  auto upper = std::upper_bound(sorted_.begin(), sorted_.end(), value);
  auto lower = std::lower_bound(sorted_.begin(), sorted_.end(), value);
  auto interp = [&](std::vector<double>::const_iterator hi) {
    const std::size_t j = static_cast<std::size_t>(hi - sorted_.begin());  // sorted_[j-1] <= value < sorted_[j]
    const double a = sorted_[j - 1], b = sorted_[j];
    const double t = b > a ? (value - a) / (b - a) : 0.0;
    return (static_cast<double>(j - 1) + t) / static_cast<double>(n - 1);
  };
  if (lower != upper) {  // value equals fitted values [lower, upper)
    const double first = static_cast<double>(lower - sorted_.begin()), last = static_cast<double>(upper - sorted_.begin()) - 1;
    return 0.5 * (first + last) / static_cast<double>(n - 1);
  }
  return interp(upper);
}

namespace {

using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// A view ready for training: mask pixels, usable masks and their scales.
struct PreparedView {
  const FeatureView* view = nullptr;
  std::vector<int> masks;           // indices into view->masks with a valid scale
  std::vector<float> scale, area;   // per used mask
  std::vector<int> covered_pixels;  // y * W + x covered by at least one used mask
};

void CheckRaster(const raster::RasterStatus& status, const std::string& what) {
  if (!status.ok()) throw std::runtime_error("rasterizer (" + what + "): " + status.message);
}

}  // namespace

GaussianCloud TrainRegionFeatures(const GaussianCloud& cloud, const std::vector<FeatureView>& views,
                                  const RegionFeatureOptions& options, RegionFeatureReport* report_out) {
  CheckOptions(options);
  RegionFeatureReport report;
  TicToc setup_timer;
  const int D = kFeatureDim;
  const std::size_t N = cloud.size();
  if (N == 0) throw DataError("the Gaussian cloud is empty");
  raster::RasterizerOptions ro_options;
  ro_options.num_threads = options.num_threads;
  raster::Rasterizer rasterizer(ro_options);
  raster::Gaussians gaussians = raster::ToRasterGaussians(cloud, 0, false);  // features never rendered
  gaussians.sh_rest.clear();

  // Mask scales from rendered depth (reference get_scale).
  raster::RenderOptions depth_options;
  depth_options.rgb = false;
  depth_options.depth = true;
  depth_options.alpha = true;
  raster::RenderImages images;
  std::vector<PreparedView> prepared;
  std::vector<double> all_scales;
  for (const FeatureView& view : views) {
    report.masks_total += static_cast<int>(view.masks.size());
    for (const auto& m : view.masks)
      if (m.image_width != view.camera.width || m.image_height != view.camera.height ||
          (m.box & cv::Rect(0, 0, m.image_width, m.image_height)) != m.box || m.pixels.size() != m.box.size())
        throw DataError("view " + view.name + ": a mask is of a " + std::to_string(m.image_width) + "x" +
                        std::to_string(m.image_height) + " image (or its box is not inside it), the camera " +
                        std::to_string(view.camera.width) + "x" + std::to_string(view.camera.height));
    CheckRaster(rasterizer.Forward(view.camera, gaussians, depth_options, &images), "depth of " + view.name);
    const std::vector<float> scales =
        MaskScales(view.masks, images.depth, images.alpha, view.camera, options.min_alpha, options.min_mask_points);
    PreparedView pv;
    pv.view = &view;
    const int W = view.camera.width, H = view.camera.height;
    std::vector<std::uint8_t> covered(static_cast<std::size_t>(W) * H, 0);
    for (std::size_t m = 0; m < scales.size(); ++m) {
      if (!std::isfinite(scales[m])) continue;
      pv.masks.push_back(static_cast<int>(m));
      pv.scale.push_back(std::max(scales[m], 1e-6f));
      const ViewMask& mask = view.masks[m];
      pv.area.push_back(static_cast<float>(mask.Area()));
      all_scales.push_back(pv.scale.back());
      for (int cy = 0; cy < mask.box.height; ++cy) {
        const std::uint8_t* row = mask.pixels.ptr<std::uint8_t>(cy);
        for (int cx = 0; cx < mask.box.width; ++cx)
          if (row[cx]) covered[static_cast<std::size_t>(mask.box.y + cy) * W + mask.box.x + cx] = 1;
      }
    }
    for (std::size_t i = 0; i < covered.size(); ++i)
      if (covered[i]) pv.covered_pixels.push_back(static_cast<int>(i));
    report.masks_used += static_cast<int>(pv.masks.size());
    if (pv.covered_pixels.size() >= 2) prepared.push_back(std::move(pv));
  }
  if (prepared.empty())
    throw DataError("no view has a usable mask (every mask lies where the Gaussians render nothing, or is too small)");
  report.views = static_cast<int>(prepared.size());
  const QuantileTransform quantile(all_scales);
  const double max_scale = *std::max_element(all_scales.begin(), all_scales.end());
  {
    std::vector<double> s = all_scales;
    std::sort(s.begin(), s.end());
    for (double q : {0.0, 0.25, 0.5, 0.75, 1.0}) report.mask_scale_quantiles.push_back(s[static_cast<std::size_t>(q * (s.size() - 1))]);
  }

  // Trainable parameters.
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<float> normal(0.f, static_cast<float>(options.init_std));
  std::vector<float> features(N * D);
  for (float& f : features) f = normal(rng);
  Eigen::VectorXf gate_weight(D), gate_bias(D);
  {
    std::uniform_real_distribution<float> u(-1.f, 1.f);  // torch Linear(1, D) init, fan_in 1
    for (int d = 0; d < D; ++d) gate_weight[d] = u(rng);
    for (int d = 0; d < D; ++d) gate_bias[d] = u(rng);
  }
  raster::AdamOptions adam;
  adam.eps = 1e-15;
  raster::AdamMoments m_features, m_gate_weight, m_gate_bias;

  const int k = static_cast<int>(std::min<std::size_t>(options.neighbours, N));
  NeighbourSmoothing<float> smoothing(NearestNeighbours(cloud, k), k, D);
  report.setup_s = setup_timer.TocMs() / 1000.0;
  LogInfo("  " + std::to_string(prepared.size()) + " views, " + std::to_string(report.masks_used) + " of " +
          std::to_string(report.masks_total) + " masks with a 3D scale, setup " + std::to_string(report.setup_s) + " s");

  raster::PixelWeights weights;
  std::vector<std::int64_t> sampled_pixels;
  std::vector<float> smoothed, d_smoothed, d_features;
  std::vector<int> order;
  TicToc train_timer;
  ProgressReporter progress("Training region features", static_cast<std::size_t>(options.iterations));
  for (int it = 0; it < options.iterations; ++it) {
    if (options.time_limit_s > 0 && train_timer.TocMs() / 1000.0 > options.time_limit_s) {
      report.stopped_by_time = true;
      break;
    }
    if (order.empty()) {  // a new epoch over the views, shuffled
      order.resize(prepared.size());
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), rng);
    }
    const PreparedView& pv = prepared[order.back()];
    order.pop_back();
    const FeatureView& view = *pv.view;
    const int W = view.camera.width;

    TicToc timer;
    const int subset = std::min(options.dropout_neighbours, k);
    smoothing.Forward(features, subset, true, rng(), &smoothed);
    report.smoothing_ms += timer.TocMs();

    // Sample pixels covered by masks.
    timer.Tic();
    const int P = std::min<int>(options.pixels_per_iteration, static_cast<int>(pv.covered_pixels.size()));
    std::vector<int> pixels = pv.covered_pixels;
    for (int i = 0; i < P; ++i) {
      std::uniform_int_distribution<std::size_t> pick(i, pixels.size() - 1);
      std::swap(pixels[i], pixels[pick(rng)]);
    }
    pixels.resize(P);
    report.loss_ms += timer.TocMs();

    // Geometry is frozen, so a sampled pixel's feature is sum_i w_i f_i with the rasterizer's
    // blend weights: only the sampled pixels are rendered, and the gradient is the transpose.
    timer.Tic();
    sampled_pixels.assign(pixels.begin(), pixels.end());
    CheckRaster(rasterizer.PixelWeights(view.camera, gaussians, sampled_pixels, &weights),
                "features of " + view.name);
    RowMatrixF F = RowMatrixF::Zero(P, D);
    for (int p = 0; p < P; ++p)
      for (std::uint32_t i = weights.begin[p]; i < weights.begin[p + 1]; ++i)
        F.row(p) += weights.weight[i] *
                    Eigen::Map<const Eigen::RowVectorXf>(&smoothed[std::size_t(weights.gaussian[i]) * D], D);
    report.render_ms += timer.TocMs();

    timer.Tic();
    SampledMasks sampled;
    sampled.Resize(P, static_cast<int>(pv.masks.size()));
    for (std::size_t m = 0; m < pv.masks.size(); ++m) {
      sampled.scale[m] = pv.scale[m];
      sampled.area[m] = pv.area[m];
      const ViewMask& mask = view.masks[pv.masks[m]];
      for (int p = 0; p < P; ++p)
        if (mask.Contains(pixels[p] % W, pixels[p] / W)) sampled.Set(p, static_cast<int>(m));
    }
    // Scales: random masks' scales jittered towards the next smaller one, the smallest, and one
    // above every mask (all masks merge).
    std::vector<SampledScale> scales;
    if (options.loss.form == LossForm::kSaga) {
      std::vector<float> sorted = pv.scale;
      std::sort(sorted.begin(), sorted.end());
      std::uniform_int_distribution<std::size_t> pick(0, sorted.size() - 1);
      std::uniform_real_distribution<double> unit(0.0, 1.0);
      for (int s = 0; s < options.random_scales; ++s) {
        const std::size_t j = pick(rng);
        const double next = j > 0 ? sorted[j - 1] : 0.0;
        const double value = sorted[j] - unit(rng) * (sorted[j] - next);
        scales.push_back({value, quantile(value)});
      }
      scales.push_back({sorted.front(), quantile(sorted.front())});
      const double above = std::max<double>(max_scale, sorted.back()) * 1.1 + 1e-6;
      scales.push_back({above, 1.0});
    }
    const ContrastiveLossResult<float> loss =
        ContrastiveLoss<float>(F, sampled, gate_weight, gate_bias, scales, options.loss, rng());
    report.loss_ms += timer.TocMs();

    timer.Tic();
    d_smoothed.assign(N * D, 0.f);
    for (int p = 0; p < P; ++p)
      for (std::uint32_t i = weights.begin[p]; i < weights.begin[p + 1]; ++i)
        Eigen::Map<Eigen::RowVectorXf>(&d_smoothed[std::size_t(weights.gaussian[i]) * D], D) +=
            weights.weight[i] * loss.d_features.row(p);
    report.backward_ms += timer.TocMs();

    timer.Tic();
    smoothing.Backward(d_smoothed, &d_features);
    raster::AdamStep(adam, static_cast<float>(options.learning_rate), d_features.data(), d_features.size(),
                     features.data(), &m_features);
    if (options.loss.form == LossForm::kSaga) {
      raster::AdamStep(adam, static_cast<float>(options.learning_rate), loss.d_gate_weight.data(), D,
                       gate_weight.data(), &m_gate_weight);
      raster::AdamStep(adam, static_cast<float>(options.learning_rate), loss.d_gate_bias.data(), D, gate_bias.data(),
                       &m_gate_bias);
    }
    report.smoothing_ms += timer.TocMs();
    report.loss.push_back(loss.loss);
    report.pair_loss.push_back(loss.pair_loss);
    report.norm_loss.push_back(loss.norm_loss);
    report.iterations_done = it + 1;
    char extra[64];
    std::snprintf(extra, sizeof extra, "loss %.4f", loss.loss);
    progress.Update(static_cast<std::size_t>(it + 1), extra);
  }
  progress.Finish();
  report.train_s = train_timer.TocMs() / 1000.0;

  // Saved form: mean of the normalised features of all k neighbours (not re-normalised).
  TicToc finalize_timer;
  smoothing.Forward(features, k, false, 0, &smoothed);
  GaussianCloud out = cloud;
  for (std::size_t i = 0; i < N; ++i) std::copy_n(&smoothed[i * D], D, out[i].feat);
  report.gate_weight.assign(gate_weight.data(), gate_weight.data() + D);
  report.gate_bias.assign(gate_bias.data(), gate_bias.data() + D);
  report.finalize_s = finalize_timer.TocMs() / 1000.0;
  if (report_out) *report_out = std::move(report);
  return out;
}

FeaturePca::FeaturePca(const GaussianCloud& cloud) {
  std::vector<int> use;
  for (std::size_t i = 0; i < cloud.size(); ++i)
    if (ActivatedOpacity(cloud[i]) >= 0.5f) use.push_back(static_cast<int>(i));
  if (use.size() < 3)
    for (std::size_t i = 0; i < cloud.size(); ++i) use.push_back(static_cast<int>(i));
  Eigen::MatrixXd X(use.size(), kFeatureDim);
  for (std::size_t r = 0; r < use.size(); ++r)
    for (int d = 0; d < kFeatureDim; ++d) X(r, d) = cloud[use[r]].feat[d];
  const Eigen::VectorXd mean = X.colwise().mean().transpose();
  Eigen::MatrixXd centred = X.rowwise() - mean.transpose();
  const Eigen::MatrixXd cov = centred.transpose() * centred / std::max<double>(1, use.size());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  mean_ = mean.cast<float>();
  for (int c = 0; c < 3; ++c) {
    Eigen::VectorXd v = eig.eigenvectors().col(kFeatureDim - 1 - c);
    // Deterministic sign: the largest-magnitude entry positive.
    Eigen::Index arg;
    v.cwiseAbs().maxCoeff(&arg);
    if (v[arg] < 0) v = -v;
    basis_.row(c) = v.transpose().cast<float>();
    std::vector<double> proj(use.size());
    for (std::size_t r = 0; r < use.size(); ++r) proj[r] = centred.row(r).dot(v);
    std::sort(proj.begin(), proj.end());
    if (proj.empty()) proj.push_back(0);
    lo_[c] = static_cast<float>(proj[static_cast<std::size_t>(0.02 * (proj.size() - 1))]);
    hi_[c] = static_cast<float>(proj[static_cast<std::size_t>(0.98 * (proj.size() - 1))]);
    if (!(hi_[c] > lo_[c])) hi_[c] = lo_[c] + 1e-6f;
  }
}

cv::Mat FeaturePca::Render(const GaussianCloud& cloud, const raster::RasterCamera& camera, int num_threads) const {
  raster::RasterizerOptions ro_options;
  ro_options.num_threads = num_threads;
  raster::Rasterizer rasterizer(ro_options);
  raster::Gaussians g = raster::ToRasterGaussians(cloud, 0, true);
  g.sh_rest.clear();
  raster::RenderOptions ro;
  ro.rgb = false;
  ro.alpha = true;
  ro.features = true;
  raster::RenderImages images;
  CheckRaster(rasterizer.Forward(camera, g, ro, &images), "feature image");
  const int W = camera.width, H = camera.height;
  const std::size_t plane = static_cast<std::size_t>(W) * H;
  cv::Mat rgb(H, W, CV_32FC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * W + x;
      const float a = images.alpha[i];
      if (a < 1e-3f) continue;
      Eigen::Matrix<float, kFeatureDim, 1> f;
      for (int d = 0; d < kFeatureDim; ++d) f[d] = images.features[d * plane + i] / a;
      const Eigen::Vector3f c = basis_ * (f - mean_);
      cv::Vec3f& px = rgb.at<cv::Vec3f>(y, x);
      for (int k = 0; k < 3; ++k) px[k] = a * std::clamp((c[k] - lo_[k]) / (hi_[k] - lo_[k]), 0.f, 1.f);
    }
  return rgb;
}

}  // namespace pugs::region
