#include "pugs/volume/mass_report.h"

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "pugs/core/format.h"
#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/options.h"
#include "pugs/vlm/encoding.h"

namespace pugs::volume {

bool ReportOptions::Check() const {
  PUGS_CHECK_OPTION_GT(disagreement_factor, 1.0);
  return true;
}

const ReportEstimate* MassReport::Find(const std::string& name) const {
  for (const auto& e : estimates)
    if (e.name == name) return &e;
  return nullptr;
}

const ReportEstimate* MassReport::Primary() const {
  if (const ReportEstimate* paper = Find("paper")) return paper;
  const ReportEstimate* geometric = Find("geometric");
  return geometric && !InUnknownUnits(*geometric) ? geometric : nullptr;
}

bool MassReport::InUnknownUnits(const ReportEstimate& e) const {
  return !metric_scale && MassDependsOnLengthUnit(volume, e.name);
}

std::string FileSha256(const std::filesystem::path& path) { return vlm::Sha256Hex(ReadTextFile(path)); }

std::optional<ReportScaleSource> ReadCaptureScaleSource(const std::filesystem::path& scene_root) {
  const std::filesystem::path path =
      std::filesystem::is_regular_file(scene_root) ? scene_root.parent_path() / "capture.json" : scene_root / "capture.json";
  if (!std::filesystem::is_regular_file(path)) return std::nullopt;
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadTextFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw DataError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || !doc.contains("scale") || !doc["scale"].is_object() || !doc["scale"].contains("source") ||
      !doc["scale"]["source"].is_string())
    throw DataError(path, "no scale.source (expected pugs.capture/1, see docs/capture.md)");
  const nlohmann::json& scale = doc["scale"];
  ReportScaleSource out;
  out.file = path.string();
  out.source = scale["source"].get<std::string>();
  // capture.json before the language-model fallback named the first two differently.
  if (out.source == "marker") out.source = "aruco";
  if (out.source == "object_height") out.source = "known_dimension";
  if (out.source != "aruco" && out.source != "known_dimension" && out.source != "language_model" && out.source != "none")
    throw DataError(path, "scale.source \"" + out.source + "\" is not aruco, known_dimension, language_model or none");
  if (scale.contains("relative_uncertainty") && scale["relative_uncertainty"].is_number())
    out.relative_uncertainty = scale["relative_uncertainty"].get<double>();
  if (scale.contains("detail") && scale["detail"].is_string()) out.detail = scale["detail"].get<std::string>();
  return out;
}

namespace {

using nlohmann::json;

std::string Fmt(double v, int digits = 4) { return FormatNumber(v, digits); }

const char* AxisName(int axis) { return axis == 0 ? "x" : axis == 1 ? "y" : "z"; }

std::optional<Interval> ThicknessOf(const MaterialCandidates& m, std::size_t k) {
  return k < m.thickness_m.size() ? m.thickness_m[k] : std::nullopt;
}

// The grasp rule with the primary mass estimate (grasp.h); sets `unavailable` when it cannot.
void ApplyGraspRule(MassReport& report) {
  ReportGrasp& grasp = *report.grasp;
  grasp.suggestion.reset();
  grasp.unavailable.clear();
  const ReportEstimate* primary = report.Primary();
  const GraspProperties& p = grasp.properties;
  if (p.gaussians < 4)
    grasp.unavailable = "fewer than 4 Gaussians above the occupancy opacity";
  else if (!p.young_gpa)
    grasp.unavailable = "the Gaussians carry no Young's modulus (the materials give none, or the cloud is not "
                        "propagated)";
  else if (!primary)
    grasp.unavailable = "no mass estimate";
  else if (!report.metric_scale)
    grasp.unavailable = "the scene has no metric scale, so the object's width (and the opening) is unknown";
  if (!grasp.unavailable.empty()) return;
  grasp.mass_kg = primary->mass_kg;
  grasp.suggestion = SuggestGrasp({*p.young_gpa, p.friction, {primary->mass_kg.low, primary->mass_kg.high}, p.width_m},
                                  grasp.options);
}

}  // namespace

