/// \file report.h
/// \brief Tables of an evaluation: per-object CSV, and the summary (one row per run, the
/// layout of the paper's tables 1-4) as Markdown and JSON.
#pragma once

#include <string>
#include <vector>

#include "pugs/eval/metrics.h"

namespace pugs::eval {

struct RunSummary {
  std::string label;   ///< Method or ablation name ("PUGS", "w/o geometry loss", ...).
  std::string source;  ///< Where the predictions came from.
  Summary summary;
  std::size_t skipped = 0;  ///< Predictions without ground truth (with --skip-missing).
};

std::string PerObjectCsv(const std::vector<ObjectResult>& results);
std::string SummaryMarkdown(const std::vector<RunSummary>& runs);
std::string SummaryJson(const std::vector<RunSummary>& runs);

}  // namespace pugs::eval
