// pugs_reconstruct: train 3D Gaussians with the PUGS/PGSR geometry regularisers from posed
// images (COLMAP model or transforms.json), on the CPU.
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/mesh.h"
#include "pugs/io/scene.h"
#include "pugs/raster/gaussian_cloud.h"
#include "pugs/reconstruct/evaluation.h"
#include "pugs/reconstruct/setup.h"
#include "pugs/reconstruct/trainer.h"

namespace fs = std::filesystem;
using namespace pugs;
using namespace pugs::reconstruct;

namespace {

struct ReconstructAppOptions {
  double max_minutes = 0;  ///< 0 = no time limit.
  int downscale = 1;
  int max_image_side = 1600;  ///< Longer image side trained on at most (0 = no limit), as 3DGS.
  std::string background = "black";
  std::string geometry_weight_form = "code";  ///< code | paper
  std::string alpha_loss_form = "image";      ///< image (code) | opacity (paper)
  bool eval = false;
  int eval_hold_every = 8;
  int checkpoint_every = 0;
  bool resume = false;
  std::string resume_from;
  double opaque_threshold = 0.5;  ///< Gaussians counted as surface for the Chamfer distance.
  std::string max_radius_from = "observed";  ///< observed (PGSR) | visible (3DGS)

  bool Check() const {
    PUGS_CHECK_OPTION_GE(max_minutes, 0.0);
    PUGS_CHECK_OPTION_GE(downscale, 1);
    PUGS_CHECK_OPTION_GE(max_image_side, 0);
    PUGS_CHECK_OPTION_GE(eval_hold_every, 2);
    PUGS_CHECK_OPTION_GE(checkpoint_every, 0);
    PUGS_CHECK_OPTION(geometry_weight_form == "code" || geometry_weight_form == "paper",
                      "--geometry-weight-form must be code or paper");
    PUGS_CHECK_OPTION(alpha_loss_form == "image" || alpha_loss_form == "opacity",
                      "--alpha-loss-form must be image or opacity");
    PUGS_CHECK_OPTION(max_radius_from == "observed" || max_radius_from == "visible",
                      "--max-radius-from must be observed or visible");
    PUGS_CHECK_OPTION_GT(opaque_threshold, 0.0);
    PUGS_CHECK_OPTION_LT(opaque_threshold, 1.0);
    return true;
  }
};

void ParseBackground(const std::string& text, float out[3]) {
  if (text == "black") {
    out[0] = out[1] = out[2] = 0;
    return;
  }
  if (text == "white") {
    out[0] = out[1] = out[2] = 1;
    return;
  }
  std::stringstream ss(text);
  std::string item;
  int k = 0;
  while (std::getline(ss, item, ',')) {
    if (k >= 3) break;
    try {
      out[k++] = std::stof(item);
    } catch (...) {
      k = 0;
      break;
    }
  }
  if (k != 3) throw OptionError("invalid option: --background must be black, white or r,g,b in [0, 1]: " + text);
}

// The files the final write replaces (WriteFolderAtomically); everything else in OUTDIR, such
// as checkpoint.bin, is carried over.
bool OwnedOutput(const std::string& name) {
  return name == "gaussians.pcd" || name == "point_cloud.ply" || name == "loss_curve.png" ||
         name == "training.json";
}

void CheckWritableFolder(const fs::path& folder) {
  CheckFolderCanBeWrittenAtomically(folder, OwnedOutput);  // before minutes of training
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) throw DataError(folder, "cannot create the output folder: " + ec.message());
  const fs::path probe = folder / ".pugs_reconstruct_write_test";
  WriteTextAtomically(probe, "");  // throws DataError if the folder is not writable
  fs::remove(probe, ec);
}

std::vector<float> LoadGtPlane(const fs::path& path, int downscale, int channels, double scale, double offset,
                               int width, int height) {
  if (!fs::exists(path)) return {};
  const io::Image im = io::LoadImage(path, downscale);
  if (im.rgb.cols != width || im.rgb.rows != height) return {};
  const size_t plane = size_t(width) * height;
  std::vector<float> out(channels * plane);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const cv::Vec3f p = im.rgb.at<cv::Vec3f>(y, x);
      for (int c = 0; c < channels; ++c) out[c * plane + size_t(y) * width + x] = float(p[c] * scale + offset);
    }
  return out;
}