void FinishMassReport(MassReport& report) {
  CheckOptions(report.options);
  const VolumeReport& v = report.volume;
  const GaussianIntegral& g = v.integral;
  report.estimates.clear();
  report.fill_factor.reset();
  report.fill_factor_basis.clear();
  std::vector<std::string>& warnings = report.warnings;
  const OccupancyLevel* finest =
      v.occupancy && !v.occupancy->levels.empty() ? &v.occupancy->levels.back() : nullptr;
  const bool densities = g.density_source != DensitySource::kNone;
  if (!densities) warnings.push_back("no densities (no --materials and no density field): no mass estimates");
  if (densities && v.materials && v.materials->pure_volume_m3) {
    const double pure = *v.materials->pure_volume_m3;
    report.estimates.push_back(
        {"paper", "Paper (PUGS)",
         "the model's pure volume x the volume-weighted mean density of the opaque Gaussians",
         g.MassForVolume(pure), pure, true});
  } else if (densities) {
    warnings.push_back(std::string("the materials give no pure volume: no paper (PUGS) estimate; ") +
                       (report.metric_scale
                            ? "mass_kg is the geometric one"
                            : "and with no metric scale the geometric one is in unknown units, "
                              "so there is no mass in kg (mass_kg is null)"));
  }
  if (densities && v.surface_thickness && v.materials && v.materials->pure_volume_m3) {
    // The paper's scale with weights that do not count surface Gaussians' volume (docs/volume.md).
    const double pure = *v.materials->pure_volume_m3;
    report.estimates.push_back(
        {"paper_surface_thickness", "Paper, plate-weighted (pugs)",
         "the model's pure volume x the mean density weighted by surface area x the model's "
         "thickness of each material, at most the enclosed solid labelled with it (occupancy "
         "voxels, each with its nearest Gaussian's probabilities)",
         v.surface_thickness->mean_density_kg_m3.Scaled(pure), pure, true});
  }
  if (densities && finest) {
    report.estimates.push_back({"geometric", "Geometric",
                                "occupancy enclosed volume (finest voxel size, uncapped: the solid the voxels see) x "
                                "the volume-weighted mean density",
                                g.MassForVolume(finest->enclosed_volume_m3), finest->enclosed_volume_m3});
  }
  if (v.thickness) {
    report.estimates.push_back({"thickness", "Thickness (NeRF2Physics)",
                                "sum over surface cells of P rho c^2 t (the model's thickness), capped by the carved "
                                "volume, x the correction factor",
                                v.thickness->mass_kg, v.thickness->plate_volume_m3 * v.thickness->cap_scale});
    if (!v.thickness->cap_volume_m3)
      warnings.push_back("thickness estimate not capped: no --scene, so no carved volume");
  } else if (densities && v.materials) {
    if (!v.materials->HasAllThicknesses())
      warnings.push_back("no thickness estimate: the materials do not give thickness_m for every material");
  }
  if (finest && v.materials && v.materials->pure_volume_m3 && !report.metric_scale) {
    report.fill_factor_basis =
        "not computed: the pure volume is in m^3, the enclosed volume in the scene's unknown unit cubed";
  } else if (finest && v.materials && v.materials->pure_volume_m3) {
    const bool capped = v.occupancy->capped;
    const double enclosed = capped ? finest->capped_volume_m3 : finest->enclosed_volume_m3;
    if (enclosed > 0.0) {
      report.fill_factor = *v.materials->pure_volume_m3 / enclosed;
      report.fill_factor_basis = capped ? "pure volume / enclosed volume with open cavities capped"
                                        : "pure volume / enclosed volume (uncapped)";
      if (*report.fill_factor > 1.25)
        warnings.push_back("the model's pure volume is " + Fmt(*report.fill_factor, 3) +
                           " x the enclosed volume: more solid than fits in the object (pure volume or scale wrong)");
    }
  }
  if (!report.metric_scale)
    warnings.push_back(
        "the scene has no known metric scale (" + report.scale +
        "): the geometric and thickness estimates assume the cloud is in metres, so they are in "
        "unknown units (unknown_units), not charted and not compared with the others; the paper "
        "estimate does not depend on it, the plate-weighted one only where the labelled solid bounds "
        "a material's plates");
  if (report.scale_source.source == "language_model")
    warnings.push_back("the scale to metres comes from the language model's size estimate" +
                       (report.scale_source.relative_uncertainty
                            ? " (about " + Fmt(100 * *report.scale_source.relative_uncertainty, 2) + " % uncertain)"
                            : std::string()) +
                       ": volumes scale with its cube; a marker or a measured dimension is better");
  if (report.grasp) ApplyGraspRule(report);
  // Disagreement between estimates. Without a metric scale the geometric and thickness masses
  // scale with the unknown unit (as its cube and square), so a factor between them says nothing.
  for (std::size_t i = 0; i < report.estimates.size(); ++i)
    for (std::size_t j = i + 1; j < report.estimates.size(); ++j) {
      if (report.InUnknownUnits(report.estimates[i]) || report.InUnknownUnits(report.estimates[j])) continue;
      const double a = report.estimates[i].mass_kg.Mid(), b = report.estimates[j].mass_kg.Mid();
      if (!(a > 0.0) || !(b > 0.0)) continue;
      const double ratio = std::max(a / b, b / a);
      if (ratio > report.options.disagreement_factor)
        warnings.push_back(report.estimates[i].name + " (" + Fmt(a, 3) + " kg) and " + report.estimates[j].name +
                           " (" + Fmt(b, 3) + " kg) estimates differ by a factor " + Fmt(ratio, 3) + " (more than " +
                           Fmt(report.options.disagreement_factor, 3) + ")");
    }
  if (finest && finest->too_small_count > v.occupancy->gaussian_count / 100)
    warnings.push_back(std::to_string(finest->too_small_count) + " of " + std::to_string(v.occupancy->gaussian_count) +
                       " Gaussians are too small for the finest voxel grid");
  if (v.carving && v.carving->touches_box)
    warnings.push_back("the carved visual hull reaches the carving box: the carved volume may be too small");
  if (g.density_source == DensitySource::kDensityField)
    warnings.push_back("densities from the cloud's density field, not from material probabilities");
}

