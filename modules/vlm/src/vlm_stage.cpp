#include "pugs/vlm/vlm_stage.h"

#include <algorithm>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/vlm/answer_cache.h"
#include "pugs/vlm/material_table.h"
#include "pugs/vlm/prompts.h"

namespace pugs::vlm {
namespace fs = std::filesystem;
namespace {

std::string FormatNumber(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

void AddWarnings(Provenance* provenance, const std::vector<std::string>& warnings) {
  provenance->warnings.insert(provenance->warnings.end(), warnings.begin(), warnings.end());
}

// Table check and --pure-volume; shared by every source.
void Finish(MaterialsDocument* document, const VlmOptions& options) {
  if (options.pure_volume_m3) {
    if (document->answer.pure_volume_m3 && *document->answer.pure_volume_m3 != *options.pure_volume_m3) {
      document->provenance.warnings.push_back("pure volume " + FormatNumber(*options.pure_volume_m3) +
                                              " m^3 from --pure-volume replaces the answer's " +
                                              FormatNumber(*document->answer.pure_volume_m3) + " m^3");
    }
    document->answer.pure_volume_m3 = options.pure_volume_m3;
  }
  if (document->provenance.source != "table")
    AddWarnings(&document->provenance, MaterialTable::Builtin().PlausibilityWarnings(document->answer));
  if (!document->answer.pure_volume_m3) {
    const std::string warning = "no pure volume: the mass cannot be scaled without one (give --pure-volume)";
    if (std::find(document->provenance.warnings.begin(), document->provenance.warnings.end(), warning) ==
        document->provenance.warnings.end())
      document->provenance.warnings.push_back(warning);
  }
  for (const std::string& warning : document->provenance.warnings) LogWarn(warning);
}

MaterialsDocument FromTable(const VlmOptions& options) {
  MaterialsDocument document;
  document.provenance.source = "table";
  const MaterialTable& table = MaterialTable::Builtin();
  std::vector<std::string> names;
  for (const std::string& wanted : options.from_table) {
    const TableMaterial* entry = table.Find(wanted);
    if (!entry) throw OptionError("--from-table: '" + wanted + "' is not in the material table (see --list-materials)");
    if (std::find(names.begin(), names.end(), entry->name) != names.end()) continue;
    names.push_back(entry->name);
    document.answer.materials.push_back(MaterialTable::ToMaterial(*entry));
    std::string sources;
    for (const std::string& key : entry->sources) sources += (sources.empty() ? "" : "; ") + table.Source(key);
    LogVerbose(entry->name + ": " + sources);
  }
  std::string joined;
  for (const std::string& name : names) joined += (joined.empty() ? "" : ", ") + name;
  document.answer.description = "built from the material table: " + joined;
  return document;
}

MaterialsDocument FromResponseFile(const VlmOptions& options) {
  const std::string text = ReadTextFile(options.response_file);
  ParseOptions parse = options.parse;
  parse.require_pure_volume = false;
  ParseResult parsed = ParseMaterialsAnswer(text, parse);
  if (!parsed.ok) throw DataError(options.response_file, "answer rejected: " + parsed.reason);
  MaterialsDocument document;
  document.answer = std::move(parsed.answer);
  Provenance& provenance = document.provenance;
  provenance.source = "response-file";
  provenance.response_file = options.response_file.string();
  provenance.response_provenance = parsed.embedded_provenance;
  provenance.raw_answer = RedactSecret(text, options.client.api_key);
  AddWarnings(&provenance, parsed.warnings);
  return document;
}

MaterialsDocument FromModel(const fs::path& input, const VlmOptions& options) {
  const Prompt prompt = LoadPrompt(options.prompt);
  TicToc timer;
  LogHighlight("Choosing the view of " + input.string() + " ");
  const PreparedView view = PrepareView(input, options.view);
  timer.LogDone(1, "view: " + view.name + ", " + std::to_string(view.width) + "x" + std::to_string(view.height));
  if (!options.save_image.empty()) {
    WriteTextAtomically(options.save_image, view.png);
  }
  const std::string endpoint = EndpointForRecord(options.client.endpoint);
  const CacheKeyParts key_parts{endpoint, options.client.model, prompt.version, prompt.sha256, view.png_sha256};
  const std::string key = CacheKey(key_parts);
  const fs::path cache_dir = options.cache_dir.empty() ? DefaultCacheDir() : options.cache_dir;

  MaterialsDocument document;
  Provenance& provenance = document.provenance;
  provenance.source = "model";
  provenance.endpoint = endpoint;
  provenance.model = options.client.model;
  provenance.prompt_version = prompt.version;
  provenance.image = view.path.string();
  provenance.image_sha256 = view.png_sha256;
  provenance.view = view.name;
  provenance.view_selection = view.selection;
  provenance.temperature = options.client.temperature;

  ParseOptions parse = options.parse;
  parse.require_pure_volume = !options.pure_volume_m3.has_value();

  if (options.use_cache) {
    if (std::optional<CachedAnswer> cached = LoadCachedAnswer(cache_dir, key)) {
      ParseResult parsed = ParseMaterialsAnswer(cached->raw_answer, parse);
      if (parsed.ok) {
        LogInfo("Using the cached answer " + CacheEntryPath(cache_dir, key).string());
        document.answer = std::move(parsed.answer);
        provenance.seed = cached->seed;
        provenance.temperature = cached->temperature;
        provenance.raw_answer = RedactSecret(cached->raw_answer, options.client.api_key);
        provenance.from_cache = true;
        AddWarnings(&provenance, parsed.warnings);
        return document;
      }
      LogWarn(CacheEntryPath(cache_dir, key).string() + ": cached answer no longer accepted (" + parsed.reason +
              "); ignored");
    }
  }
  if (options.offline) {
    throw DataError(cache_dir, "--offline: no cached answer for " + view.name + " from model '" +
                                   options.client.model + "' at " + endpoint + " with prompt " + prompt.version +
                                   "; run once online or pass --response FILE");
  }

  std::string last_reason;
  for (int attempt = 0; attempt < options.answer_attempts; ++attempt) {
    ChatRequest request{prompt.system_message, prompt.user_text, view.png, options.client.seed + attempt};
    LogHighlight("Asking " + options.client.model + " at " + endpoint + " (seed " + std::to_string(request.seed) + ") ");
    timer.Tic();
    const ChatResult result = CompleteChat(options.client, request);
    if (!result.ok()) throw DataError(endpoint + ": " + result.error);
    timer.LogDone(result.content.size(), "characters answered");
    const std::string answer = RedactSecret(result.content, options.client.api_key);
    LogVerbose("answer: " + answer);
    ParseResult parsed = ParseMaterialsAnswer(answer, parse);
    if (result.finish_reason == "length")
      parsed.warnings.push_back("the answer was cut off at max_tokens (" + std::to_string(options.client.max_tokens) + ")");
    if (!parsed.ok) {
      last_reason = parsed.reason;
      if (attempt + 1 < options.answer_attempts)
        LogWarn("answer rejected (" + parsed.reason + "); asking again with seed " + std::to_string(request.seed + 1));
      continue;
    }
    if (options.use_cache) {
      try {  // an unwritable cache costs a rerun, not this answer
        StoreCachedAnswer(cache_dir, key, CachedAnswer{key_parts, answer, options.client.temperature, request.seed});
      } catch (const DataError& e) {
        LogWarn(std::string("answer not cached: ") + e.what());
      }
    }
    document.answer = std::move(parsed.answer);
    provenance.seed = request.seed;
    provenance.raw_answer = answer;
    AddWarnings(&provenance, parsed.warnings);
    return document;
  }
  throw DataError(endpoint + ": model answer rejected after " + std::to_string(options.answer_attempts) +
                  " attempt(s): " + last_reason);
}

}  // namespace

bool VlmOptions::Check() const {
  PUGS_CHECK_OPTION(response_file.empty() || from_table.empty(), "--response and --from-table exclude each other");
  PUGS_CHECK_OPTION(!(offline && !use_cache && UsesModel()), "--offline reads the cache; it cannot be used with --no-cache");
  PUGS_CHECK_OPTION_GE(answer_attempts, 1);
  PUGS_CHECK_OPTION_LE(answer_attempts, 10);
  if (pure_volume_m3) {
    PUGS_CHECK_OPTION_GE(*pure_volume_m3, parse.bounds.pure_volume_m3.low);
    PUGS_CHECK_OPTION_LE(*pure_volume_m3, parse.bounds.pure_volume_m3.high);
  }
  if (!view.Check()) return false;
  if (UsesModel() && !client.Check()) return false;
  return true;
}

MaterialsDocument RunVlmStage(const fs::path& input, const VlmOptions& options) {
  CheckOptions(options);
  MaterialsDocument document;
  if (!options.from_table.empty()) document = FromTable(options);
  else if (!options.response_file.empty()) document = FromResponseFile(options);
  else document = FromModel(input, options);
  Finish(&document, options);
  return document;
}

void WriteMaterialsDocument(const fs::path& path, const MaterialsDocument& document) {
  WriteTextAtomically(path, MaterialsDocumentToJson(document));
}

}  // namespace pugs::vlm
