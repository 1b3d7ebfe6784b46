// pugs_region_features: trains the 32-d region feature of every Gaussian (geometry frozen) with
// the contrastive loss on the masks of each view; writes OUTDIR/gaussians.pcd (features filled),
// OUTDIR/features/<view>.png (features projected to RGB by PCA) and OUTDIR/region_features.json.
#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "pugs/masks/mask_set.h"
#include "pugs/region/region_features.h"

namespace {

struct RegionAppOptions {
  pugs::region::RegionFeatureOptions train;
  std::string loss = "saga";
  int feature_images = 8;  ///< Views with a PCA image; -1 = all.

  bool Check() const {
    PUGS_CHECK_OPTION(loss == "saga" || loss == "paper", "--loss must be saga or paper");
    PUGS_CHECK_OPTION_GE(feature_images, -1);
    return train.Check();
  }
};

nlohmann::json OptionsJson(const RegionAppOptions& o) {
  const auto& t = o.train;
  return {{"loss", o.loss},
          {"iterations", t.iterations},
          {"pixels_per_iteration", t.pixels_per_iteration},
          {"random_scales", t.random_scales},
          {"learning_rate", t.learning_rate},
          {"neighbours", t.neighbours},
          {"dropout_neighbours", t.dropout_neighbours},
          {"norm_weight", t.loss.norm_weight},
          {"init_std", t.init_std},
          {"min_mask_points", t.min_mask_points},
          {"min_alpha", t.min_alpha},
          {"time_limit_s", t.time_limit_s},
          {"seed", t.seed},
          {"feature_images", o.feature_images}};
}

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_region_features",
                 "Train the region-aware feature of each Gaussian (geometry frozen) from per-view masks.",
                 "pugs_region_features GAUSSIANS SCENE MASKS OUTDIR [options]",
                 "pugs_region_features recon/gaussians.pcd samples/scenes/pugs_stool_0002 masks/ out/features"});
  std::string input, scene_path, masks_dir, outdir;
  RegionAppOptions options;
  auto& t = options.train;
  auto& cli = app.cli();
  cli.add_option("gaussians", input, "Gaussian cloud (.pcd/.ply/.splat), e.g. from pugs_reconstruct")->required();
  cli.add_option("scene", scene_path, "Scene folder or transforms.json (the cameras of the masks)")->required();
  cli.add_option("masks", masks_dir, "Mask folder written by pugs_masks (masks.json)")->required();
  cli.add_option("outdir", outdir, "Output folder (gaussians.pcd, features/, region_features.json)")->required();
  cli.add_option("--loss", options.loss, "saga (reference code: scale-aware) or paper (the paper's two-line form)")
      ->capture_default_str();
  cli.add_option("--iterations", t.iterations, "Training iterations, one view each (reference 10000)")
      ->capture_default_str();
  cli.add_option("--pixels", t.pixels_per_iteration, "Mask-covered pixels sampled per iteration")->capture_default_str();
  cli.add_option("--scales", t.random_scales, "saga: random mask scales per iteration (+ smallest + above all)")
      ->capture_default_str();
  cli.add_option("--lr", t.learning_rate, "Adam learning rate of the features and the scale gate")
      ->capture_default_str();
  cli.add_option("--neighbours", t.neighbours, "k of the kNN feature smoothing (1 = none)")->capture_default_str();
  cli.add_option("--dropout", t.dropout_neighbours, "Random neighbours averaged per iteration (of --neighbours)")
      ->capture_default_str();
  cli.add_option("--norm-weight", t.loss.norm_weight, "Weight of the feature-norm term")->capture_default_str();
  cli.add_option("--min-mask-points", t.min_mask_points, "Masks with fewer rendered-depth pixels are not used")
      ->capture_default_str();
  cli.add_option("--time-limit", t.time_limit_s, "Stop training after this many seconds (0 = no limit)")
      ->capture_default_str();
  cli.add_option("--seed", t.seed, "Random seed (initial features, views, pixels, scales)")->capture_default_str();
  cli.add_option("--feature-images", options.feature_images, "Views to write a PCA feature image for (-1 = all)")
      ->capture_default_str();

  return app.Run(argc, argv, [&] {
    t.loss.form = options.loss == "paper" ? pugs::region::LossForm::kPaper : pugs::region::LossForm::kSaga;
    t.num_threads = app.threads();
    pugs::CheckOptions(options);
    const std::filesystem::path out(outdir);
    if (std::filesystem::exists(out) && !std::filesystem::is_directory(out))
      throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);
    // The files the final write replaces; the folder is refused now, not after the training.
    const auto owned = [](const std::string& name) {
      return name == "gaussians.pcd" || name == "features" || name == "region_features.json";
    };
    pugs::CheckFolderCanBeWrittenAtomically(out, owned);
    pugs::TicToc total;

    pugs::TicToc timer;
    pugs::LogHighlight("Loading " + input + " ");
    const pugs::GaussianCloud cloud = pugs::io::LoadGaussians(input);
    timer.LogDone(cloud.size(), "Gaussians");
    if (cloud.empty()) throw pugs::DataError(input, "the cloud has no Gaussians");
    timer.Tic();
    pugs::LogHighlight("Loading " + scene_path + " ");
    const pugs::io::Scene scene = pugs::io::LoadScene(scene_path);
    timer.LogDone(scene.views.size(), "views");
    timer.Tic();
    pugs::LogHighlight("Loading " + masks_dir + " ");
    const std::vector<pugs::region::FeatureView> views = pugs::region::MatchMasksToViews(scene, masks_dir);
    std::size_t num_masks = 0;
    for (const auto& v : views) num_masks += v.masks.size();
    timer.LogDone(num_masks, "masks in " + std::to_string(views.size()) + " views");

    pugs::LogHighlight("Training region features (" + options.loss + ")");
    pugs::region::RegionFeatureReport report;
    pugs::GaussianCloud trained;
    try {
      trained = pugs::region::TrainRegionFeatures(cloud, views, t, &report);
    } catch (const pugs::DataError& e) {
      if (!e.file().empty()) throw;
      // Masks against renders of the cloud: name the masks, and the cloud beside them.
      throw pugs::DataError(masks_dir, std::string(e.what()) + " with the Gaussians of " + input);
    }
    pugs::LogInfo("  " + std::to_string(report.iterations_done) + " iterations in " + std::to_string(report.train_s) +
                  " s; final loss " + (report.loss.empty() ? std::string("-") : std::to_string(report.loss.back())));

    // Feature images (computed before anything is written).
    timer.Tic();
    std::vector<std::pair<std::string, cv::Mat>> pngs;
    if (options.feature_images != 0) {
      pugs::LogHighlight("Rendering feature images ");
      const pugs::region::FeaturePca pca(trained);
      const std::size_t count = options.feature_images < 0
                                    ? views.size()
                                    : std::min<std::size_t>(views.size(), static_cast<std::size_t>(options.feature_images));
      for (std::size_t i = 0; i < count; ++i) {
        // Spread over the views when only some are asked for.
        const std::size_t v = count == views.size() ? i : i * views.size() / count;
        pngs.emplace_back(std::filesystem::path(views[v].name).stem().string() + ".png",
                          pca.Render(trained, views[v].camera, app.threads()));
      }
      timer.LogDone(pngs.size(), "images");
    }

    timer.Tic();
    pugs::LogHighlight("Saving to " + outdir + " ");
    nlohmann::json images = nlohmann::json::array();
    for (const auto& [name, rgb] : pngs) images.push_back("features/" + name);
    nlohmann::json doc = {
        {"format", "pugs.region_features/1"},
        {"tool", "pugs_region_features " + pugs::VersionString()},
        {"inputs", {{"gaussians", input}, {"scene", scene_path}, {"masks", masks_dir}}},
        {"options", OptionsJson(options)},
        {"num_gaussians", trained.size()},
        {"views", report.views},
        {"masks_total", report.masks_total},
        {"masks_used", report.masks_used},
        {"mask_scale_quantiles_m", report.mask_scale_quantiles},
        {"iterations_done", report.iterations_done},
        {"stopped_by_time", report.stopped_by_time},
        {"loss", report.loss},
        {"pair_loss", report.pair_loss},
        {"norm_loss", report.norm_loss},
        {"scale_gate", {{"weight", report.gate_weight}, {"bias", report.gate_bias}}},
        {"timings_s",
         {{"setup", report.setup_s},
          {"train", report.train_s},
          {"finalize", report.finalize_s},
          {"render", report.render_ms / 1000},
          {"loss", report.loss_ms / 1000},
          {"backward", report.backward_ms / 1000},
          {"smoothing_and_adam", report.smoothing_ms / 1000},
          {"total", total.TocMs() / 1000}}},
        {"feature_images", images}};
    // The folder is written as a whole: a kill never leaves features of one run beside the
    // images or the report of another, and images of an earlier run are not kept.
    pugs::WriteFolderAtomically(
        out,
        [&](const std::filesystem::path& staging) {
          pugs::io::SaveGaussianPcd(staging / "gaussians.pcd", trained);
          for (const auto& [name, rgb] : pngs) {
            pugs::io::Image image;
            image.rgb = rgb;
            pugs::io::SaveImagePng(staging / "features" / name, image);
          }
          pugs::WriteTextAtomically(staging / "region_features.json", doc.dump(1) + "\n");
        },
        owned);
    timer.LogDone(2 + pngs.size(), "files");
  });
}
