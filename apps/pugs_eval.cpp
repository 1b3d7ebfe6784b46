// pugs_eval: score predicted mass ranges against ground truth with the reference metrics
// (ADE, ALDE, APE, MnRE), per object and per run, in the layout of the paper's tables.
#include <iostream>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/eval/metrics.h"
#include "pugs/eval/report.h"
#include "pugs/io/scene.h"

namespace {

struct EvalOptions {
  std::string truth;          ///< filtered_product_weights.json-style file or dataset root.
  bool skip_missing = false;  ///< Skip predictions without ground truth instead of failing.
  bool Check() const {
    PUGS_CHECK_OPTION(!truth.empty(), "--truth is required");
    return true;
  }
};

// "label=path" or just "path" (label = the file or folder name).
std::pair<std::string, std::filesystem::path> SplitRun(const std::string& argument) {
  const auto eq = argument.find('=');
  if (eq != std::string::npos && eq > 0) return {argument.substr(0, eq), argument.substr(eq + 1)};
  const std::filesystem::path path(argument);
  return {path.filename().empty() ? path.parent_path().filename().string() : path.stem().string(), path};
}

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_eval",
                 "Score predicted mass ranges against ground truth: ADE, ALDE (natural log), APE, MnRE on the "
                 "midpoint, exactly as the PUGS reference evaluation.",
                 "pugs_eval [LABEL=]PREDICTIONS... OUTDIR --truth GROUND_TRUTH [options]",
                 "pugs_eval PUGS=out/preds.json kNN=out/preds_knn.json out/eval --truth samples"});
  std::vector<std::string> positionals;
  EvalOptions options;
  app.cli()
      .add_option("runs", positionals,
                  "Prediction sources ({id: [low, high]} JSON or a folder of report.json), optionally LABEL=PATH; "
                  "then the output folder")
      ->required()
      ->expected(2, -1);
  app.cli().add_option("--truth", options.truth,
                       "Ground truth: filtered_product_weights.json-style {id or ASIN: kg} or a dataset root");
  app.cli().add_flag("--skip-missing", options.skip_missing, "Skip predictions that have no ground truth");
  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    const std::filesystem::path out = positionals.back();
    positionals.pop_back();
    const auto truth = pugs::eval::LoadGroundTruth(options.truth);
    std::vector<pugs::eval::RunSummary> runs;
    std::map<std::string, std::string> csv_per_run;
    for (const std::string& argument : positionals) {
      const auto [label, path] = SplitRun(argument);
      const auto predictions = pugs::eval::LoadPredictions(path);
      std::vector<pugs::eval::ObjectResult> results;
      std::size_t skipped = 0;
      for (const auto& [id, range] : predictions) {
        const auto mass = pugs::io::FindMassKg(truth, id);
        if (!mass) {
          if (!options.skip_missing)
            throw pugs::DataError(path, "no ground truth for '" + id + "' in " + options.truth + " (--skip-missing skips it)");
          ++skipped;
          continue;
        }
        try {
          results.push_back(pugs::eval::Score(id, range, *mass));
        } catch (const std::invalid_argument& e) {
          throw pugs::DataError(path, e.what());
        }
      }
      if (skipped) pugs::LogWarn(label + ": skipped " + std::to_string(skipped) + " predictions without ground truth");
      if (csv_per_run.count(label)) throw pugs::OptionError("run label '" + label + "' given twice");
      csv_per_run[label] = pugs::eval::PerObjectCsv(results);
      runs.push_back({label, path.string(), pugs::eval::Summarise(results), skipped});
    }
    // The folder as a whole: after a kill it holds the previous evaluation or this one, never
    // files of both. Files pugs_eval does not write (the workflow's predictions_*.json) stay.
    const std::string markdown = pugs::eval::SummaryMarkdown(runs);
    pugs::WriteFolderAtomically(out, [&](const std::filesystem::path& staging) {
      for (const auto& [label, csv] : csv_per_run)
        pugs::WriteTextAtomically(staging / ("per_object_" + label + ".csv"), csv);
      pugs::WriteTextAtomically(staging / "summary.md", markdown);
      pugs::WriteTextAtomically(staging / "summary.json", pugs::eval::SummaryJson(runs));
    }, [](const std::string& name) {
      const bool csv = name.rfind("per_object_", 0) == 0 && name.size() > 15 &&
                       name.compare(name.size() - 4, 4, ".csv") == 0;
      return csv || name == "summary.md" || name == "summary.json";
    });
    std::cout << markdown;
  });
}