std::vector<ReportImage> OccupancySliceImages(const OccupancyResult& occupancy, int min_size,
                                              const std::string& length_unit) {
  std::vector<ReportImage> images;
  static const cv::Vec3b kColours[4] = {
      {255, 255, 255},  // outside (BGR)
      {235, 206, 135},  // enclosed: light blue
      {64, 64, 64},     // occupied shell: dark grey
      {0, 140, 255},    // capped cavity: orange
  };
  for (const OccupancySlice& s : occupancy.slices) {
    if (s.width <= 0 || s.height <= 0) continue;
    cv::Mat image(s.height, s.width, CV_8UC3);
    for (int r = 0; r < s.height; ++r)
      for (int c = 0; c < s.width; ++c)
        image.at<cv::Vec3b>(s.height - 1 - r, c) = kColours[std::min<int>(3, s.labels[std::size_t(r) * s.width + c])];
    const int factor = std::max(1, static_cast<int>(std::ceil(double(min_size) / std::max(s.width, s.height))));
    if (factor > 1) cv::resize(image, image, {}, factor, factor, cv::INTER_NEAREST);
    std::vector<unsigned char> png;
    cv::imencode(".png", image, png);
    const int a = s.normal_axis == 0 ? 1 : 0, b = s.normal_axis == 2 ? 1 : 2;
    ReportImage out;
    out.caption = std::string("slice ") + AxisName(s.normal_axis) + " = " + Fmt(s.position_m, 4) + " " +
                  length_unit + " (horizontal " + AxisName(a) + ", vertical " + AxisName(b) + " up)";
    out.png.assign(png.begin(), png.end());
    images.push_back(std::move(out));
  }
  return images;
}

namespace {

json EstimateJson(const MassReport& report, const ReportEstimate& e) {
  return {{"title", e.title},
          {"method", e.method},
          {"low_kg", e.mass_kg.low},
          {"high_kg", e.mass_kg.high},
          {"mid_kg", e.mass_kg.Mid()},
          {"volume_m3", e.volume_m3},
          {"unknown_units", report.InUnknownUnits(e)}};
}

json VolumesJson(const VolumeReport& v) {
  json out = json::object();
  out["gaussian_sum"] = v.integral.volume_sum_m3;
  if (v.occupancy && !v.occupancy->levels.empty()) {
    const OccupancyLevel& f = v.occupancy->levels.back();
    out["occupied_shell"] = f.occupied_volume_m3;
    out["closed_shell"] = f.closed_volume_m3;
    out["enclosed"] = f.enclosed_volume_m3;
    if (v.occupancy->capped) out["enclosed_capped"] = f.capped_volume_m3;
    if (v.occupancy->particle_level_set) out["particle_level_set"] = v.occupancy->particle_level_set->volume_m3;
  }
  if (v.convex_hull) out["convex_hull"] = v.convex_hull->volume_m3;
  if (v.alpha_shape) out["alpha_shape"] = v.alpha_shape->volume_m3;
  if (v.carving) out["carved_visual_hull"] = v.carving->volume_m3;
  if (v.materials && v.materials->pure_volume_m3) out["pure_volume"] = *v.materials->pure_volume_m3;
  return out;
}

json Pair(const std::optional<std::pair<double, double>>& v) {
  return v ? json::array({v->first, v->second}) : json(nullptr);
}

json GraspJson(const ReportGrasp& g) {
  const GraspProperties& p = g.properties;
  const GraspOptions& o = g.options;
  json out;
  out["available"] = g.suggestion.has_value();
  out["unavailable"] = g.unavailable.empty() ? json(nullptr) : json(g.unavailable);
  out["rule"] = GraspRuleText(o);
  out["gripper"] = {{"width_m", o.stroke_m}, {"max_force_n", o.max_force_n}, {"clearance_m", o.clearance_m},
                    {"safety_factor", o.safety_factor}, {"default_friction", o.default_friction}};
  out["young_gpa"] = Pair(p.young_gpa);
  out["young_known_fraction"] = p.young_known_fraction;
  out["friction"] = Pair(p.friction);
  out["friction_known_fraction"] = p.friction_known_fraction;
  out["object_width_m"] = p.width_m;
  out["grasp_axis"] = json::array({p.grasp_axis.x(), p.grasp_axis.y(), p.grasp_axis.z()});
  out["gaussians"] = p.gaussians;
  if (g.suggestion) {
    const GraspSuggestion& s = *g.suggestion;
    out["mass_kg"] = json::array({g.mass_kg.low, g.mass_kg.high});
    out["young_midpoint_gpa"] = std::sqrt(p.young_gpa->first * p.young_gpa->second);
    out["stiffness_class"] = s.stiffness_class;
    out["opening_m"] = s.opening_m;
    out["fits"] = s.fits;
    out["friction_used"] = s.friction_used;
    out["force_min_n"] = s.force_min_n;
    out["force_max_n"] = s.force_max_n;
    out["safe"] = s.safe;
    out["note"] = s.note;
  }
  return out;
}

}  // namespace

