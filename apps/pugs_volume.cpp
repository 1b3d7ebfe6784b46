// pugs_volume: the volume of a Gaussian cloud by every method side by side (the paper's
// Gaussian integration, OpenVDB occupancy with its convergence table, CGAL hulls, space
// carving) and the mass estimates the material probabilities allow (the paper's, a geometric
// one, the NeRF2Physics thickness baseline); writes OUTDIR/volume.json, OUTDIR/occupancy.vdb,
// OUTDIR/report.html and OUTDIR/report.json (last).
#include <algorithm>
#include <filesystem>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/format.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/scene.h"
#include "pugs/volume/carving.h"
#include "pugs/volume/mass_report.h"
#include "pugs/volume/occupancy.h"
#include "pugs/volume/volume_report.h"

namespace {

struct VolumeAppOptions {
  std::string materials;        ///< materials.json; asks for the mass (needs mat_prob).
  pugs::volume::GaussianIntegrationOptions integration;
  pugs::volume::OccupancyOptions occupancy;
  bool no_occupancy = false;
  bool no_vdb = false;
  bool no_hull = false;
  double alpha_radius = 0.0;    ///< CGAL alpha shape radius, metres; 0 = off.
  std::string scene;            ///< Cameras + alpha masks for the carving (thickness cap).
  std::string material_maps;    ///< Folder with material_map_*.png to embed in report.html.
  std::string id;               ///< Scene id in report.json; "" = scene folder or input folder name.
  std::string cap_up = "none";  ///< Capping of open vessels: the up axis (+z, -y, ...).
  std::string support_plane = "none";  ///< The side of the support plane the object is on.
  std::string metric = "auto";  ///< Is the cloud in metres: auto, yes, no.
  std::string occupancy_mode = "ellipsoid";  ///< ellipsoid | density.
  double occupancy_opacity = 0.5;  ///< Gaussians above this opacity make the geometry.
  bool no_report = false;
  pugs::volume::CarvingOptions carving;
  /// With --scene, the exterior flood fill enters only space the views saw empty.
  bool no_free_space = false;
  pugs::volume::FreeSpaceOptions free_space_options;  ///< tolerance 0 = the closing distance.
  pugs::volume::ThicknessOptions thickness;
  pugs::volume::ReportOptions report;
  pugs::volume::GraspOptions grasp;  ///< The report's grasp section (gripper).
  bool no_grasp = false;

