/// \file metrics.h
/// \brief Mass-estimation metrics exactly as the PUGS / NeRF2Physics evaluation computes them
/// (reference-pipeline.md section 4): the prediction is the midpoint of [low, high]; ADE is the
/// mean absolute error (kg), ALDE the mean absolute difference of natural logs, APE the mean
/// absolute error relative to the truth, MnRE the mean of min(p/g, g/p) (1 = perfect).
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace pugs::eval {

/// \brief A predicted mass range in kg.
struct MassRange {
  double low = 0.0;
  double high = 0.0;
  double Midpoint() const { return 0.5 * (low + high); }
};

/// \brief One object's prediction against its ground truth.
struct ObjectResult {
  std::string id;
  MassRange predicted;
  double truth_kg = 0.0;
  double abs_error = 0.0;     ///< |p - g|
  double log_error = 0.0;     ///< |ln p - ln g|
  double rel_error = 0.0;     ///< |p - g| / g
  double min_ratio = 0.0;     ///< min(p/g, g/p)
};

struct Summary {
  std::size_t count = 0;
  double ade = 0.0, alde = 0.0, ape = 0.0, mnre = 0.0;
};

/// \brief Scores one object; throws std::invalid_argument for a non-positive prediction or
/// truth (the logarithm of ALDE is undefined there).
ObjectResult Score(const std::string& id, const MassRange& predicted, double truth_kg);

/// \brief Means over objects (empty input gives count 0 and zeros).
Summary Summarise(const std::vector<ObjectResult>& results);

/// \brief Predictions from a JSON file ({id: [low, high]} or {id: kg}) or from a folder
/// searched recursively for `report.json` files (each with "id" and "mass_kg" as [low, high]
/// or {"low", "high"}). Throws DataError naming the file.
std::map<std::string, MassRange> LoadPredictions(const std::filesystem::path& path);

/// \brief Ground truth from `filtered_product_weights.json`-style JSON ({id or ASIN: kg}) or a
/// dataset root (ABO-500 layout: its filtered_product_weights.json). Throws DataError.
std::map<std::string, double> LoadGroundTruth(const std::filesystem::path& path);
/// (Look a scene up with io::FindMassKg: whole id first, then the ABO-500 ASIN prefix.)

}  // namespace pugs::eval