std::string MassReportToJson(const MassReport& report) {
  const VolumeReport& v = report.volume;
  json doc;
  doc["format"] = kReportFormat;
  doc["generator"] = "pugs_volume " + VersionString();
  doc["id"] = report.id;
  doc["description"] = report.description;
  const ReportEstimate* primary = report.Primary();
  doc["mass_kg"] = primary ? json::array({primary->mass_kg.low, primary->mass_kg.high}) : json(nullptr);
  doc["mass_mid_kg"] = primary ? json(primary->mass_kg.Mid()) : json(nullptr);
  doc["mass_estimate"] = primary ? json(primary->name) : json(nullptr);
  json estimates = json::object();
  for (const auto& e : report.estimates) estimates[e.name] = EstimateJson(report, e);
  if (estimates.contains("geometric") && report.fill_factor) estimates["geometric"]["fill_factor"] = *report.fill_factor;
  if (estimates.contains("thickness")) {
    const ThicknessEstimate& t = *v.thickness;
    json& j = estimates["thickness"];
    j["points_from"] = t.points_from;
    j["cell_m"] = t.cell_m;
    j["points"] = t.points;
    j["plate_low_kg"] = t.plate_mass_kg.low;
    j["plate_high_kg"] = t.plate_mass_kg.high;
    j["plate_volume_m3"] = t.plate_volume_m3;
    j["cap_volume_m3"] = t.cap_volume_m3 ? json(*t.cap_volume_m3) : json(nullptr);
    j["cap_scale"] = t.cap_scale;
    j["correction_factor"] = t.correction_factor;
  }
  doc["estimates"] = estimates;
  doc["fill_factor"] = report.fill_factor ? json(*report.fill_factor) : json(nullptr);
  doc["fill_factor_basis"] = report.fill_factor_basis;
  const GaussianIntegral& g = v.integral;
  json density = {{"source", g.density_source == DensitySource::kProbabilities ? "mat_prob x materials.json density ranges"
                             : g.density_source == DensitySource::kDensityField ? "the cloud's density field"
                                                                                 : "none"}};
  if (g.density_source != DensitySource::kNone) {
    density["mean_low_kg_m3"] = g.mean_density_kg_m3.low;
    density["mean_high_kg_m3"] = g.mean_density_kg_m3.high;
    if (v.materials) {
      json materials = json::array();
      for (std::size_t k = 0; k < v.materials->names.size(); ++k) {
        json m = {{"name", v.materials->names[k]},
                  {"density_kg_m3", {v.materials->density_kg_m3[k].low, v.materials->density_kg_m3[k].high}},
                  {"volume_fraction", k < g.material_volume_fraction.size() ? g.material_volume_fraction[k] : 0.0}};
        const std::optional<Interval> t = ThicknessOf(*v.materials, k);
        m["thickness_m"] = t ? json::array({t->low, t->high}) : json(nullptr);
        // The plate weights of paper_surface_thickness (null without them).
        const auto& st = v.surface_thickness;
        m["plate_fraction"] = st && k < st->fraction.size() ? json(st->fraction[k]) : json(nullptr);
        m["plate_m3"] = st && k < st->plate_volume_m3.size() ? json(st->plate_volume_m3[k]) : json(nullptr);
        m["solid_m3"] = st && k < st->solid_volume_m3.size() ? json(st->solid_volume_m3[k]) : json(nullptr);
        materials.push_back(m);
      }
      density["materials"] = materials;
    }
  }
  doc["density"] = density;
  doc["volumes"] = VolumesJson(v);
  json table = json::array();
  if (v.occupancy)
    for (const auto& l : v.occupancy->levels)
      table.push_back({{"voxel_size_m", l.voxel_size},
                       {"occupied_m3", l.occupied_volume_m3},
                       {"closed_m3", l.closed_volume_m3},
                       {"enclosed_m3", l.enclosed_volume_m3},
                       {"capped_m3", v.occupancy->capped ? json(l.capped_volume_m3) : json(nullptr)},
                       {"too_small_gaussians", l.too_small_count},
                       {"seconds", l.seconds}});
  doc["convergence"] = table;
  doc["counts"] = {{"gaussians", g.total_count}, {"opaque", g.opaque_count}};
  if (v.occupancy && !v.occupancy->levels.empty()) {
    doc["counts"]["too_small_for_grid"] = v.occupancy->levels.back().too_small_count;
    doc["counts"]["occupancy_gaussians"] = v.occupancy->gaussian_count;
    doc["occupancy"] = {{"opacity_threshold", v.occupancy_opacity},
                        {"sigma_k", v.occupancy->sigma_k},
                        {"voxel_size_m", v.occupancy->voxel_size},
                        {"closing_distance_m", v.occupancy->closing_distance},
                        {"cap_up", v.occupancy->capped ? json(DirectionName(v.occupancy->cap_up_axis,
                                                                            v.occupancy->cap_up_negative))
                                                       : json(nullptr)}};
    doc["occupancy"]["support_plane"] =
        v.occupancy->support_axis >= 0
            ? json{{"side", DirectionName(v.occupancy->support_axis, v.occupancy->support_negative)},
                   {"offset_m", v.occupancy->support_offset}}
            : json(nullptr);
    doc["occupancy"]["free_space"] = v.occupancy->free_space
                                         ? json{{"tolerance_m", v.occupancy->free_space_tolerance},
                                                {"views", v.occupancy->free_space_views}}
                                         : json(nullptr);
    doc["occupancy"]["mode"] = OccupancyModeName(v.occupancy->mode);
    doc["occupancy"]["density_threshold"] =
        v.occupancy->mode == OccupancyMode::kDensity ? json(v.occupancy->density_threshold) : json(nullptr);
  }
  doc["scale"] = {{"metric", report.metric_scale}, {"basis", report.scale}};
  doc["scale"]["source"] = report.scale_source.source;
  doc["scale"]["relative_uncertainty"] =
      report.scale_source.relative_uncertainty ? json(*report.scale_source.relative_uncertainty) : json(nullptr);
  doc["scale"]["detail"] = report.scale_source.detail;
  doc["scale"]["file"] = report.scale_source.file.empty() ? json(nullptr) : json(report.scale_source.file);
  if (report.grasp) doc["grasp"] = GraspJson(*report.grasp);
  doc["disagreement_factor"] = report.options.disagreement_factor;
  doc["warnings"] = report.warnings;
  json inputs = json::array();
  for (const auto& in : report.inputs)
    inputs.push_back({{"role", in.role}, {"path", in.path}, {"sha256", in.sha256.empty() ? json(nullptr) : json(in.sha256)}});
  doc["inputs"] = inputs;
  doc["files"] = {{"volume_json", "volume.json"},
                  {"vdb", v.vdb_file.empty() ? json(nullptr) : json("occupancy.vdb")},
                  {"html", "report.html"}};
  return doc.dump(2) + "\n";
}

