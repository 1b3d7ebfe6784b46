// pugs_volume: the volume of a Gaussian cloud by every method side by side (the paper's
// Gaussian integration, OpenVDB occupancy with its convergence table, CGAL hulls) and the
// mass estimates the material probabilities allow; writes OUTDIR/volume.json and
// OUTDIR/occupancy.vdb.
#include <filesystem>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/io/gaussian_io.h"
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

  bool Check() const {
    if (!integration.Check() || !occupancy.Check()) return false;
    PUGS_CHECK_OPTION_GE(alpha_radius, 0.0);
    return true;
  }
};

std::string Fmt(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", v);
  return buffer;
}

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
                 "materials.json (pugs_vlm): density ranges and pure volume; the mass then needs mat_prob");
  cli.add_option("--opacity-threshold", options.integration.opacity_threshold,
                 "Only Gaussians with opacity above this count")
      ->capture_default_str();
  cli.add_option("--sigma-k", options.occupancy.sigma_k, "Rasterise each Gaussian as its k-sigma ellipsoid")
      ->capture_default_str();
  cli.add_option("--voxel-size", options.occupancy.voxel_size,
                 "Finest voxel edge in metres (0 = half the median k-sigma radius)")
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

  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    const std::filesystem::path out(outdir);
    if (std::filesystem::exists(out) && !std::filesystem::is_directory(out))
      throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);
    pugs::volume::VolumeReport report;
    report.input = input;
    report.integration_options = options.integration;
    report.occupancy_options = options.occupancy;
    report.alpha_radius = options.alpha_radius;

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

    // Everything is computed before anything is written: a refusal leaves no partial output.
    timer.Tic();
    pugs::LogHighlight("Integrating Gaussians ");
    report.integral = pugs::volume::IntegrateGaussians(cloud, options.integration,
                                                       report.materials ? &*report.materials : nullptr, input);
    timer.LogDone(report.integral.opaque_count, "opaque Gaussians");
    pugs::LogInfo("  Gaussian sum volume " + Fmt(report.integral.volume_sum_m3) + " m^3");
    const pugs::GaussianCloud opaque = pugs::volume::OpaqueGaussians(cloud, options.integration.opacity_threshold);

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
        report.occupancy = pugs::volume::ComputeOccupancy(opaque, options.occupancy, vdb_staged);
      } catch (...) {
        clean_up();
        throw;
      }
      const auto& fine = report.occupancy->levels.back();
      timer.LogDone(report.occupancy->levels.size(), "levels");
      pugs::LogInfo("  voxel " + Fmt(fine.voxel_size) + " m: occupied " + Fmt(fine.occupied_volume_m3) +
                    " m^3, closed " + Fmt(fine.closed_volume_m3) + " m^3, enclosed " + Fmt(fine.enclosed_volume_m3) +
                    " m^3; " + std::to_string(fine.too_small_count) + " Gaussians too small for the grid");
      if (!vdb_staged.empty()) report.vdb_file = (out / "occupancy.vdb").string();
    }
    try {
      if (!options.no_hull) {
        timer.Tic();
        pugs::LogHighlight("CGAL convex hull ");
        report.convex_hull = pugs::volume::ConvexHullVolume(opaque);
        timer.LogDone(report.convex_hull->points, "centres");
        pugs::LogInfo("  convex hull " + Fmt(report.convex_hull->volume_m3) + " m^3");
      }
      if (options.alpha_radius > 0.0) {
        timer.Tic();
        pugs::LogHighlight("CGAL alpha shape ");
        report.alpha_shape = pugs::volume::AlphaShapeVolume(opaque, options.alpha_radius);
        timer.LogDone(report.alpha_shape->points, "centres");
        pugs::LogInfo("  alpha shape " + Fmt(report.alpha_shape->volume_m3) + " m^3");
      }
    } catch (const pugs::DataError& e) {
      clean_up();
      throw pugs::DataError(input, e.what());
    }
    for (const auto& m : pugs::volume::MassEstimates(report))
      pugs::LogInfo("  mass (" + m.name + ") " + Fmt(m.mass_kg.Mid()) + " kg [" + Fmt(m.mass_kg.low) + ", " +
                    Fmt(m.mass_kg.high) + "]");

    const std::string json = pugs::volume::VolumeReportToJson(report);
    if (!vdb_staged.empty()) {
      std::filesystem::rename(vdb_staged, out / "occupancy.vdb");
      std::filesystem::remove_all(vdb_tmp_dir);
    }
    pugs::WriteTextAtomically(out / "volume.json", json);
    pugs::LogInfo("Wrote " + (out / "volume.json").string());
  });
}
