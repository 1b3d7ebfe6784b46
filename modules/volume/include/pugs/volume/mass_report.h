/// \file mass_report.h
/// \brief The stage's report: the mass estimates side by side (the paper's, a geometric one,
/// the NeRF2Physics thickness baseline), the volumes, the convergence table, warnings and the
/// inputs with their SHA-256, as `report.json` (`pugs.report/1`, read by pugs_eval and the
/// pipeline scripts) and a self-contained `report.html` (inline CSS, an inline SVG bar chart,
/// occupancy slices and material maps as base64 PNGs; no JavaScript, no external resources).
/// Both are generated from one MassReport, and every number on the page carries a `data-key`
/// attribute with its JSON pointer into report.json, so the two can be checked against each
/// other.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "pugs/volume/grasp.h"
#include "pugs/volume/volume_report.h"

namespace pugs::volume {

inline constexpr const char* kReportFormat = "pugs.report/1";

struct ReportOptions {
  double disagreement_factor = 2.0;  ///< Warn when two estimates' midpoints differ by more.
  bool Check() const;
};

/// \brief One mass estimate as the report shows it.
struct ReportEstimate {
  std::string name;    ///< "paper", "geometric", "thickness".
  std::string title;   ///< For people.
  std::string method;  ///< In words.
  Interval mass_kg;
  double volume_m3 = 0.0;  ///< The volume the estimate rests on (paper: pure; geometric:
                           ///< enclosed; thickness: the plates' volume after the cap).
  bool volume_is_pure = false;  ///< volume_m3 is the model's pure volume (m^3 with any scale).
};

/// \brief An input file and its SHA-256 (empty for a folder).
struct ReportInput {
  std::string role, path, sha256;
};

/// \brief A picture embedded in the page.
struct ReportImage {
  std::string caption;
  std::string png;  ///< PNG file bytes.
};

/// \brief Where the scene's metric scale came from (a capture's `capture.json`, see
/// docs/capture.md): "aruco", "known_dimension", "language_model" or "none"; for other scenes
/// "scene" (a transforms.json scene, taken as metres), "user" (--metric yes) or "none".
struct ReportScaleSource {
  std::string source = "none";
  std::optional<double> relative_uncertainty;  ///< 1-sigma-like relative error of the scale, if known.
  std::string detail;                          ///< In words (marker id and views, the dimension, ...).
  std::string file;                            ///< capture.json it was read from, or "".
};

/// \brief Reads the scale section of `scene_root`/capture.json (pugs.capture/1); empty when the
/// scene has none. Throws DataError naming the file when it is there but malformed.
std::optional<ReportScaleSource> ReadCaptureScaleSource(const std::filesystem::path& scene_root);

/// \brief The report's grasp section (grasp.h): set `properties` and `options` before
/// FinishMassReport(), which applies the rule with the primary mass estimate.
struct ReportGrasp {
  GraspOptions options;
  GraspProperties properties;
  std::optional<GraspSuggestion> suggestion;  ///< Empty when the rule cannot be applied.
  std::string unavailable;                    ///< Why not, when empty.
  Interval mass_kg;                           ///< The mass range the rule used.
};

struct MassReport {
  std::string id;           ///< Scene id (pugs_eval matches it with the ground truth).
  std::string description;  ///< The model's description of the object, if any.
  VolumeReport volume;      ///< Everything measured (volume.json's content).
  std::vector<ReportEstimate> estimates;  ///< paper, geometric, thickness, as available.
  std::optional<double> fill_factor;      ///< pure volume / enclosed (capped if capping).
  std::string fill_factor_basis;          ///< Which enclosed volume the fill factor uses.
  std::string scale;                      ///< How the scene's units were judged.
  bool metric_scale = false;
  ReportScaleSource scale_source;         ///< Which scale source the scene used.
  std::optional<ReportGrasp> grasp;       ///< The grasp section, when asked for.
  ReportOptions options;
  std::vector<std::string> warnings;
  std::vector<ReportInput> inputs;
  std::vector<ReportImage> slices, material_maps;

  /// \brief The estimate named `name`, or null.
  const ReportEstimate* Find(const std::string& name) const;
  /// \brief The estimate report.json's `mass_kg` gives: the paper's, else the geometric one
  /// when the scale is metric; null when neither is in kg.
  const ReportEstimate* Primary() const;
  /// \brief True when the scene has no metric scale and `e` grows with its unknown length
  /// unit (MassDependsOnLengthUnit): its "kg" are not kilograms, so it is not compared, charted
  /// or taken as the mass.
  bool InUnknownUnits(const ReportEstimate& e) const;
};

/// \brief Fills estimates, fill factor and warnings from `report.volume` (set volume, id,
/// description, scale/metric_scale/scale_source, inputs, images and grasp properties first);
/// applies the grasp rule when `report.grasp` is set.
void FinishMassReport(MassReport& report);

/// \brief The occupancy slices of `volume` as coloured PNGs (outside white, enclosed light
/// blue, occupied dark grey, capped cavity orange), upscaled to at least `min_size` pixels;
/// the captions give positions in `length_unit` (the cloud's: "m" only with a metric scale).
std::vector<ReportImage> OccupancySliceImages(const OccupancyResult& occupancy, int min_size = 240,
                                              const std::string& length_unit = "m");

/// \brief `report.json` text.
std::string MassReportToJson(const MassReport& report);

/// \brief `report.html` text: a self-contained page.
std::string MassReportToHtml(const MassReport& report);

/// \brief SHA-256 of a file as hex (vlm's implementation); DataError if unreadable.
std::string FileSha256(const std::filesystem::path& path);

}  // namespace pugs::volume
