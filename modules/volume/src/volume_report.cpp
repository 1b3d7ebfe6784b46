#include "pugs/volume/volume_report.h"

#include <nlohmann/json.hpp>

#include <algorithm>

#include "pugs/core/app.h"

namespace pugs::volume {

namespace {
using nlohmann::json;

json RangeJson(const Interval& r) { return {{"low", r.low}, {"high", r.high}, {"mid", r.Mid()}}; }

const char* DensitySourceName(DensitySource source) {
  switch (source) {
    case DensitySource::kProbabilities: return "mat_prob x materials.json density ranges";
    case DensitySource::kDensityField: return "the cloud's density field";
    case DensitySource::kNone: break;
  }
  return "none";
}
}  // namespace

std::vector<MassEstimate> MassEstimates(const VolumeReport& report) {
  std::vector<MassEstimate> out;
  const GaussianIntegral& g = report.integral;
  if (g.density_source == DensitySource::kNone) return out;
  auto add = [&](std::string name, std::string method, double volume) {
    out.push_back({std::move(name), std::move(method), volume, g.MassForVolume(volume)});
  };
  if (report.materials && report.materials->pure_volume_m3)
    add("paper", "pure volume (materials.json) x volume-weighted mean density (PUGS)",
        *report.materials->pure_volume_m3);
  add("gaussian_sum", "sum of opaque Gaussian volumes x mean density", g.volume_sum_m3);
  if (report.occupancy && !report.occupancy->levels.empty()) {
    const OccupancyLevel& finest = report.occupancy->levels.back();
    add("enclosed", "occupancy enclosed volume (finest voxel size) x mean density", finest.enclosed_volume_m3);
    if (report.occupancy->capped)
      add("enclosed_capped", "occupancy enclosed volume with open cavities capped x mean density",
          finest.capped_volume_m3);
    add("closed_shell", "occupancy closed shell volume (finest voxel size) x mean density",
        finest.closed_volume_m3);
  }
  if (report.surface_thickness && report.materials && report.materials->pure_volume_m3)
    out.push_back({"paper_surface_thickness",
                   "pure volume (materials.json) x plate-weighted mean density (occupancy surface voxels, each with "
                   "its nearest Gaussian's probabilities, x the material's thickness)",
                   *report.materials->pure_volume_m3,
                   report.surface_thickness->mean_density_kg_m3.Scaled(*report.materials->pure_volume_m3)});
  if (report.thickness)
    out.push_back({"thickness",
                   "NeRF2Physics thickness baseline: sum P rho c^2 t over surface cells, capped by the carved "
                   "volume, x " + std::to_string(report.thickness->correction_factor).substr(0, 4),
                   report.thickness->plate_volume_m3 * report.thickness->cap_scale, report.thickness->mass_kg});
  return out;
}

bool MassDependsOnLengthUnit(const VolumeReport& report, const std::string& name) {
  if (name == "paper") return false;
  if (name != "paper_surface_thickness") return true;
  const auto& bounded =
      report.surface_thickness ? report.surface_thickness->bounded_by_solid : std::vector<bool>();
  return std::any_of(bounded.begin(), bounded.end(), [](bool b) { return b; });
}

std::string VolumeReportToJson(const VolumeReport& report) {
  const GaussianIntegral& g = report.integral;
  json doc;
  doc["format"] = kVolumeFormat;
  doc["generator"] = "pugs_volume " + VersionString();
  doc["input"] = report.input;
  doc["materials_file"] = report.materials_path.empty() ? json(nullptr) : json(report.materials_path);
  doc["counts"] = {{"gaussians", g.total_count}, {"opaque", g.opaque_count}};
  if (report.occupancy) doc["counts"]["occupancy_gaussians"] = report.occupancy->gaussian_count;

  json volumes = json::array();
  volumes.push_back({{"name", "gaussian_sum"},
                     {"method", "sum over opaque Gaussians of (4/3) pi s1 s2 s3 x opacity x 0.6826^3 (PUGS)"},
                     {"volume_m3", g.volume_sum_m3},
                     {"parameters", {{"opacity_threshold", report.integration_options.opacity_threshold}}}});
  json table = json::array();
  if (report.occupancy && !report.occupancy->levels.empty()) {
    const OccupancyResult& o = *report.occupancy;
    const OccupancyLevel& finest = o.levels.back();
    json parameters = {{"mode", OccupancyModeName(o.mode)},
                       {"opacity_threshold", report.occupancy_opacity},
                       {"sigma_k", o.sigma_k},
                       {"voxel_size_m", o.voxel_size},
                       {"voxel_size_automatic", o.voxel_size_automatic},
                       {"initial_voxel_size_m", o.initial_voxel_size},
                       {"refinements", o.refinements},
                       {"refine_change", o.refine_change},
                       {"refine_stop", o.refine_stop},
                       {"refine_tolerance", report.occupancy_options.refine_tolerance},
                       {"refine_max_memory_mb", report.occupancy_options.refine_max_memory_mb},
                       {"closing_distance_m", o.closing_distance},
                       {"closing_automatic", o.closing_automatic},
                       {"closing_iterations", finest.closing_iterations},
                       {"max_memory_mb", report.occupancy_options.max_memory_mb}};
    if (o.mode == OccupancyMode::kDensity) {
      parameters["density_threshold"] = o.density_threshold;
      parameters["density_truncation_k"] = o.density_truncation_k;
    }
    volumes.push_back({{"name", "occupied_shell"},
                       {"method", o.mode == OccupancyMode::kDensity
                                      ? "OpenVDB: voxels whose summed opacity-weighted Gaussian density "
                                        "reaches the threshold x voxel volume"
                                      : "OpenVDB: active voxels of the k-sigma ellipsoids x voxel volume"},
                       {"volume_m3", finest.occupied_volume_m3},
                       {"parameters", parameters}});
    volumes.push_back({{"name", "closed_shell"},
                       {"method", "OpenVDB: occupied voxels after closing (dilate, erode; face neighbours)"},
                       {"volume_m3", finest.closed_volume_m3},
                       {"parameters", parameters}});
    json enclosed_parameters = parameters;
    if (o.support_axis >= 0)
      enclosed_parameters["support_plane"] = {{"side", DirectionName(o.support_axis, o.support_negative)},
                                              {"offset_m", o.support_offset}};
    if (o.free_space)
      enclosed_parameters["free_space"] = {{"tolerance_m", o.free_space_tolerance},
                                           {"views", o.free_space_views}};
    std::string enclosed_method =
        "OpenVDB: voxels the exterior flood fill cannot reach (closed shell included)";
    if (o.support_axis >= 0) enclosed_method += ", the support plane a wall";
    if (o.free_space) enclosed_method += ", entering only space some view saw empty";
    volumes.push_back({{"name", "enclosed"},
                       {"method", enclosed_method},
                       {"volume_m3", finest.enclosed_volume_m3},
                       {"parameters", enclosed_parameters}});
    if (o.capped) {
      json capped_parameters = enclosed_parameters;
      capped_parameters["cap_up"] = DirectionName(o.cap_up_axis, o.cap_up_negative);
      volumes.push_back({{"name", "enclosed_capped"},
                         {"method", "OpenVDB: enclosed, plus open cavities capped at their rim (exterior voxels "
                                    "enclosed in their slice normal to the up axis, with the object below)"},
                         {"volume_m3", finest.capped_volume_m3},
                         {"parameters", capped_parameters}});
    }
    if (o.particle_level_set)
      volumes.push_back({{"name", "particle_level_set"},
                         {"method", "OpenVDB ParticlesToLevelSet of balls of k x the largest sigma, levelSetVolume "
                                    "(isotropic upper bound of the occupied shell)"},
                         {"volume_m3", o.particle_level_set->volume_m3},
                         {"parameters", {{"sigma_k", o.sigma_k},
                                         {"voxel_size_m", o.particle_level_set->voxel_size},
                                         {"below_min_radius", o.particle_level_set->min_count},
                                         {"above_max_radius", o.particle_level_set->max_count}}}});
    for (const auto& l : o.levels)
      table.push_back({{"voxel_size_m", l.voxel_size},
                       {"closing_iterations", l.closing_iterations},
                       {"occupied_voxels", l.occupied_voxels},
                       {"closed_voxels", l.closed_voxels},
                       {"enclosed_voxels", l.enclosed_voxels},
                       {"unseen_voxels", l.unseen_voxels},
                       {"occupied_volume_m3", l.occupied_volume_m3},
                       {"closed_volume_m3", l.closed_volume_m3},
                       {"enclosed_volume_m3", l.enclosed_volume_m3},
                       {"capped_volume_m3", o.capped ? json(l.capped_volume_m3) : json(nullptr)},
                       {"too_small_gaussians", l.too_small_count},
                       {"thin_gaussians", l.thin_count},
                       {"grid_dims", {l.dims[0], l.dims[1], l.dims[2]}},
                       {"memory_mb", l.memory_mb},
                       {"seconds", l.seconds}});
    doc["counts"]["too_small_for_grid"] = finest.too_small_count;
    doc["counts"]["widened_thin_axes"] = finest.thin_count;
  }
  if (report.convex_hull)
    volumes.push_back({{"name", "convex_hull"},
                       {"method", "CGAL convex hull of the opaque Gaussian centres (upper bound)"},
                       {"volume_m3", report.convex_hull->volume_m3},
                       {"parameters", {{"points", report.convex_hull->points}, {"faces", report.convex_hull->faces}}}});
  if (report.alpha_shape)
    volumes.push_back({{"name", "alpha_shape"},
                       {"method", "CGAL regularised alpha shape of the opaque Gaussian centres (interior cells)"},
                       {"volume_m3", report.alpha_shape->volume_m3},
                       {"parameters", {{"alpha_radius_m", report.alpha_radius},
                                       {"points", report.alpha_shape->points},
                                       {"interior_cells", report.alpha_shape->faces}}}});
  if (report.carving)
    volumes.push_back({{"name", "carved_visual_hull"},
                       {"method", "space carving: voxels inside every view's alpha mask (NeRF2Physics' cap, "
                                  "silhouettes only; an upper bound)"},
                       {"volume_m3", report.carving->volume_m3},
                       {"parameters", {{"voxel_size_m", report.carving->voxel_size},
                                       {"grid_dims", {report.carving->dims[0], report.carving->dims[1],
                                                      report.carving->dims[2]}},
                                       {"views", report.carving->views},
                                       {"alpha_threshold", report.carving_options.alpha_threshold},
                                       {"touches_box", report.carving->touches_box}}}});
  if (report.materials && report.materials->pure_volume_m3)
    volumes.push_back({{"name", "pure_volume"},
                       {"method", "language model's pure volume (materials.json)"},
                       {"volume_m3", *report.materials->pure_volume_m3},
                       {"parameters", json::object()}});
  doc["volumes"] = volumes;
  doc["convergence"] = table;
  doc["vdb_file"] = report.vdb_file.empty() ? json(nullptr) : json(report.vdb_file);

  json density = {{"source", DensitySourceName(g.density_source)}};
  if (g.density_source != DensitySource::kNone) {
    density["volume_weighted_mean_kg_m3"] = RangeJson(g.mean_density_kg_m3);
    density["weighted_mass_kg"] = RangeJson(g.weighted_mass_kg);
    if (report.materials) {
      json fractions = json::object();
      for (std::size_t k = 0; k < g.material_volume_fraction.size(); ++k)
        fractions[report.materials->names[k]] = g.material_volume_fraction[k];
      density["material_volume_fraction"] = fractions;
      if (report.surface_thickness) {
        json plate = json::object();
        for (std::size_t k = 0; k < report.surface_thickness->fraction.size(); ++k)
          plate[report.materials->names[k]] = report.surface_thickness->fraction[k];
        density["surface_thickness_fraction"] = plate;
        density["surface_thickness_mean_kg_m3"] = RangeJson(report.surface_thickness->mean_density_kg_m3);
        density["surface_voxels"] = report.surface_thickness->surface_voxels;
        const auto& st = *report.surface_thickness;
        if (!st.solid_volume_m3.empty()) {
          json bounds = json::object();
          for (std::size_t k = 0; k < st.solid_volume_m3.size(); ++k)
            bounds[report.materials->names[k]] = {{"plate_m3", st.plate_volume_m3[k]},
                                                  {"solid_m3", st.solid_volume_m3[k]},
                                                  {"bounded_by_solid", bool(st.bounded_by_solid[k])}};
          density["surface_thickness_volumes"] = bounds;
        }
      }
    }
  }
  doc["density"] = density;

  json masses = json::array();
  for (const auto& m : MassEstimates(report))
    masses.push_back({{"name", m.name}, {"method", m.method}, {"volume_m3", m.volume_m3}, {"mass_kg", RangeJson(m.mass_kg)}});
  doc["mass"] = masses;
  if (report.thickness) {
    const ThicknessEstimate& t = *report.thickness;
    doc["thickness"] = {{"points_from", t.points_from},
                        {"diag_m", t.diag_m},
                        {"cell_m", t.cell_m},
                        {"points", t.points},
                        {"plate_mass_kg", RangeJson(t.plate_mass_kg)},
                        {"plate_volume_m3", t.plate_volume_m3},
                        {"cap_volume_m3", t.cap_volume_m3 ? json(*t.cap_volume_m3) : json(nullptr)},
                        {"cap_scale", t.cap_scale},
                        {"correction_factor", t.correction_factor},
                        {"mass_kg", RangeJson(t.mass_kg)}};
  }
  if (report.materials && report.materials->pure_volume_m3 && report.occupancy && !report.occupancy->levels.empty() &&
      report.occupancy->levels.back().enclosed_volume_m3 > 0.0)
    doc["fill_factor"] = *report.materials->pure_volume_m3 / report.occupancy->levels.back().enclosed_volume_m3;
  return doc.dump(2) + "\n";
}

}  // namespace pugs::volume