std::string LossCurvePng(const std::vector<IterationRecord>& history, const TrainOptions& o) {
  const int W = 900, H = 420, left = 70, right = 20, top = 30, bottom = 40;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  // Photometric loss (log scale, 50-iteration moving average) and the weighted geometry term.
  std::vector<double> photo, geo;
  for (const IterationRecord& r : history) {
    photo.push_back((1 - o.ssim_weight) * r.l1 + o.ssim_weight * (1 - r.ssim));
    geo.push_back(o.geometry_weight * r.geometry);
  }
  // Moving average over the last 50 iterations, starting where the term starts (the geometry
  // term is zero before --geometry-from).
  auto smooth = [](const std::vector<double>& v) {
    std::vector<double> s(v.size(), 0.0);
    size_t first = 0;
    while (first < v.size() && v[first] == 0) ++first;
    double sum = 0;
    for (size_t i = first; i < v.size(); ++i) {
      sum += v[i];
      if (i >= first + 50) sum -= v[i - 50];
      s[i] = sum / double(std::min<size_t>(i - first + 1, 50));
    }
    return s;
  };
  photo = smooth(photo);
  geo = smooth(geo);
  double lo = 1e30, hi = -1e30;
  for (double v : photo)
    if (v > 0) lo = std::min(lo, std::log10(v)), hi = std::max(hi, std::log10(v));
  for (double v : geo)
    if (v > 0) lo = std::min(lo, std::log10(v)), hi = std::max(hi, std::log10(v));
  if (!(hi > lo)) lo = -3, hi = 0;
  lo = std::floor(lo);
  hi = std::ceil(hi);
  auto px = [&](size_t i) { return left + int((W - left - right) * double(i) / std::max<size_t>(history.size() - 1, 1)); };
  auto py = [&](double v) { return top + int((H - top - bottom) * (hi - std::log10(std::max(v, 1e-12))) / (hi - lo)); };
  cv::rectangle(img, {left, top}, {W - right, H - bottom}, cv::Scalar(0, 0, 0));
  for (double d = lo; d <= hi; d += 1) {
    const int y = py(std::pow(10, d));
    cv::line(img, {left, y}, {W - right, y}, cv::Scalar(220, 220, 220));
    cv::putText(img, "1e" + std::to_string(int(d)), {8, y + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0));
  }
  auto draw = [&](const std::vector<double>& v, const cv::Scalar& colour) {
    for (size_t i = 1; i < v.size(); ++i)
      if (v[i - 1] > 0 && v[i] > 0) cv::line(img, {px(i - 1), py(v[i - 1])}, {px(i), py(v[i])}, colour, 1, cv::LINE_AA);
  };
  draw(photo, cv::Scalar(200, 80, 0));
  draw(geo, cv::Scalar(0, 120, 0));
  cv::putText(img, "0.8 L1 + 0.2 (1 - SSIM)", {left + 10, top + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(200, 80, 0));
  cv::putText(img, "geometry term x weight", {left + 250, top + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 120, 0));
  cv::putText(img, "iteration " + std::to_string(history.empty() ? 0 : history.back().iteration), {W - 200, H - 12},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0));
  std::vector<uchar> png;
  cv::imencode(".png", img, png);
  return std::string(png.begin(), png.end());
}

}  // namespace

