#include "pugs/eval/metrics.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/io/scene.h"

namespace pugs::eval {
namespace {

using nlohmann::json;

json ParseJsonFile(const std::filesystem::path& path) {
  try {
    return json::parse(ReadTextFile(path));
  } catch (const json::exception& e) {
    throw DataError(path, std::string("invalid JSON: ") + e.what());
  }
}

MassRange RangeFrom(const json& value, const std::filesystem::path& path, const std::string& id) {
  MassRange range;
  if (value.is_number()) {
    range.low = range.high = value.get<double>();
  } else if (value.is_array() && value.size() == 2 && value[0].is_number() && value[1].is_number()) {
    range.low = value[0].get<double>();
    range.high = value[1].get<double>();
  } else if (value.is_object() && value.contains("low") && value.contains("high") && value["low"].is_number() &&
             value["high"].is_number()) {
    range.low = value["low"].get<double>();
    range.high = value["high"].get<double>();
  } else {
    throw DataError(path, "prediction for '" + id + "' must be a number, [low, high] or {\"low\", \"high\"}");
  }
  if (!std::isfinite(range.low) || !std::isfinite(range.high) || range.low > range.high)
    throw DataError(path, "prediction for '" + id + "' is not a finite range with low <= high");
  return range;
}

}  // namespace

ObjectResult Score(const std::string& id, const MassRange& predicted, double truth_kg) {
  const double p = predicted.Midpoint();
  if (!(p > 0.0)) throw std::invalid_argument("prediction for '" + id + "' must be positive");
  if (!(truth_kg > 0.0)) throw std::invalid_argument("ground truth for '" + id + "' must be positive");
  ObjectResult r;
  r.id = id;
  r.predicted = predicted;
  r.truth_kg = truth_kg;
  r.abs_error = std::abs(p - truth_kg);
  r.log_error = std::abs(std::log(p) - std::log(truth_kg));
  r.rel_error = r.abs_error / truth_kg;
  r.min_ratio = std::min(p / truth_kg, truth_kg / p);
  return r;
}

Summary Summarise(const std::vector<ObjectResult>& results) {
  Summary s;
  s.count = results.size();
  if (results.empty()) return s;
  for (const auto& r : results) {
    s.ade += r.abs_error;
    s.alde += r.log_error;
    s.ape += r.rel_error;
    s.mnre += r.min_ratio;
  }
  const double n = static_cast<double>(results.size());
  s.ade /= n;
  s.alde /= n;
  s.ape /= n;
  s.mnre /= n;
  return s;
}

std::map<std::string, MassRange> LoadPredictions(const std::filesystem::path& path) {
  std::map<std::string, MassRange> predictions;
  if (std::filesystem::is_directory(path)) {
    std::vector<std::filesystem::path> reports;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(path))
      if (entry.is_regular_file() && entry.path().filename() == "report.json") reports.push_back(entry.path());
    std::sort(reports.begin(), reports.end());
    if (reports.empty()) throw DataError(path, "no report.json found in this folder");
    for (const auto& report : reports) {
      const json doc = ParseJsonFile(report);
      if (!doc.is_object() || !doc.contains("id") || !doc["id"].is_string() || !doc.contains("mass_kg"))
        throw DataError(report, "needs a string \"id\" and a \"mass_kg\" range");
      const std::string id = doc["id"];
      if (doc["mass_kg"].is_null())
        throw DataError(report,
                        "no mass in kg for '" + id +
                            "' (mass_kg is null: no densities, or no pure volume and no metric scale; "
                            "see its warnings)");
      if (predictions.count(id)) throw DataError(report, "second prediction for '" + id + "'");
      predictions[id] = RangeFrom(doc["mass_kg"], report, id);
    }
    return predictions;
  }
  if (!std::filesystem::exists(path)) throw DataError(path, "no such file or folder");
  const json doc = ParseJsonFile(path);
  if (!doc.is_object()) throw DataError(path, "predictions must be a JSON object {id: [low, high]}");
  for (const auto& [id, value] : doc.items()) predictions[id] = RangeFrom(value, path, id);
  if (predictions.empty()) throw DataError(path, "holds no predictions");
  return predictions;
}

std::map<std::string, double> LoadGroundTruth(const std::filesystem::path& path) {
  if (std::filesystem::is_directory(path)) {
    const io::Dataset dataset = io::LoadDataset(path);
    if (dataset.weights_kg.empty())
      throw DataError(path / "filtered_product_weights.json", "missing or empty: no ground-truth masses");
    return dataset.weights_kg;
  }
  if (!std::filesystem::exists(path)) throw DataError(path, "no such file or folder");
  const json doc = ParseJsonFile(path);
  if (!doc.is_object()) throw DataError(path, "ground truth must be a JSON object {id: kg}");
  std::map<std::string, double> truth;
  for (const auto& [id, value] : doc.items()) {
    if (!value.is_number() || !(value.get<double>() > 0))
      throw DataError(path, "ground truth for '" + id + "' must be a positive number");
    truth[id] = value.get<double>();
  }
  return truth;
}

}  // namespace pugs::eval