  bool Check() const {
    if (!integration.Check() || !occupancy.Check() || !carving.Check() || !free_space_options.Check() ||
        !thickness.Check() || !report.Check() || !grasp.Check())
      return false;
    PUGS_CHECK_OPTION_GE(alpha_radius, 0.0);
    PUGS_CHECK_OPTION_GE(occupancy_opacity, 0.0);
    PUGS_CHECK_OPTION_LT(occupancy_opacity, 1.0);
    PUGS_CHECK_OPTION(metric == "auto" || metric == "yes" || metric == "no", "--metric must be auto, yes or no");
    return true;
  }
};

// Material maps to embed: OUTDIR/material_map_<view>.png of the propagate stage, sorted.
constexpr std::size_t kMaxMaterialMaps = 12;

std::string Fmt(double v) { return pugs::FormatNumber(v, 6); }

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_volume",
                 "Volume of a Gaussian cloud by Gaussian integration, OpenVDB occupancy and CGAL hulls, and its mass.",
                 "pugs_volume GAUSSIANS OUTDIR [--materials materials.json] [options]",
                 "pugs_volume gaussians.pcd out/ --materials materials.json --voxel-size 0.001"});
  std::string input, outdir;
  VolumeAppOptions options;
  auto& cli = app.cli();
  cli.add_option("gaussians", input, "Gaussian cloud (.pcd/.ply/.splat)")->required();
  cli.add_option("outdir", outdir, "Output folder (volume.json, occupancy.vdb)")->required();
  cli.add_option("--materials", options.materials,
                 "materials.json (pugs_vlm) or a bare answer (reference_answer.json): density ranges and "
                 "pure volume; the mass then needs mat_prob");
  cli.add_option("--opacity-threshold", options.integration.opacity_threshold,
                 "Only Gaussians with opacity above this count")
      ->capture_default_str();
  cli.add_option("--occupancy-opacity", options.occupancy_opacity,
                 "Gaussians above this opacity make the occupancy, hulls and carving box (the mass integration "
                 "keeps --opacity-threshold)")
      ->capture_default_str();
  cli.add_option("--occupancy-mode", options.occupancy_mode,
                 "How Gaussians occupy voxels: ellipsoid (a voxel centre inside some Gaussian's k-sigma ellipsoid, "
                 "Gaussians above --occupancy-opacity) or density (the summed opacity-weighted density of all "
                 "Gaussians at the voxel centre reaches --density-threshold)")
      ->capture_default_str();
  cli.add_option("--density-threshold", options.occupancy.density_threshold,
                 "Density mode: occupied where sum_i opacity_i exp(-d_i^2/2) reaches this (1 = one opaque "
                 "Gaussian's peak)")
      ->capture_default_str();
  cli.add_option("--density-truncation", options.occupancy.density_truncation_k,
                 "Density mode: each Gaussian adds within this many sigma")
      ->capture_default_str();
  cli.add_option("--sigma-k", options.occupancy.sigma_k,
                 "Rasterise each Gaussian as its k-sigma ellipsoid (ellipsoid mode; the automatic voxel size and "
                 "closing use it in both modes)")
      ->capture_default_str();
  cli.add_option("--voxel-size", options.occupancy.voxel_size,
                 "Finest voxel edge in metres (0 = automatic: start at half the median k-sigma radius, halve "
                 "while the volume still changes by more than --refine-tolerance)")
      ->capture_default_str();
  cli.add_option("--refine-tolerance", options.occupancy.refine_tolerance,
                 "Automatic voxel size: halve until the enclosed (capped) volume changes by at most this fraction "
                 "between the two finest sizes (0 = keep the starting size)")
      ->capture_default_str();
  cli.add_option("--refine-max-memory-mb", options.occupancy.refine_max_memory_mb,
                 "Automatic voxel size: stop halving before a size whose grids would need more than this or "
                 "--max-memory-mb (MiB)")
      ->capture_default_str();
  cli.add_option("--closing", options.occupancy.closing_distance,
                 "Gap the closing bridges, metres (0 = the median k-sigma radius)")
      ->capture_default_str();
  cli.add_option("--levels", options.occupancy.convergence_levels,
                 "Convergence table rows: voxel sizes 2^(L-1) h ... 2h, h")
      ->capture_default_str();
  cli.add_option("--max-memory-mb", options.occupancy.max_memory_mb,
                 "Refuse a voxel size whose grids would need more memory than this (MiB)")
      ->capture_default_str();
  cli.add_option("--alpha-radius", options.alpha_radius, "Also the CGAL alpha-shape volume at this radius (m; 0 = off)")
      ->capture_default_str();
  cli.add_flag("--no-occupancy", options.no_occupancy, "Skip the OpenVDB occupancy");
  cli.add_flag("--no-vdb", options.no_vdb, "Do not write occupancy.vdb");
  cli.add_flag("--no-hull", options.no_hull, "Skip the CGAL convex hull");
  cli.add_option("--scene", options.scene,
                 "Scene (transforms.json or COLMAP folder) whose alpha masks carve the visual hull that caps the "
                 "thickness baseline; also decides the metric scale");
  cli.add_option("--cap-up", options.cap_up,
                 "Cap open vessels: the axis pointing up out of the opening (+x, -y, +z, ...; none = off)")
      ->capture_default_str();
  cli.add_option(
         "--support-plane", options.support_plane,
         "The object stands on the plane {axis = --support-offset} on this side of it (+z = above; none = "
         "off): beyond it is a wall for the enclosed volume, closing a bottom no camera sees")
      ->capture_default_str();
  cli.add_option("--support-offset", options.occupancy.support_offset,
                 "Position of the support plane along its axis, m")
      ->capture_default_str();
  cli.add_flag(
      "--no-free-space", options.no_free_space,
      "With --scene, let the enclosed volume's exterior flood fill enter any empty voxel (default: only "
      "space some view saw empty, outside the mask or in front of the rendered surface, so a hole in the "
      "Gaussians where no view looked, such as an unseen bottom, lets nothing in)");
  cli.add_option("--free-space-tolerance", options.free_space_options.tolerance,
                 "Seen empty only if this far in front of the rendered surface, m (0 = the closing distance)")
      ->capture_default_str();
  cli.add_option("--carve-resolution", options.carving.resolution, "Carving voxels along the box's longest side")
      ->capture_default_str();
  cli.add_option(
         "--thickness-cell", options.thickness.cell_fraction,
         "Thickness baseline cell side as a fraction of the bbox diagonal of its points (the occupancy's "
         "surface voxels; with --no-occupancy the opaque centres)")
      ->capture_default_str();
  cli.add_option("--correction-factor", options.thickness.correction_factor,
                 "Thickness baseline final factor (NeRF2Physics)")
      ->capture_default_str();
  cli.add_option("--disagreement-factor", options.report.disagreement_factor,
                 "Warn when two mass estimates differ by more than this factor")
      ->capture_default_str();
  cli.add_option("--material-maps", options.material_maps,
                 "Folder with material_map_*.png (pugs_propagate) to embed in report.html");
  cli.add_option("--id", options.id, "Scene id in report.json (default: the scene's or the input's folder name)");
  cli.add_option("--metric", options.metric,
                 "Is the cloud in metres: auto (a transforms.json scene yes, a COLMAP model or no scene no), yes, no")
      ->capture_default_str();
  cli.add_flag("--no-report", options.no_report, "Write only volume.json and occupancy.vdb");
  const std::string grasp_group = "Grasp (report section; docs/capture.md)";
  cli.add_option("--gripper-width", options.grasp.stroke_m, "Parallel gripper's maximum opening (stroke), metres")
      ->capture_default_str()->group(grasp_group);
  cli.add_option("--gripper-max-force", options.grasp.max_force_n, "Gripper's maximum force per jaw, N")
      ->capture_default_str()->group(grasp_group);
  cli.add_option("--grasp-clearance", options.grasp.clearance_m, "Opening added on each side of the object, metres")
      ->capture_default_str()->group(grasp_group);
  cli.add_option("--grasp-safety", options.grasp.safety_factor, "Safety factor s on the weight in F_min = s m g / (2 mu)")
      ->capture_default_str()->group(grasp_group);
  cli.add_option("--grasp-friction", options.grasp.default_friction,
                 "Friction coefficient used when the Gaussians carry none")
      ->capture_default_str()->group(grasp_group);
  cli.add_flag("--no-grasp", options.no_grasp, "No grasp section in the report")->group(grasp_group);

  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    if (!pugs::volume::ParseOccupancyMode(options.occupancy_mode, &options.occupancy.mode))
      throw pugs::OptionError("--occupancy-mode must be ellipsoid or density, not \"" + options.occupancy_mode + "\"");
    if (!pugs::volume::ParseCapDirection(options.cap_up, &options.occupancy))
      throw pugs::OptionError("--cap-up must be none or an axis such as +z, -y, x (got \"" + options.cap_up + "\")");
    if (!pugs::volume::ParseSupportDirection(options.support_plane, &options.occupancy))
      throw pugs::OptionError("--support-plane must be none or an axis such as +z, -y, x (got \"" +
                              options.support_plane + "\")");
    if (!options.material_maps.empty() && !std::filesystem::is_directory(options.material_maps))
      throw pugs::DataError(options.material_maps, "--material-maps is not a folder");
    const std::filesystem::path out(outdir);
    if (std::filesystem::exists(out) && !std::filesystem::is_directory(out))
      throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);
    // The files the final write replaces; the folder is refused now, not after the occupancy.
    const auto owned = [](const std::string& name) {
      return name == "occupancy.vdb" || name == "volume.json" || name == "report.html" ||
             name == "report.json" || name == ".pugs_volume_tmp";
    };
    pugs::CheckFolderCanBeWrittenAtomically(out, owned);
    pugs::volume::VolumeReport report;
    report.input = input;
    report.integration_options = options.integration;
    report.occupancy_options = options.occupancy;
    report.alpha_radius = options.alpha_radius;
    report.carving_options = options.carving;
    report.thickness_options = options.thickness;

    pugs::TicToc timer;
    pugs::LogHighlight("Loading " + input);
    const pugs::GaussianCloud cloud = pugs::io::LoadGaussians(input);
    timer.LogDone(cloud.size(), "Gaussians");
    if (!options.materials.empty()) {
      report.materials = pugs::volume::LoadMaterialCandidates(options.materials);
      report.materials_path = options.materials;
      if (!report.materials->pure_volume_m3)
        pugs::LogWarn(options.materials + ": pure_volume_m3 is null: no paper mass, only geometric ones");
    }
    std::optional<pugs::io::Scene> scene;
    if (!options.scene.empty()) {
      timer.Tic();
      pugs::LogHighlight("Loading scene " + options.scene);
      scene = pugs::io::LoadScene(options.scene);
      report.scene_path = options.scene;
      timer.LogDone(scene->views.size(), "views");
    }
    const pugs::io::SceneScale scale = pugs::io::JudgeSceneScale(scene ? &*scene : nullptr, options.metric);
    // The cloud's lengths are printed in its unit: metres only with a metric scale.
    const std::string length = scale.metric ? " m" : " units", cubed = scale.metric ? " m^3" : " units^3";

    // Everything is computed before anything is written: a refusal leaves no partial output.
    timer.Tic();
    pugs::LogHighlight("Integrating Gaussians ");
    report.integral = pugs::volume::IntegrateGaussians(cloud, options.integration,
                                                       report.materials ? &*report.materials : nullptr, input);
    timer.LogDone(report.integral.opaque_count, "opaque Gaussians");
    pugs::LogInfo("  Gaussian sum volume " + Fmt(report.integral.volume_sum_m3) + cubed);
    const pugs::GaussianCloud opaque = pugs::volume::OpaqueGaussians(cloud, options.integration.opacity_threshold);
    // The geometry (occupancy, hulls, carving box) takes its own, lower threshold: the
    // Gaussians above 0.95 are a few percent of a reconstruction and leave the surface open.
    const pugs::GaussianCloud solid = pugs::volume::OpaqueGaussians(cloud, options.occupancy_opacity);
    report.occupancy_opacity = options.occupancy_opacity;
    pugs::LogInfo("  " + std::to_string(solid.size()) + " Gaussians above the occupancy opacity " +
                  Fmt(options.occupancy_opacity));

    const std::filesystem::path vdb_tmp_dir = out / ".pugs_volume_tmp";
    const bool out_created = !std::filesystem::exists(out);
    // On a refusal, leave nothing behind: the staging folder, and OUTDIR if we made it.
    auto clean_up = [&] {
      std::error_code ignored;
      std::filesystem::remove_all(vdb_tmp_dir, ignored);
      if (out_created) std::filesystem::remove(out, ignored);  // only if still empty
    };
    std::filesystem::path vdb_staged;
    if (!options.no_occupancy) {
      timer.Tic();
      pugs::LogHighlight("OpenVDB occupancy ");
      if (!options.no_vdb) {
        std::filesystem::create_directories(vdb_tmp_dir);
        vdb_staged = vdb_tmp_dir / "occupancy.vdb";
      }
      try {
        // Density mode sums every Gaussian: a per-Gaussian opacity cut would remove exactly the
        // semi-transparent layers whose sum is opaque.
        const bool density = options.occupancy.mode == pugs::volume::OccupancyMode::kDensity;
        const pugs::GaussianCloud& rasterised = density ? cloud : solid;
        std::optional<pugs::volume::ObservedFreeSpace> free_space;
        pugs::volume::SeenFree seen_free;
        if (scene && !options.no_free_space) {
          pugs::volume::FreeSpaceOptions free_options = options.free_space_options;
          if (free_options.tolerance == 0.0)
            free_options.tolerance =
                options.occupancy.closing_distance > 0.0
                    ? options.occupancy.closing_distance
                    : pugs::volume::MedianSigmaRadius(rasterised, options.occupancy.sigma_k);
          free_options.threads = app.threads();
          free_space.emplace(cloud, *scene, free_options);
          seen_free = [&free_space](const Eigen::Vector3d& x) { return free_space->SeenFree(x); };
          pugs::LogInfo("  free space seen by " + std::to_string(free_space->views()) + " views (tolerance " +
                        Fmt(free_space->tolerance()) + length + ")");
        }
        report.occupancy =
            pugs::volume::ComputeOccupancy(rasterised, options.occupancy, vdb_staged, seen_free);
        if (free_space) {
          report.occupancy->free_space_tolerance = free_space->tolerance();
          report.occupancy->free_space_views = free_space->views();
        }
      } catch (...) {
        clean_up();
        throw;
      }
      const auto& fine = report.occupancy->levels.back();
      timer.LogDone(report.occupancy->levels.size(), "levels");
      pugs::LogInfo("  voxel " + Fmt(fine.voxel_size) + length + ": occupied " +
                    Fmt(fine.occupied_volume_m3) + cubed + ", closed " + Fmt(fine.closed_volume_m3) + cubed +
                    ", enclosed " + Fmt(fine.enclosed_volume_m3) + cubed + "; " +
                    std::to_string(fine.too_small_count) + " Gaussians too small for the grid");
      const auto& occ = *report.occupancy;
      if (occ.voxel_size_automatic && options.occupancy.refine_tolerance > 0.0) {
        const std::string change = Fmt(100.0 * occ.refine_change) + "% between the two finest sizes";
        if (occ.refine_stop == "converged")
          pugs::LogInfo("  automatic voxel size: " + Fmt(occ.initial_voxel_size) + length + " halved " +
                        std::to_string(occ.refinements) + " times, converged (" + change + ")");
        else
          pugs::LogWarn("occupancy not converged: the volume still changes by " + change + " at voxel size " +
                        Fmt(occ.voxel_size) + length + " (stopped by " +
                        (occ.refine_stop == "memory" ? std::string("the memory limit")
                                                     : std::string("the halving limit")) +
                        "); give --voxel-size or raise the memory limit");
      }
      if (!vdb_staged.empty()) report.vdb_file = (out / "occupancy.vdb").string();
    }
    try {
      if (!options.no_hull) {
        timer.Tic();
        pugs::LogHighlight("CGAL convex hull ");
        report.convex_hull = pugs::volume::ConvexHullVolume(solid);
        timer.LogDone(report.convex_hull->points, "centres");
        pugs::LogInfo("  convex hull " + Fmt(report.convex_hull->volume_m3) + cubed);
      }
      if (options.alpha_radius > 0.0) {
        timer.Tic();
        pugs::LogHighlight("CGAL alpha shape ");
        report.alpha_shape = pugs::volume::AlphaShapeVolume(solid, options.alpha_radius);
        timer.LogDone(report.alpha_shape->points, "centres");
        pugs::LogInfo("  alpha shape " + Fmt(report.alpha_shape->volume_m3) + cubed);
      }
    } catch (const pugs::DataError& e) {
      clean_up();
      throw pugs::DataError(input, e.what());
    }
    try {
      if (scene) {
        timer.Tic();
        pugs::LogHighlight("Space carving ");
        report.carving = pugs::volume::CarveVisualHull(solid, *scene, options.carving);
        timer.LogDone(report.carving->views, "views");
        pugs::LogInfo("  carved visual hull " + Fmt(report.carving->volume_m3) + cubed + " (voxel " +
                      Fmt(report.carving->voxel_size) + length + ")");
      }
      if (report.materials && report.materials->HasAllThicknesses()) {
        std::optional<double> cap;
        if (report.carving) cap = report.carving->volume_m3;
        // A dense surface when there is one (NeRF2Physics feeds its baseline a dense NeRF
        // cloud); the few opaque centres cover a few percent of a reconstruction's surface.
        if (report.occupancy && !report.occupancy->surface_voxels.empty())
          report.thickness = pugs::volume::ThicknessBaselineOnSurface(
              report.occupancy->surface_voxels, report.occupancy->voxel_size, solid, *report.materials,
              options.thickness, cap, input);
        else
          report.thickness =
              pugs::volume::ThicknessBaseline(opaque, *report.materials, options.thickness, cap, input);
      }
      // Plate-weighted densities beside the paper's (docs/volume.md): the occupancy's surface
      // voxels labelled by their nearest Gaussian above the occupancy opacity.
      if (report.materials && report.occupancy)
        report.surface_thickness = pugs::volume::SurfaceThicknessWeightedDensity(
            report.occupancy->surface_voxels, solid, *report.materials, report.occupancy->voxel_size,
            &report.occupancy->enclosed_voxels, report.occupancy->enclosed_voxel_volume_m3);
    } catch (...) {
      clean_up();
      throw;
    }
    for (const auto& m : pugs::volume::MassEstimates(report))
      pugs::LogInfo("  mass (" + m.name + ") " + Fmt(m.mass_kg.Mid()) + " kg [" + Fmt(m.mass_kg.low) + ", " +
                    Fmt(m.mass_kg.high) + "]" +
                    (!scale.metric && pugs::volume::MassDependsOnLengthUnit(report, m.name)
                         ? " (unknown units: taken as metres)"
                         : ""));

    const std::string json = pugs::volume::VolumeReportToJson(report);

    std::string report_json, report_html;
    if (!options.no_report) {
      try {
        pugs::volume::MassReport mass;
        mass.volume = report;
        mass.options = options.report;
        if (report.materials) mass.description = report.materials->description;
        const std::filesystem::path input_path(input);
        mass.id = !options.id.empty() ? options.id
                  : scene ? std::filesystem::absolute(scene->root).lexically_normal().filename().string()
                          : std::filesystem::absolute(input_path).parent_path().filename().string();
        if (mass.id.empty()) mass.id = input_path.stem().string();
        mass.metric_scale = scale.metric;
        mass.scale = scale.basis;
        mass.inputs.push_back({"gaussians", input, pugs::volume::FileSha256(input)});
        if (!options.materials.empty())
          mass.inputs.push_back({"materials", options.materials, pugs::volume::FileSha256(options.materials)});
        if (scene) {
          const std::filesystem::path transforms = scene->root / "transforms.json";
          mass.inputs.push_back({"scene", options.scene,
                                 std::filesystem::is_regular_file(options.scene) ? pugs::volume::FileSha256(options.scene)
                                 : std::filesystem::is_regular_file(transforms) ? pugs::volume::FileSha256(transforms)
                                                                                 : ""});
        }
        if (report.occupancy)
          mass.slices =
              pugs::volume::OccupancySliceImages(*report.occupancy, 240, scale.metric ? "m" : "unit");
        if (!options.material_maps.empty()) {
          std::vector<std::filesystem::path> maps;
          for (const auto& entry : std::filesystem::directory_iterator(options.material_maps)) {
            const std::string name = entry.path().filename().string();
            if (entry.is_regular_file() && name.rfind("material_map_", 0) == 0 && entry.path().extension() == ".png")
              maps.push_back(entry.path());
          }
          std::sort(maps.begin(), maps.end());
          if (maps.empty())
            mass.warnings.push_back("no material_map_*.png in " + options.material_maps);
          if (maps.size() > kMaxMaterialMaps) {
            mass.warnings.push_back(std::to_string(maps.size()) + " material maps; the page shows the first " +
                                    std::to_string(kMaxMaterialMaps));
            maps.resize(kMaxMaterialMaps);
          }
          for (const auto& path : maps) {
            mass.material_maps.push_back({path.filename().string(), pugs::ReadTextFile(path)});
            mass.inputs.push_back({"material map", path.string(), pugs::volume::FileSha256(path)});
          }
        }
        if (scene) {
          if (auto source = pugs::volume::ReadCaptureScaleSource(scene->root)) mass.scale_source = *source;
        }
        if (mass.scale_source.file.empty())  // not a capture: say how the scale was judged
          mass.scale_source.source = !mass.metric_scale ? "none" : options.metric == "yes" ? "user" : "scene";
        if (!options.no_grasp) {
          pugs::volume::ReportGrasp grasp;
          grasp.options = options.grasp;
          try {
            grasp.properties = pugs::volume::GraspPropertiesFromCloud(solid, input, options.occupancy.sigma_k);
          } catch (const pugs::DataError&) {
            // Too few Gaussians: the section says so (properties.gaussians stays 0).
          }
          mass.grasp = grasp;
        }
        pugs::volume::FinishMassReport(mass);
        for (const auto& w : mass.warnings) pugs::LogWarn(w);
        report_json = pugs::volume::MassReportToJson(mass);
        report_html = pugs::volume::MassReportToHtml(mass);
      } catch (...) {
        clean_up();
        throw;
      }
    }
    // The folder is written as a whole, so a kill or a rerun with other options never leaves
    // files of two runs (a report.json of the last run beside this run's volume.json). Files
    // other tools put there are carried over; the staging folder of the grid is ours.
    try {
      pugs::WriteFolderAtomically(
          out,
          [&](const std::filesystem::path& staging) {
            if (!vdb_staged.empty()) std::filesystem::rename(vdb_staged, staging / "occupancy.vdb");
            pugs::WriteTextAtomically(staging / "volume.json", json);
            if (!options.no_report) {
              pugs::WriteTextAtomically(staging / "report.html", report_html);
              pugs::WriteTextAtomically(staging / "report.json", report_json);
            }
          },
          owned);
    } catch (...) {
      clean_up();
      throw;
    }
    pugs::LogInfo("Wrote " + (out / "volume.json").string());
    if (!options.no_report)
      pugs::LogInfo("Wrote " + (out / "report.html").string() + " and " + (out / "report.json").string());
  });
}