int main(int argc, char** argv) {
  App app({"pugs_reconstruct",
           "Train 3D Gaussians (CPU 3DGS with the PGSR depth-normal and 0/1 alpha losses) from posed images.",
           "pugs_reconstruct SCENE OUTDIR [options]",
           "pugs_reconstruct samples/scenes/pugs_mug_0001 out/mug --eval"});
  std::string scene_path, out_path;
  TrainOptions train;
  InitOptions init;
  ReconstructAppOptions opt;
  bool no_geometry = false, no_alpha = false;
  auto& cli = app.cli();
  cli.add_option("scene", scene_path, "Scene: COLMAP model or folder with transforms.json")->required();
  cli.add_option("outdir", out_path, "Output folder (gaussians.pcd, point_cloud.ply, training.json, loss_curve.png)")->required();
  cli.add_option("--iterations", train.iterations, "Training iterations (reference 30000)");
  cli.add_option("--max-minutes", opt.max_minutes, "Stop after this many minutes of training (0 = no limit)");
  cli.add_option("--downscale", opt.downscale, "Integer image downscale factor");
  cli.add_option("--max-image-side", opt.max_image_side,
                 "Raise the downscale factor until every image's longer side is at most this many pixels "
                 "(0 = no limit; 3DGS rescales to 1600 too)");
  cli.add_option("--background", opt.background, "Background colour: black (reference), white or r,g,b");
  cli.add_option("--seed", train.seed, "Random seed (results are deterministic given seed and --threads)");
  cli.add_option("--init", init.method, "Initial points: auto, colmap, hull (alpha masks), volume (cameras)");
  cli.add_option("--init-points", init.num_points, "Random initial points for hull/volume");
  cli.add_option(
      "--init-shell-px", init.shell_px,
      "Hull: keep only initial points within this many pixels of some view's mask boundary, i.e. near "
      "the hull's surface (0 = anywhere inside the hull)");
  cli.add_option("--max-gaussians", train.max_gaussians, "Hard cap on the Gaussian count");
  cli.add_option("--sh-degree", train.max_sh_degree, "Highest SH degree (0-3)");
  cli.add_option("--sh-increase-every", train.sh_increase_every, "Raise the SH degree every N iterations");
  cli.add_option("--densify-from", train.densify_from, "Densify after this iteration");
  cli.add_option("--densify-until", train.densify_until, "Densify (and reset opacity) before this iteration");
  cli.add_option("--densify-every", train.densify_every, "Densification interval");
  cli.add_option("--densify-grad-threshold", train.densify_grad_threshold, "Mean view-space gradient to densify");
  cli.add_option("--densify-abs-grad-threshold", train.densify_abs_grad_threshold, "AbsGS gradient to split");
  cli.add_option("--opacity-reset-every", train.opacity_reset_every, "Opacity reset interval");
  cli.add_option("--max-radius-from", opt.max_radius_from,
                 "Densification's max screen radius from: observed (PGSR: Gaussians hitting a pixel while its "
                 "transmittance > 0.5) or visible (3DGS: every Gaussian in the view)");
  cli.add_option("--prune-max-screen-radius", train.prune_max_screen_radius,
                 "Prune Gaussians with a larger max screen radius (pixels) after the first opacity reset");
  cli.add_option("--prune-max-world-scale", train.prune_max_world_scale,
                 "Prune Gaussians with a larger max scale (x scene extent) after the first opacity reset");
  cli.add_option("--floater-prune-from", train.floater_prune_from,
                 "Prune floaters (Gaussians in front of the rendered surface in most views) at this iteration "
                 "and every --floater-prune-every after it, up to --densify-until (0 = never; e.g. 1000)");
  cli.add_option("--floater-prune-every", train.floater_prune_every, "Floater pruning interval");
  cli.add_option("--floater-tolerance", train.floater_tolerance,
                 "A centre this far (x scene extent) in front of a view's rendered depth is in free space there");
  cli.add_option("--floater-free-fraction", train.floater_free_fraction,
                 "Prune a Gaussian in free space in more than this fraction of the views that see it");
  cli.add_flag("--no-geometry-loss", no_geometry, "Disable the PGSR depth-normal loss");
  cli.add_option("--geometry-weight", train.geometry_weight, "Weight of the depth-normal loss (reference 0.015)");
  cli.add_option("--geometry-from", train.geometry_from, "Depth-normal loss after this iteration");
  cli.add_option("--geometry-weight-form", opt.geometry_weight_form, "Edge weight: code ((1-grad)^5, eroded) or paper (grad^5)");
  cli.add_flag("--no-alpha-loss", no_alpha, "Disable the 0/1 loss");
  cli.add_option("--alpha-weight", train.alpha_weight, "Weight of the 0/1 loss (reference 0.001)");
  cli.add_option("--alpha-loss-form", opt.alpha_loss_form, "0/1 loss on: image (rendered alpha, code) or opacity (per Gaussian, paper)");
  cli.add_flag("--eval", opt.eval, "Hold out every 8th view and report PSNR, SSIM, depth and normal errors");
  cli.add_option("--eval-hold-every", opt.eval_hold_every, "With --eval, hold out views i % N == 0");
  cli.add_option("--checkpoint-every", opt.checkpoint_every, "Write OUTDIR/checkpoint.bin every N iterations (0 = never)");
  cli.add_flag("--resume", opt.resume, "Resume from OUTDIR/checkpoint.bin");
  cli.add_option("--resume-from", opt.resume_from, "Resume from this checkpoint file");
  cli.add_option("--opaque-threshold", opt.opaque_threshold, "Opacity above which centres count for the Chamfer distance");

  return app.Run(argc, argv, [&] {
    TicToc total_timer;
    train.geometry_loss = !no_geometry;
    train.alpha_loss = !no_alpha;
    train.threads = app.threads();
    train.edge_weight_form = opt.geometry_weight_form == "paper" ? EdgeWeightForm::kPaper : EdgeWeightForm::kCode;
    train.alpha_loss_on_opacities = opt.alpha_loss_form == "opacity";
    train.radius_from_observed = opt.max_radius_from == "observed";
    init.seed = train.seed;
    init.opacity = 0.1f;
    ParseBackground(opt.background, train.background);
    CheckOptions(opt);
    CheckOptions(train);
    CheckOptions(init);
    const fs::path outdir(out_path);

    TicToc timer;
    LogHighlight("Loading scene " + scene_path);
    const io::Scene scene = io::LoadScene(scene_path);
    // One factor for every view, so that a camera shared by several views stays one camera.
    int downscale = opt.downscale;
    for (const io::View& v : scene.views)
      downscale = std::max(
          downscale, io::DownscaleToFit(v.camera.width, v.camera.height, opt.max_image_side, opt.downscale));
    if (downscale > opt.downscale)
      LogInfo("  downscaling the images " + std::to_string(downscale) + "x (--downscale " +
              std::to_string(opt.downscale) + ") so that no side exceeds --max-image-side " +
              std::to_string(opt.max_image_side));
    std::vector<TrainingView> all = LoadTrainingViews(scene, downscale, train.background);
    size_t image_bytes = 0;
    for (const TrainingView& v : all)
      image_bytes += (v.rgb.size() * 4 / 3 + v.alpha.size()) * sizeof(float);  // + the edge weight
    timer.LogDone(all.size(), "views (" + std::to_string(image_bytes >> 20) + " MB of images)");
    // Moved, not copied: the images are most of the memory a large scene needs.
    std::vector<TrainingView> train_views, test_views;
    for (size_t i = 0; i < all.size(); ++i)
      (opt.eval && i % opt.eval_hold_every == 0 ? test_views : train_views).push_back(std::move(all[i]));
    std::vector<TrainingView>().swap(all);
    if (train_views.empty()) throw DataError(scene.root, "no training views left after holding out views for --eval");
    const size_t num_train_views = train_views.size();
    const double load_ms = timer.TocMs();

    timer.Tic();
    LogHighlight("Initialising");
    std::vector<float> xyz, rgb;
    const std::string init_used = InitialPoints(scene, train_views, init, &xyz, &rgb);
    const std::vector<size_t> blind = ViewsSeeingNothing(train_views, xyz);
    if (!blind.empty())
      throw DataError(scene.root, "camera of view " + train_views[blind[0]].name + " sees none of the " +
                                      std::to_string(xyz.size() / 3) + " initial points (" + init_used + ")");
    const double extent = CameraExtent(train_views);
    Trainer trainer(train, std::move(train_views), extent, InitialGaussians(xyz, rgb, init.opacity));
    timer.LogDone(xyz.size() / 3, "initial points (" + init_used + ")");
    const fs::path checkpoint = outdir / "checkpoint.bin";
    if (opt.resume || !opt.resume_from.empty()) {
      const fs::path from = opt.resume_from.empty() ? checkpoint : fs::path(opt.resume_from);
      if (!fs::exists(from)) throw DataError(from, "no checkpoint to resume from");
      trainer.LoadCheckpoint(from);
      LogInfo("  resumed at iteration " + std::to_string(trainer.iteration()));
    }
    const double init_ms = timer.TocMs();
    // Only now that the inputs are known good: an output folder we cannot write to fails
    // before the training, and a bad scene leaves no folder behind.
    CheckWritableFolder(outdir);

    timer.Tic();
    LogHighlight("Training " + std::to_string(train.iterations) + " iterations on " +
                 std::to_string(num_train_views) + " views");
    bool stopped_by_time = false;
    {
      ProgressReporter progress("  iteration", size_t(train.iterations));
      while (!trainer.done()) {
        const IterationRecord r = trainer.Step();
        std::ostringstream extra;
        extra.precision(4);
        extra << "loss " << r.loss << " gaussians " << r.num_gaussians;
        progress.Update(size_t(r.iteration), extra.str());
        if (opt.checkpoint_every > 0 && r.iteration % opt.checkpoint_every == 0) trainer.SaveCheckpoint(checkpoint);
        if (opt.max_minutes > 0 && timer.TocMs() > opt.max_minutes * 60000.0) {
          stopped_by_time = true;
          break;
        }
      }
      progress.Finish();
    }
    const double train_ms = timer.TocMs();
    if (stopped_by_time) LogWarn("stopped by --max-minutes at iteration " + std::to_string(trainer.iteration()));

    // Evaluation.
    timer.Tic();
    nlohmann::ordered_json eval = nlohmann::ordered_json::object();
    double depth_scale_m = 0;
    const fs::path gt_json = scene.root / "ground_truth.json";
    if (fs::exists(gt_json)) {
      try {
        depth_scale_m = nlohmann::json::parse(ReadTextFile(gt_json)).value("depth_scale_m", 0.0);
      } catch (const nlohmann::json::exception&) {
        LogWarn(gt_json.string() + ": unreadable, no depth ground truth");
      }
    }
    if (!test_views.empty()) {
      raster::ImageLossOptions so;
      so.ssim_weight = 1;
      raster::ImageLoss ssim(so);
      double psnr = 0, ssim_sum = 0, depth_err = 0, normal_err = 0;
      size_t geometry_views = 0;
      nlohmann::ordered_json per_view = nlohmann::ordered_json::array();
      for (const TrainingView& v : test_views) {
        const raster::RenderImages im = trainer.Render(v.camera);
        const double p = Psnr(im.rgb.data(), v.rgb.data(), v.rgb.size());
        std::vector<float> clamped = im.rgb;
        for (float& c : clamped) c = std::clamp(c, 0.f, 1.f);
        ssim.Compute(clamped.data(), v.rgb.data(), 3, v.camera.width, v.camera.height, nullptr);
        psnr += p;
        ssim_sum += ssim.last_ssim();
        nlohmann::ordered_json entry = {{"name", v.name}, {"psnr", p}, {"ssim", ssim.last_ssim()}};
        if (depth_scale_m > 0) {
          const auto depth = LoadGtPlane(scene.root / "gt" / "depth" / v.name, downscale, 1,
                                         65535.0 * depth_scale_m, 0, v.camera.width, v.camera.height);
          const auto normal = LoadGtPlane(scene.root / "gt" / "normal" / v.name, downscale, 3, 2.0, -1.0,
                                          v.camera.width, v.camera.height);
          if (!depth.empty() && !normal.empty()) {
            const GeometryErrors e = CompareGeometry(im, depth, normal);
            entry["depth_abs_m"] = e.depth_abs_m;
            entry["normal_deg"] = e.normal_deg;
            entry["covered_fraction"] = e.gt_pixels ? double(e.pixels) / e.gt_pixels : 0.0;
            depth_err += e.depth_abs_m;
            normal_err += e.normal_deg;
            ++geometry_views;
          }
        }
        per_view.push_back(entry);
      }
      eval["held_out_views"] = test_views.size();
      eval["psnr"] = psnr / test_views.size();
      eval["ssim"] = ssim_sum / test_views.size();
      if (geometry_views > 0) {
        eval["depth_abs_m"] = depth_err / geometry_views;
        eval["normal_deg"] = normal_err / geometry_views;
      }
      eval["views"] = per_view;
      LogInfo("  held-out PSNR " + std::to_string(eval["psnr"].get<double>()) + " dB, SSIM " +
              std::to_string(eval["ssim"].get<double>()));
    }
    const raster::Gaussians& g = trainer.gaussians();
    const fs::path mesh_path = scene.root / "mesh.ply";
    if (fs::exists(mesh_path)) {
      std::vector<float> opaque;
      for (size_t i = 0; i < g.size(); ++i)
        if (1 / (1 + std::exp(-g.opacity_logits[i])) > opt.opaque_threshold)
          opaque.insert(opaque.end(), &g.positions[3 * i], &g.positions[3 * i] + 3);
      if (opaque.empty()) {
        LogWarn("no Gaussian is opaque enough for the Chamfer distance");
      } else {
        const ChamferResult c = ChamferToMesh(opaque, io::LoadTriangleMesh(mesh_path));
        eval["chamfer_m"] = c.chamfer;
        eval["centres_to_mesh_m"] = c.points_to_mesh;
        eval["mesh_to_centres_m"] = c.mesh_to_points;
        eval["opaque_gaussians"] = c.num_points;
        LogInfo("  Chamfer distance " + std::to_string(c.chamfer) + " m (" + std::to_string(c.num_points) +
                " opaque centres)");
      }
    }
    const double eval_ms = timer.TocMs();

    // Outputs: the folder is written as a whole at the end (a kill never leaves files of two
    // runs); training.json marks a finished run. checkpoint.bin is not among the files this
    // writes, so the one the run wrote into OUTDIR (or an earlier one) is carried over for
    // --resume.
    timer.Tic();
    LogHighlight("Saving to " + outdir.string());
    GaussianCloud cloud;
    cloud.resize(g.size());
    if (!raster::CopyToCloud(g, &cloud)) throw DataError(outdir, "internal error: cloud conversion failed");
    io::PlyWriteOptions ply;
    ply.comment = "pugs_reconstruct " + VersionString() + " iteration " + std::to_string(trainer.iteration());
    const std::string loss_curve = LossCurvePng(trainer.history(), train);

    nlohmann::ordered_json j;
    j["tool"] = "pugs_reconstruct " + VersionString();
    j["scene"] = scene_path;
    j["options"] = {{"iterations", train.iterations},
                    {"max_minutes", opt.max_minutes},
                    {"downscale", opt.downscale},
                    {"max_image_side", opt.max_image_side},
                    {"background", {train.background[0], train.background[1], train.background[2]}},
                    {"seed", train.seed},
                    {"threads", train.threads},
                    {"init", init.method},
                    {"init_points", init.num_points},
                    {"init_shell_px", init.shell_px},
                    {"max_gaussians", train.max_gaussians},
                    {"max_sh_degree", train.max_sh_degree},
                    {"sh_increase_every", train.sh_increase_every},
                    {"densify_from", train.densify_from},
                    {"densify_until", train.densify_until},
                    {"densify_every", train.densify_every},
                    {"densify_grad_threshold", train.densify_grad_threshold},
                    {"densify_abs_grad_threshold", train.densify_abs_grad_threshold},
                    {"opacity_reset_every", train.opacity_reset_every},
                    {"max_radius_from", opt.max_radius_from},
                    {"prune_max_screen_radius", train.prune_max_screen_radius},
                    {"prune_max_world_scale", train.prune_max_world_scale},
                    {"floater_prune_from", train.floater_prune_from},
                    {"floater_prune_every", train.floater_prune_every},
                    {"floater_tolerance", train.floater_tolerance},
                    {"floater_free_fraction", train.floater_free_fraction},
                    {"geometry_loss", train.geometry_loss},
                    {"geometry_weight", train.geometry_weight},
                    {"geometry_from", train.geometry_from},
                    {"geometry_weight_form", opt.geometry_weight_form},
                    {"alpha_loss", train.alpha_loss},
                    {"alpha_weight", train.alpha_weight},
                    {"alpha_loss_form", opt.alpha_loss_form},
                    {"eval", opt.eval}};
    j["init_method"] = init_used;
    j["initial_points"] = xyz.size() / 3;
    j["scene_extent"] = extent;
    j["downscale_used"] = downscale;
    j["train_views"] = num_train_views;
    j["iterations_done"] = trainer.iteration();
    j["stopped_by_time"] = stopped_by_time;
    j["num_gaussians"] = g.size();
    size_t floaters = 0;
    for (const IterationRecord& r : trainer.history()) floaters += r.floaters_pruned;
    j["floaters_pruned"] = floaters;
    j["timings_s"] = {{"load", load_ms / 1000}, {"init", init_ms / 1000}, {"train", train_ms / 1000},
                      {"eval", eval_ms / 1000}, {"total", total_timer.TocMs() / 1000}};
    nlohmann::ordered_json losses;
    std::vector<double> loss, l1, ssim, geometry, zero_one, ms;
    std::vector<size_t> count;
    for (const IterationRecord& r : trainer.history()) {
      loss.push_back(r.loss), l1.push_back(r.l1), ssim.push_back(r.ssim), geometry.push_back(r.geometry);
      zero_one.push_back(r.zero_one), ms.push_back(r.ms), count.push_back(r.num_gaussians);
    }
    losses = {{"loss", loss}, {"l1", l1}, {"ssim", ssim}, {"geometry", geometry}, {"zero_one", zero_one},
              {"num_gaussians", count}, {"ms", ms}};
    j["per_iteration"] = losses;
    j["eval"] = eval;
    WriteFolderAtomically(
        outdir,
        [&](const fs::path& staging) {
          io::SaveGaussianPcd(staging / "gaussians.pcd", cloud);
          io::SaveGaussianPly(staging / "point_cloud.ply", cloud, ply);
          WriteTextAtomically(staging / "loss_curve.png", loss_curve);
          WriteTextAtomically(staging / "training.json", j.dump(1));
        },
        OwnedOutput);
    timer.LogDone(g.size(), "Gaussians");
  });
}
