// pugs_propagate: material probabilities from labelled source points to every opaque
// Gaussian (region-feature softmax as the reference code, the paper's argmax, or
// NeRF2Physics's nearest neighbour), with the property ranges they imply and pictures of the
// segmentation; writes OUTDIR/gaussians.pcd, OUTDIR/material_map_<view>.png, OUTDIR/propagate.json.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <string>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/filters/material_fields.h"
#include "pugs/filters/material_map.h"
#include "pugs/filters/material_propagation.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "pugs/vlm/materials.h"

namespace {

struct PropagateAppOptions {
  pugs::filters::PropagationOptions propagation;
  std::string method = "softmax";
  int render_views = 4;
  int render_size = 384;
  std::string scene;
  std::string up_axis = "z";

  bool Check() const {
    if (!propagation.Check()) return false;
    pugs::filters::PropagationMethod m;
    PUGS_CHECK_OPTION(pugs::filters::ParsePropagationMethod(method, &m), "--method must be softmax, argmax, knn or local");
    PUGS_CHECK_OPTION_GE(render_views, 0);
    PUGS_CHECK_OPTION_LE(render_views, 64);
    PUGS_CHECK_OPTION_GE(render_size, 16);
    PUGS_CHECK_OPTION_LE(render_size, 4096);
    PUGS_CHECK_OPTION(up_axis == "x" || up_axis == "y" || up_axis == "z", "--up-axis must be x, y or z");
    return true;
  }
};

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_propagate",
                 "Propagate material probabilities from labelled sources to every opaque Gaussian, with property "
                 "ranges and material-map pictures.",
                 "pugs_propagate GAUSSIANS SOURCES MATERIALS OUTDIR [--method softmax|argmax|knn|local] [options]",
                 "pugs_propagate features/gaussians.pcd clip/sources.pcd materials.json out/propagate --scene "
                 "samples/scenes/pugs_stool_0002"});
  std::string gaussians_path, sources_path, materials_path, outdir;
  PropagateAppOptions options;
  auto& cli = app.cli();
  cli.add_option("gaussians", gaussians_path, "Gaussian cloud with region features (.pcd/.ply)")->required();
  cli.add_option("sources", sources_path, "Labelled source points (pugs_clip's sources.pcd: mat_prob filled)")->required();
  cli.add_option("materials", materials_path,
                 "materials.json (pugs_vlm) or a bare answer (reference_answer.json): the candidates, in "
                 "mat_prob order")
      ->required();
  cli.add_option("outdir", outdir, "Output folder (gaussians.pcd, material_map_<view>.png, propagate.json)")->required();
  cli.add_option("--method", options.method,
                 "softmax (reference code: softmax over feature dot products), argmax (the paper), knn "
                 "(NeRF2Physics: nearest source in xyz) or local (ours: the softmax over the --local-k nearest "
                 "sources in xyz)");
  cli.add_option("--temperature", options.propagation.temperature, "Softmax temperature on feature dot products");
  cli.add_option("--opacity-threshold", options.propagation.opacity_threshold,
                 "Targets: Gaussians with opacity above this (the others get no material)");
  cli.add_option("--knn-k", options.propagation.knn_k, "Nearest sources averaged by --method knn");
  cli.add_option("--local-k", options.propagation.local_k, "Nearest sources the softmax of --method local runs over");
  cli.add_option("--render-views", options.render_views, "Material-map pictures to render (0 = none)");
  cli.add_option("--scene", options.scene,
                 "Scene whose cameras the pictures use (evenly spaced views); without it, orbit cameras");
  cli.add_option("--render-size", options.render_size, "Orbit camera image size in pixels (without --scene)");
  cli.add_option("--up-axis", options.up_axis, "World up axis of the orbit cameras (without --scene): x, y or z");

  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    namespace fs = std::filesystem;
    namespace pf = pugs::filters;
    pf::ParsePropagationMethod(options.method, &options.propagation.method);
    const fs::path out(outdir);
    if (fs::exists(out) && !fs::is_directory(out)) throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);

    pugs::TicToc timer;
    pugs::LogHighlight("Loading " + materials_path + " ");
    const pugs::vlm::MaterialsAnswer materials = pugs::vlm::ReadMaterialsAnswer(materials_path);
    pf::CheckMaterialCandidates(materials.materials, materials_path);
    timer.LogDone(materials.materials.size(), "candidate materials");
    timer.Tic();
    pugs::LogHighlight("Loading " + gaussians_path + " ");
    const pugs::GaussianCloud::Ptr cloud(new pugs::GaussianCloud(pugs::io::LoadGaussians(gaussians_path)));
    timer.LogDone(cloud->size(), "Gaussians");
    timer.Tic();
    pugs::LogHighlight("Loading " + sources_path + " ");
    const pugs::GaussianCloud::Ptr sources(new pugs::GaussianCloud(pugs::io::LoadGaussians(sources_path)));
    timer.LogDone(sources->size(), "sources");
    std::optional<pugs::io::Scene> scene;
    if (!options.scene.empty() && options.render_views > 0) scene = pugs::io::LoadScene(options.scene);

    timer.Tic();
    pugs::LogHighlight(std::string("Propagating (") + options.method + ") ");
    pf::MaterialPropagation propagation;
    propagation.setOptions(options.propagation);
    propagation.setInputCloud(cloud);
    propagation.setSources(sources);
    propagation.setMaterials(materials.materials);
    pugs::GaussianCloud result;
    try {
      propagation.filter(result);
    } catch (const pugs::DataError& e) {
      // Name the file the problem is in.
      const std::string what = e.what();
      const bool about_sources = what.find("source") != std::string::npos;
      throw pugs::DataError(about_sources ? sources_path : gaussians_path, what);
    }
    const pf::PropagationStats& stats = propagation.getStats();
    timer.LogDone(stats.targets, "target Gaussians");
    if (stats.sources_unlabelled > 0)
      pugs::LogWarn(sources_path + ": " + std::to_string(stats.sources_unlabelled) +
                    " sources without material probabilities were ignored");
    if (stats.sources_bad_feature > 0)
      pugs::LogWarn(sources_path + ": " + std::to_string(stats.sources_bad_feature) +
                    " labelled sources without a region feature were ignored");
    if (stats.knn_fallback_targets > 0)
      pugs::LogWarn(gaussians_path + ": " + std::to_string(stats.knn_fallback_targets) +
                    " targets without a region feature took their nearest source's probabilities");

    // Per material, the targets it won; a tie (uniform sources: no CLIP model) is no win.
    const auto& candidates = materials.materials;
    std::vector<std::size_t> per_material(candidates.size(), 0);
    std::size_t tied = 0;
    for (const auto& p : result) {
      if (p.material == pugs::kNoMaterial) continue;
      if (pf::MaterialIsTied(p))
        ++tied;
      else
        ++per_material[p.material];
    }
    const auto share = [&](std::size_t count) { return stats.targets ? double(count) / stats.targets : 0.0; };
    std::vector<pf::LegendEntry> legend;
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      legend.push_back({candidates[i].name, share(per_material[i])});
      pugs::LogInfo("  " + std::to_string(i) + " " + candidates[i].name + ": " + std::to_string(per_material[i]) +
                    " Gaussians");
    }
    if (tied > 0) {
      legend.push_back({"tied", share(tied), true});
      pugs::LogWarn(
          sources_path + ": " + std::to_string(tied) + " of " + std::to_string(stats.targets) +
          " targets have no most probable material (tied probabilities, as from uniform sources when "
          "no CLIP model ran): their material id is the lowest tied index; counted and drawn as tied");
    }

    // Cameras of the pictures: evenly spaced scene views, or orbit cameras.
    std::vector<pf::PosedCamera, Eigen::aligned_allocator<pf::PosedCamera>> cameras;
    if (scene) {
      const std::size_t n = std::min<std::size_t>(options.render_views, scene->views.size());
      for (std::size_t k = 0; k < n; ++k) {
        const auto& view = scene->views[k * scene->views.size() / n];
        cameras.push_back({fs::path(view.name).stem().string(), view.camera, view.cam_from_world});
      }
    } else if (options.render_views > 0) {
      const int up = options.up_axis == "x" ? 0 : options.up_axis == "y" ? 1 : 2;
      cameras = pf::OrbitCameras(result, options.render_views, options.render_size, up);
    }
    timer.Tic();
    std::vector<std::pair<std::string, pugs::io::Image>> maps;
    if (!cameras.empty()) {
      pugs::LogHighlight("Rendering material maps ");
      for (const auto& c : cameras)
        maps.emplace_back("material_map_" + c.name + ".png",
                          pf::RenderMaterialMap(result, c.camera, c.cam_from_world, legend, app.threads()));
      timer.LogDone(maps.size(), "pictures");
    }

    nlohmann::ordered_json report;
    report["format"] = "pugs.propagate/1";
    report["gaussians_input"] = gaussians_path;
    report["sources_input"] = sources_path;
    report["materials_input"] = materials_path;
    report["method"] = options.method;
    report["temperature"] = options.propagation.temperature;
    report["opacity_threshold"] = options.propagation.opacity_threshold;
    report["knn_k"] = options.propagation.knn_k;
    report["local_k"] = options.propagation.local_k;
    report["gaussians"] = result.size();
    report["targets"] = stats.targets;
    report["non_targets"] = stats.non_targets;
    report["sources"] = sources->size();
    report["sources_used"] = stats.sources_used;
    report["sources_unlabelled"] = stats.sources_unlabelled;
    report["sources_bad_feature"] = stats.sources_bad_feature;
    report["knn_fallback_targets"] = stats.knn_fallback_targets;
    report["tied_targets"] = tied;
    nlohmann::ordered_json per = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      per.push_back({{"index", i}, {"name", candidates[i].name}, {"targets", per_material[i]},
                     {"share", legend[i].share}});
    }
    report["materials"] = per;
    nlohmann::ordered_json files = nlohmann::ordered_json::array();
    for (const auto& m : maps) files.push_back(m.first);
    report["material_maps"] = files;

    // Pictures and the cloud first, the index (propagate.json) last. Pictures of an earlier
    // run that this one does not redraw are removed, so the folder matches its index.
    // The folder is written as a whole (a kill never leaves files of two runs); maps of an
    // earlier run that this one does not draw are ours, so they are not carried over.
    pugs::WriteFolderAtomically(
        out,
        [&](const fs::path& staging) {
          for (const auto& m : maps) pugs::io::SaveImagePng(staging / m.first, m.second);
          pugs::io::SaveGaussianPcd(staging / "gaussians.pcd", result);
          pugs::WriteTextAtomically(staging / "propagate.json", report.dump(2) + "\n");
        },
        [](const std::string& name) {
          return name == "gaussians.pcd" || name == "propagate.json" ||
                 (name.rfind("material_map_", 0) == 0 && fs::path(name).extension() == ".png");
        });
    pugs::LogInfo("Wrote " + (out / "gaussians.pcd").string() + ", " + std::to_string(maps.size()) +
                  " material maps and " + (out / "propagate.json").string());
  });
}
