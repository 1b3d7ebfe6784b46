// pugs_sources: the source points of material recognition (one real Gaussian per voxel of
// 0.02 robust diagonals) and the views that see each one (rendered-depth occlusion test);
// writes OUTDIR/sources.pcd and OUTDIR/visibility.json.
#include <filesystem>
#include <string>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/format.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/filters/rendered_depth.h"
#include "pugs/filters/source_sampler.h"
#include "pugs/filters/source_visibility.h"
#include "pugs/filters/visibility_filter.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"

namespace {

struct SourcesAppOptions {
  pugs::filters::SourceSamplerOptions sampler;
  std::string occlusion = "rendered-depth";
  double relative_tolerance = 0.02;  ///< Occlusion tolerance, fraction of the robust diagonal.
  double tolerance_m = 0.0;          ///< Absolute tolerance, metres (> 0 overrides).
  std::string depth = "expected";
  double min_alpha = 0.5;
  bool no_mask = false;
  double mask_threshold = 0.5;
  bool keep_unseen = false;

  bool Check() const {
    if (!sampler.Check()) return false;
    pugs::filters::OcclusionTest test;
    PUGS_CHECK_OPTION(pugs::filters::ParseOcclusionTest(occlusion, &test) && test != pugs::filters::OcclusionTest::kNone,
                      "--occlusion must be rendered-depth or zbuffer");
    pugs::filters::DepthEstimator estimator;
    PUGS_CHECK_OPTION(pugs::filters::ParseDepthEstimator(depth, &estimator),
                      "--depth must be expected, plane or median");
    PUGS_CHECK_OPTION_GE(relative_tolerance, 0.0);
    PUGS_CHECK_OPTION_GE(tolerance_m, 0.0);
    PUGS_CHECK_OPTION_GT(min_alpha, 0.0);
    PUGS_CHECK_OPTION_LE(min_alpha, 1.0);
    PUGS_CHECK_OPTION_GE(mask_threshold, 0.0);
    PUGS_CHECK_OPTION_LE(mask_threshold, 1.0);
    return true;
  }
};

std::string Fmt(double v) { return pugs::FormatNumber(v, 6); }

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_sources",
                 "Sample source points (real Gaussians, one per voxel) and find the views that see each one.",
                 "pugs_sources GAUSSIANS SCENE OUTDIR [options]",
                 "pugs_sources recon/gaussians.pcd samples/scenes/pugs_stool_0002 out/sources"});
  std::string gaussians_path, scene_path, outdir;
  SourcesAppOptions options;
  auto& cli = app.cli();
  cli.add_option("gaussians", gaussians_path, "Gaussian cloud (.pcd/.ply/.splat)")->required();
  cli.add_option("scene", scene_path, "Scene: COLMAP model or folder with transforms.json (images give the masks)")
      ->required();
  cli.add_option("outdir", outdir, "Output folder (sources.pcd, visibility.json)")->required();
  cli.add_option("--voxel", options.sampler.relative_voxel_size,
                 "Source voxel edge as a fraction of the robust diagonal (reference 0.02)");
  cli.add_option("--voxel-size", options.sampler.voxel_size, "Absolute source voxel edge in metres (> 0 overrides --voxel)");
  cli.add_option("--bounds-fraction", options.sampler.bounds_fraction,
                 "Robust box: per-axis [q, 1-q] quantiles of the centres (0 = full box, as the reference)");
  cli.add_option("--occlusion", options.occlusion,
                 "Occlusion test: rendered-depth (our rasterizer's depth) or zbuffer (the reference's point splats)");
  cli.add_option("--tolerance", options.relative_tolerance,
                 "Occlusion tolerance as a fraction of the robust diagonal (reference 0.02)");
  cli.add_option("--tolerance-m", options.tolerance_m, "Absolute occlusion tolerance in metres (> 0 overrides --tolerance)");
  cli.add_option("--depth", options.depth,
                 "Rendered surface depth: expected (depth / alpha), plane (PGSR plane depth) or median "
                 "(where the opacity reaches 0.5)");
  cli.add_option("--min-alpha", options.min_alpha, "Rendered pixels with less accumulated opacity hold no surface");
  cli.add_flag("--no-mask", options.no_mask, "Do not require the projection to fall inside the image's alpha mask");
  cli.add_option("--mask-threshold", options.mask_threshold, "Alpha at or above which a pixel is object");
  cli.add_flag("--keep-unseen", options.keep_unseen,
               "Keep sources no view sees (default: drop them, as the reference drops never-visible points)");

  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    namespace fs = std::filesystem;
    namespace pf = pugs::filters;
    const fs::path out(outdir);
    if (fs::exists(out) && !fs::is_directory(out)) throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);
    pf::OcclusionTest occlusion;
    pf::ParseOcclusionTest(options.occlusion, &occlusion);
    pf::DepthRenderOptions depth_options;
    pf::ParseDepthEstimator(options.depth, &depth_options.estimator);
    depth_options.min_alpha = options.min_alpha;
    depth_options.threads = app.threads();

    pugs::TicToc timer;
    pugs::LogHighlight("Loading " + gaussians_path + " ");
    const pugs::GaussianCloud::Ptr cloud(new pugs::GaussianCloud(pugs::io::LoadGaussians(gaussians_path)));
    timer.LogDone(cloud->size(), "Gaussians");
    timer.Tic();
    pugs::LogHighlight("Loading " + scene_path + " ");
    const pugs::io::Scene scene = pugs::io::LoadScene(scene_path);
    timer.LogDone(scene.views.size(), "views");
    if (scene.views.empty()) throw pugs::DataError(scene_path, "the scene has no views");

    timer.Tic();
    pugs::LogHighlight("Sampling sources ");
    pf::SourceSampler<pugs::GaussianPoint> sampler;
    sampler.setOptions(options.sampler);
    sampler.setInputCloud(cloud);
    const pugs::GaussianCloud::Ptr sampled(new pugs::GaussianCloud);
    try {
      sampler.filter(*sampled);
    } catch (const pugs::DataError& e) {
      throw pugs::DataError(gaussians_path, e.what());
    }
    timer.LogDone(sampled->size(), "sources");
    const double diagonal = sampler.getBounds().Diagonal();
    const double tolerance = options.tolerance_m > 0 ? options.tolerance_m : options.relative_tolerance * diagonal;
    const std::string unit = pugs::io::JudgeSceneScale(&scene).metric ? " m" : " units";
    pugs::LogInfo("  robust diagonal " + Fmt(diagonal) + unit + ", voxel " + Fmt(sampler.getUsedVoxelSize()) +
                  unit + ", occlusion tolerance " + Fmt(tolerance) + unit);

    timer.Tic();
    pugs::LogHighlight(std::string("Visibility (") + pf::OcclusionTestName(occlusion) + ") ");
    std::vector<std::vector<std::uint32_t>> views_of_point(sampled->size());
    std::vector<std::string> view_names;
    bool warned_no_alpha = false;
    {
      pugs::ProgressReporter progress("visibility", scene.views.size());
      for (std::size_t v = 0; v < scene.views.size(); ++v) {
        const pugs::io::View& view = scene.views[v];
        view_names.push_back(view.name);
        pf::VisibilityFilter<pugs::GaussianPoint> visible;
        visible.setInputCloud(sampled);
        visible.setCamera(view.camera, view.cam_from_world);
        visible.setOcclusionTest(occlusion);
        visible.setTolerance(tolerance > 0 ? tolerance : 1e-12);
        visible.setMaskThreshold(options.mask_threshold);
        if (!options.no_mask) {
          const pugs::io::Image image = pugs::io::LoadViewImage(view);
          if (image.has_alpha()) {
            visible.setMask(image.alpha);
          } else if (!warned_no_alpha) {
            pugs::LogWarn(view.image_path.string() + ": no alpha channel: no mask test for such views");
            warned_no_alpha = true;
          }
        }
        if (occlusion == pf::OcclusionTest::kRenderedDepth)
          visible.setDepthMap(pf::RenderDepth(*cloud, view.camera, view.cam_from_world, depth_options));
        pcl::Indices seen;
        try {
          visible.filter(seen);
        } catch (const pugs::OptionError& e) {
          throw pugs::DataError(scene_path, std::string("view ") + view.name + ": " + e.what());
        }
        for (const auto i : seen) views_of_point[i].push_back(static_cast<std::uint32_t>(v));
        progress.Update(v + 1);
      }
    }
    std::size_t pairs = 0;
    for (const auto& views : views_of_point) pairs += views.size();
    timer.LogDone(pairs, "(source, view) pairs");

    pf::SourceVisibility visibility;
    visibility.views = view_names;
    visibility.mode = occlusion == pf::OcclusionTest::kZBuffer ? pf::kVisibilityModeZBuffer
                                                               : pf::kVisibilityModeRenderedDepth;
    visibility.tolerance_m = tolerance;
    pugs::GaussianCloud sources;
    for (std::size_t i = 0; i < sampled->size(); ++i) {
      if (views_of_point[i].empty() && !options.keep_unseen) continue;
      sources.push_back((*sampled)[i]);
      visibility.views_of_point.push_back(views_of_point[i]);
    }
    const std::size_t unseen = sampled->size() - (options.keep_unseen ? 0 : sources.size());
    if (!options.keep_unseen && unseen > 0)
      pugs::LogInfo("  dropped " + std::to_string(unseen) + " sources no view sees");
    if (pairs == 0)
      throw pugs::DataError(gaussians_path, "no source point is visible in any view of " + scene_path +
                                                " (do the Gaussians and the cameras share a frame?)");

    // The index (visibility.json) is written last.
    // The folder is written as a whole: a kill never leaves sources of one run beside the
    // visibility of another.
    pugs::WriteFolderAtomically(
        out,
        [&](const std::filesystem::path& staging) {
          pugs::io::SaveGaussianPcd(staging / "sources.pcd", sources);
          pf::WriteSourceVisibility(staging / "visibility.json", visibility);
        },
        [](const std::string& name) { return name == "sources.pcd" || name == "visibility.json"; });
    pugs::LogInfo("Wrote " + (out / "sources.pcd").string() + " (" + std::to_string(sources.size()) +
                  " sources) and " + (out / "visibility.json").string());
  });
}
