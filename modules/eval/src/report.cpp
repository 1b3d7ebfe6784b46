#include "pugs/eval/report.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <sstream>

#include "pugs/core/atomic_file.h"

namespace pugs::eval {
namespace {

std::string Fixed(double v, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, v);
  return buffer;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string quoted = "\"";
  for (char c : s) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

}  // namespace

std::string PerObjectCsv(const std::vector<ObjectResult>& results) {
  std::ostringstream csv;
  csv.precision(10);
  csv << "id,low_kg,high_kg,predicted_kg,truth_kg,abs_error_kg,abs_log_error,rel_error,min_ratio\n";
  for (const auto& r : results)
    csv << CsvField(r.id) << "," << r.predicted.low << "," << r.predicted.high << "," << r.predicted.Midpoint() << ","
        << r.truth_kg << "," << r.abs_error << "," << r.log_error << "," << r.rel_error << "," << r.min_ratio << "\n";
  return csv.str();
}

std::string SummaryMarkdown(const std::vector<RunSummary>& runs) {
  // The layout of the paper's tables 1-4: one row per method, ADE (kg), ALDE, APE (lower is
  // better) and MnRE (higher is better).
  std::ostringstream md;
  md << "| method | objects | ADE (kg) ↓ | ALDE ↓ | APE ↓ | MnRE ↑ |\n|---|---|---|---|---|---|\n";
  for (const auto& run : runs)
    md << "| " << run.label << " | " << run.summary.count << " | " << Fixed(run.summary.ade, 3) << " | "
       << Fixed(run.summary.alde, 3) << " | " << Fixed(run.summary.ape, 3) << " | " << Fixed(run.summary.mnre, 3)
       << " |\n";
  return md.str();
}

std::string SummaryJson(const std::vector<RunSummary>& runs) {
  nlohmann::ordered_json doc;
  doc["format"] = "pugs.eval/1";
  doc["metrics"] = "ADE = mean |p-g| kg; ALDE = mean |ln p - ln g|; APE = mean |p-g|/g; MnRE = mean min(p/g, g/p); "
                   "p = (low + high) / 2";
  for (const auto& run : runs) {
    nlohmann::ordered_json row;
    row["label"] = run.label;
    row["predictions"] = run.source;
    row["objects"] = run.summary.count;
    row["skipped_without_truth"] = run.skipped;
    row["ADE"] = run.summary.ade;
    row["ALDE"] = run.summary.alde;
    row["APE"] = run.summary.ape;
    row["MnRE"] = run.summary.mnre;
    doc["runs"].push_back(row);
  }
  return doc.dump(2) + "\n";
}

}  // namespace pugs::eval