// ---------------------------------------------------------------------------------------
// The page

namespace {

std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out.push_back(c);
    }
  }
  return out;
}

// A number on the page, tagged with its JSON pointer into report.json.
std::string Num(const std::string& pointer, double value, int digits = 4) {
  return "<span class=\"num\" data-key=\"" + pointer + "\">" + Fmt(value, digits) + "</span>";
}

std::string ImageTag(const ReportImage& image) {
  return "<figure><img alt=\"" + Escape(image.caption) + "\" src=\"data:image/png;base64," +
         vlm::Base64Encode(image.png) + "\"><figcaption>" + Escape(image.caption) + "</figcaption></figure>";
}

// Horizontal bars: [low, high] as a bar, the midpoint as a tick, its value at the right.
// Only the estimates in kg: one in unknown units would set the axis and say nothing.
std::string BarChart(const MassReport& report) {
  if (report.estimates.empty()) return "<p>No mass estimates.</p>";
  std::vector<const ReportEstimate*> charted;
  std::string left_out;
  for (const auto& e : report.estimates) {
    if (!report.InUnknownUnits(e))
      charted.push_back(&e);
    else
      left_out += (left_out.empty() ? "" : ", ") + Escape(e.title);
  }
  const std::string note =
      left_out.empty() ? std::string()
                       : "<p>Not charted, in unknown units without a metric scale: " + left_out + ".</p>";
  if (charted.empty()) return "<p>No estimate in kg to chart.</p>" + note;
  const int width = 760, left = 200, right = 120, row = 44, top = 20;
  const int height = top + row * static_cast<int>(charted.size()) + 48;
  double max_value = 0.0;
  for (const ReportEstimate* e : charted) max_value = std::max(max_value, e->mass_kg.high);
  if (!(max_value > 0.0)) max_value = 1.0;
  // A round axis end.
  const double magnitude = std::pow(10.0, std::floor(std::log10(max_value)));
  double axis_end = magnitude;
  for (double step : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (step * magnitude >= max_value * 1.05) {
      axis_end = step * magnitude;
      break;
    }
  const double plot = width - left - right;
  auto x = [&](double value) { return left + plot * value / axis_end; };
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"chart\" width=\"" << width << "\" height=\"" << height
      << "\" viewBox=\"0 0 " << width << " " << height << "\" role=\"img\" aria-label=\"mass estimates\">\n";
  for (int t = 0; t <= 5; ++t) {
    const double value = axis_end * t / 5.0;
    svg << "<line x1=\"" << x(value) << "\" y1=\"" << top - 5 << "\" x2=\"" << x(value) << "\" y2=\"" << height - 30
        << "\" stroke=\"#ddd\"/>\n<text class=\"tick\" x=\"" << x(value) << "\" y=\"" << height - 20
        << "\" text-anchor=\"middle\">" << Fmt(value, 3) << "</text>\n";
  }
  svg << "<text class=\"tick\" x=\"" << left + plot / 2 << "\" y=\"" << height - 2
      << "\" text-anchor=\"middle\">mass (kg)</text>\n";
  static const char* kColours[] = {"#1f77b4", "#2ca02c", "#d62728", "#9467bd"};
  for (std::size_t i = 0; i < charted.size(); ++i) {
    const ReportEstimate& e = *charted[i];
    const double y = top + row * static_cast<double>(i);
    const double x0 = x(e.mass_kg.low), x1 = std::max(x(e.mass_kg.high), x0 + 2.0), xm = x(e.mass_kg.Mid());
    const std::string key = "/estimates/" + e.name + "/";
    svg << "<text x=\"" << left - 10 << "\" y=\"" << y + 24 << "\" text-anchor=\"end\">" << Escape(e.title) << "</text>\n"
        << "<rect class=\"bar\" x=\"" << x0 << "\" y=\"" << y + 8 << "\" width=\"" << x1 - x0
        << "\" height=\"24\" fill=\"" << kColours[i % 4] << "\"/>\n"
        << "<line x1=\"" << xm << "\" y1=\"" << y + 4 << "\" x2=\"" << xm << "\" y2=\"" << y + 36
        << "\" stroke=\"#000\" stroke-width=\"2\"/>\n"
        << "<text x=\"" << x1 + 8 << "\" y=\"" << y + 24 << "\"><tspan data-key=\"" << key << "mid_kg\">"
        << Fmt(e.mass_kg.Mid()) << "</tspan> kg</text>\n";
  }
  svg << "</svg>";
  return svg.str() + note;
}

const char* kStyle = R"css(
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 24px; color: #222; max-width: 1100px; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 8px 0; font-size: 14px; }
th, td { border: 1px solid #ccc; padding: 4px 8px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.n { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.warn { background: #fff4e0; border-left: 4px solid #e69500; padding: 6px 10px; margin: 4px 0; }
.ok { background: #eef7ee; border-left: 4px solid #2ca02c; padding: 6px 10px; }
figure { display: inline-block; margin: 6px; text-align: center; font-size: 12px; }
figure img { image-rendering: pixelated; border: 1px solid #ccc; max-width: 340px; }
.chart text { font-size: 13px; } .chart .tick { font-size: 11px; fill: #555; }
.legend span { display: inline-block; width: 12px; height: 12px; margin: 0 4px 0 12px; border: 1px solid #999; }
code { font-size: 12px; word-break: break-all; }
)css";

std::string GraspHtml(const ReportGrasp& g) {
  const GraspProperties& p = g.properties;
  std::ostringstream h;
  h << "<h2>Grasp (parallel gripper)</h2>\n";
  if (!g.suggestion) {
    h << "<p class=\"warn\">No grasp suggestion: " << Escape(g.unavailable) << ".</p>\n";
  } else {
    const GraspSuggestion& s = *g.suggestion;
    h << "<p" << (s.safe ? "" : " class=\"warn\"") << "><b>Stiffness class: <span data-grasp=\"stiffness_class\">"
      << Escape(s.stiffness_class) << "</span></b>; open the jaws to " << Num("/grasp/opening_m", s.opening_m)
      << " m and grip with " << Num("/grasp/force_min_n", s.force_min_n) << " to "
      << Num("/grasp/force_max_n", s.force_max_n) << " N per jaw" << (s.safe ? "." : ": not safe.");
    if (!s.note.empty()) h << " " << Escape(s.note) << ".";
    h << "</p>\n<table>\n<tr><th>input</th><th>value</th></tr>\n"
      << "<tr><td>Young's modulus (GPa), volume-weighted over the Gaussians</td><td class=\"n\">"
      << Num("/grasp/young_gpa/0", p.young_gpa->first) << " - " << Num("/grasp/young_gpa/1", p.young_gpa->second)
      << " (geometric midpoint " << Num("/grasp/young_midpoint_gpa", std::sqrt(p.young_gpa->first * p.young_gpa->second))
      << "; known on a volume fraction " << Num("/grasp/young_known_fraction", p.young_known_fraction)
      << " of the Gaussians)</td></tr>\n<tr><td>friction coefficient</td><td class=\"n\">";
    if (p.friction)
      h << Num("/grasp/friction/0", p.friction->first) << " - " << Num("/grasp/friction/1", p.friction->second);
    else
      h << "not predicted";
    h << "; used " << Num("/grasp/friction_used", s.friction_used) << "</td></tr>\n"
      << "<tr><td>mass (kg), the primary estimate</td><td class=\"n\">" << Num("/grasp/mass_kg/0", g.mass_kg.low)
      << " - " << Num("/grasp/mass_kg/1", g.mass_kg.high) << "</td></tr>\n"
      << "<tr><td>object width across the grasp (m)</td><td class=\"n\">" << Num("/grasp/object_width_m", p.width_m)
      << "</td></tr>\n<tr><td>gripper width (stroke, m) / maximum force per jaw (N)</td><td class=\"n\">"
      << Num("/grasp/gripper/width_m", g.options.stroke_m) << " / " << Num("/grasp/gripper/max_force_n", g.options.max_force_n)
      << "</td></tr>\n</table>\n";
  }
  h << "<p>Rule: " << Escape(GraspRuleText(g.options)) << " The jaws close along the Gaussians' smallest principal "
       "axis; the width is the centres' 1st-99th percentile extent along it plus a k-sigma radius on each side.</p>\n";
  return h.str();
}

}  // namespace

std::string MassReportToHtml(const MassReport& report) {
  const VolumeReport& v = report.volume;
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>pugs report: "
    << Escape(report.id) << "</title>\n<style>" << kStyle << "</style>\n</head>\n<body>\n";
  h << "<h1>Mass of " << Escape(report.id) << "</h1>\n";
  if (!report.description.empty()) h << "<p>" << Escape(report.description) << "</p>\n";
  if (const ReportEstimate* primary = report.Primary())
    h << "<p><b>Mass, " << Escape(primary->title) << " estimate: " << Num("/mass_mid_kg", primary->mass_kg.Mid()) << " kg</b>, range "
      << Num("/mass_kg/0", primary->mass_kg.low) << " to " << Num("/mass_kg/1", primary->mass_kg.high) << " kg</p>\n";
  else if (!report.estimates.empty() && !report.metric_scale)
    h << "<p><b>No mass in kg</b>: the estimates below depend on the scene's unknown length unit (see the "
         "warnings).</p>\n";
  // Lengths and volumes measured on the cloud are in its unit, metres only with a metric scale;
  // the model's pure volume is in m^3 either way.
  const std::string length = report.metric_scale ? "m" : "unit";
  const std::string cubed = length + "&sup3;";

  h << "<p>Metric scale: <b data-scale-source=\"" << Escape(report.scale_source.source) << "\">"
    << Escape(report.scale_source.source) << "</b>";
  if (report.scale_source.relative_uncertainty)
    h << " (relative uncertainty " << Num("/scale/relative_uncertainty", *report.scale_source.relative_uncertainty)
      << ")";
  h << "; " << Escape(report.scale_source.detail.empty() ? report.scale : report.scale_source.detail)
    << ".</p>\n";
  h << "<h2>Warnings</h2>\n";
  if (report.warnings.empty()) h << "<p class=\"ok\">None: the estimates agree within a factor "
                                 << Num("/disagreement_factor", report.options.disagreement_factor) << ".</p>\n";
  for (const auto& w : report.warnings) h << "<p class=\"warn\">" << Escape(w) << "</p>\n";

  h << "<h2>Mass estimates</h2>\n" << BarChart(report) << "\n";
  if (!report.estimates.empty())
    h << "<table>\n<tr><th>estimate</th><th>low (kg)</th><th>high (kg)</th><th>mid (kg)</th><th>volume</th>"
         "<th>method</th></tr>\n";
  for (const auto& e : report.estimates) {
    const std::string key = "/estimates/" + e.name + "/";
    h << "<tr><td>" << Escape(e.title) << "</td><td class=\"n\">" << Num(key + "low_kg", e.mass_kg.low)
      << "</td><td class=\"n\">" << Num(key + "high_kg", e.mass_kg.high) << "</td><td class=\"n\">"
      << Num(key + "mid_kg", e.mass_kg.Mid()) << "</td><td class=\"n\">"
      << Num(key + "volume_m3", e.volume_m3)
      << (report.metric_scale || e.volume_is_pure ? " m&sup3;" : " (scene units)") << "</td><td>"
      << Escape(e.method)
      << (report.InUnknownUnits(e) ? " <i>(in unknown units, not kg: the cloud is taken to be in metres)</i>"
                                   : "")
      << "</td></tr>\n";
  }
  if (!report.estimates.empty()) h << "</table>\n";
  if (report.fill_factor)
    h << "<p>Fill factor (" << Escape(report.fill_factor_basis) << "): " << Num("/fill_factor", *report.fill_factor)
      << "</p>\n";
  else if (!report.fill_factor_basis.empty())
    h << "<p>Fill factor: " << Escape(report.fill_factor_basis) << "</p>\n";
  if (v.thickness) {
    const ThicknessEstimate& t = *v.thickness;
    h << "<p>Thickness baseline: cell " << Num("/estimates/thickness/cell_m", t.cell_m) << " " << length
      << ", " << Num("/estimates/thickness/points", static_cast<double>(t.points), 10) << " surface cells ("
      << Escape(t.points_from) << "), plate volume "
      << Num("/estimates/thickness/plate_volume_m3", t.plate_volume_m3) << " "
      << (report.metric_scale ? "m&sup3;" : "unit&sup2;&middot;m");
    if (t.cap_volume_m3)
      h << ", carved volume " << Num("/estimates/thickness/cap_volume_m3", *t.cap_volume_m3) << " " << cubed
        << ", cap scale " << Num("/estimates/thickness/cap_scale", t.cap_scale);
    h << ", correction factor " << Num("/estimates/thickness/correction_factor", t.correction_factor) << ".</p>\n";
  }

  const GaussianIntegral& g = v.integral;
  if (g.density_source != DensitySource::kNone) {
    h << "<h2>Densities</h2>\n<p>Volume-weighted mean density " << Num("/density/mean_low_kg_m3", g.mean_density_kg_m3.low)
      << " to " << Num("/density/mean_high_kg_m3", g.mean_density_kg_m3.high) << " kg/m&sup3;.</p>\n";
    if (v.materials) {
      const auto& st = v.surface_thickness;
      h << "<table>\n<tr><th>material</th><th>density (kg/m&sup3;)</th><th>thickness (m)</th><th>volume "
           "fraction</th>"
        << "<th>plate-weighted fraction</th><th>plates ("
        << (report.metric_scale ? "m&sup3;" : "unit&sup2;&middot;m") << ")</th><th>labelled solid (" << cubed
        << ")</th></tr>\n";
      // A cell of an optional per-material number: "-" when there is none.
      auto optional_cell = [&](const std::string& key, const std::vector<double>* values, std::size_t k) {
        h << "<td class=\"n\">";
        if (values && k < values->size())
          h << Num(key, (*values)[k]);
        else
          h << "-";
        h << "</td>";
      };
      for (std::size_t k = 0; k < v.materials->names.size(); ++k) {
        const std::string key = "/density/materials/" + std::to_string(k) + "/";
        h << "<tr><td>" << Escape(v.materials->names[k]) << "</td><td class=\"n\">"
          << Num(key + "density_kg_m3/0", v.materials->density_kg_m3[k].low) << " - "
          << Num(key + "density_kg_m3/1", v.materials->density_kg_m3[k].high) << "</td><td class=\"n\">";
        if (const std::optional<Interval> t = ThicknessOf(*v.materials, k))
          h << Num(key + "thickness_m/0", t->low) << " - " << Num(key + "thickness_m/1", t->high);
        else
          h << "-";
        h << "</td><td class=\"n\">"
          << Num(key + "volume_fraction",
                 k < g.material_volume_fraction.size() ? g.material_volume_fraction[k] : 0.0)
          << "</td>";
        optional_cell(key + "plate_fraction", st ? &st->fraction : nullptr, k);
        optional_cell(key + "plate_m3", st ? &st->plate_volume_m3 : nullptr, k);
        optional_cell(key + "solid_m3", st ? &st->solid_volume_m3 : nullptr, k);
        h << "</tr>\n";
      }
      h << "</table>\n";
    }
  }

  if (report.grasp) h << GraspHtml(*report.grasp);

  h << "<h2>Volumes</h2>\n<table>\n<tr><th>volume</th><th>" << (report.metric_scale ? "m&sup3;" : "value")
    << "</th></tr>\n";
  const json volumes = VolumesJson(v);
  for (auto it = volumes.begin(); it != volumes.end(); ++it)
    h << "<tr><td>" << Escape(it.key()) << "</td><td class=\"n\">"
      << Num("/volumes/" + it.key(), it.value().get<double>())
      << (report.metric_scale         ? ""
          : it.key() == "pure_volume" ? " m&sup3;"
                                      : " " + cubed)
      << "</td></tr>\n";
  h << "</table>\n";
  if (v.occupancy) {
    const bool capped = v.occupancy->capped;
    h << "<h3>Occupancy convergence (voxel size halving)</h3>\n<table>\n<tr><th>voxel (" << length
      << ")</th><th>occupied (" << cubed << ")</th><th>closed (" << cubed << ")</th><th>enclosed (" << cubed
      << ")</th>" << (capped ? "<th>capped (" + cubed + ")</th>" : "") << "<th>too small</th></tr>\n";
    for (std::size_t i = 0; i < v.occupancy->levels.size(); ++i) {
      const OccupancyLevel& l = v.occupancy->levels[i];
      const std::string key = "/convergence/" + std::to_string(i) + "/";
      h << "<tr><td class=\"n\">" << Num(key + "voxel_size_m", l.voxel_size) << "</td><td class=\"n\">"
        << Num(key + "occupied_m3", l.occupied_volume_m3) << "</td><td class=\"n\">" << Num(key + "closed_m3", l.closed_volume_m3)
        << "</td><td class=\"n\">" << Num(key + "enclosed_m3", l.enclosed_volume_m3) << "</td>";
      if (capped) h << "<td class=\"n\">" << Num(key + "capped_m3", l.capped_volume_m3) << "</td>";
      h << "<td class=\"n\">" << Num(key + "too_small_gaussians", static_cast<double>(l.too_small_count), 10) << "</td></tr>\n";
    }
    h << "</table>\n";
    // How the enclosed volume was closed, so a reader can judge what it holds.
    const OccupancyResult& o = *v.occupancy;
    h << "<p>Enclosed: the space the exterior flood fill cannot reach, gaps up to "
      << Num("/occupancy/closing_distance_m", o.closing_distance) << " " << length << " bridged";
    if (o.free_space)
      h << "; the exterior entered only space one of "
        << Num("/occupancy/free_space/views", double(o.free_space_views), 10)
        << " views saw empty (outside its mask, or more than "
        << Num("/occupancy/free_space/tolerance_m", o.free_space_tolerance) << " " << length
        << " in front of the rendered surface)";
    if (o.support_axis >= 0)
      h << "; the support plane " << Escape(DirectionName(o.support_axis, o.support_negative)) << " at "
        << Num("/occupancy/support_plane/offset_m", o.support_offset) << " " << length << " a wall";
    if (o.capped)
      h << "; open cavities capped with the opening facing "
        << Escape(DirectionName(o.cap_up_axis, o.cap_up_negative));
    h << ".</p>\n";
  }
  if (!report.slices.empty()) {
    h << "<h2>Occupancy slices (finest voxel size)</h2>\n<p class=\"legend\"><span style=\"background:#87cEEB\"></span>"
         "enclosed<span style=\"background:#404040\"></span>occupied<span style=\"background:#ff8c00\"></span>"
         "capped cavity<span style=\"background:#fff\"></span>outside</p>\n";
    for (const auto& s : report.slices) h << ImageTag(s) << "\n";
  }
  if (!report.material_maps.empty()) {
    h << "<h2>Material maps</h2>\n";
    for (const auto& m : report.material_maps) h << ImageTag(m) << "\n";
  }
  h << "<h2>Inputs</h2>\n<p>Scale: " << Escape(report.scale) << ".</p>\n<table>\n<tr><th>input</th><th>path</th><th>SHA-256</th></tr>\n";
  for (const auto& in : report.inputs)
    h << "<tr><td>" << Escape(in.role) << "</td><td><code>" << Escape(in.path) << "</code></td><td><code>"
      << Escape(in.sha256.empty() ? "-" : in.sha256) << "</code></td></tr>\n";
  h << "</table>\n<p>Opaque Gaussians: " << Num("/counts/opaque", static_cast<double>(g.opaque_count), 12) << " of "
    << Num("/counts/gaussians", static_cast<double>(g.total_count), 12) << ". Generated by pugs_volume "
    << Escape(VersionString()) << "; the same numbers are in report.json.</p>\n</body>\n</html>\n";
  return h.str();
}

}  // namespace pugs::volume
