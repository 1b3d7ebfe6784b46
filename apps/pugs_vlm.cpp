// pugs_vlm: candidate materials (density and optional Young's modulus, Shore hardness,
// friction ranges) and the pure volume of the object in a scene, from any OpenAI-compatible
// vision-language endpoint, a stored answer, or the shipped material table.
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "pugs/core/app.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/vlm/answer_cache.h"
#include "pugs/vlm/chat_client.h"
#include "pugs/vlm/material_table.h"
#include "pugs/vlm/prompts.h"
#include "pugs/vlm/vlm_stage.h"

namespace {

std::string EnvOr(const char* name, const std::string& fallback) {
  const char* value = std::getenv(name);
  return value && *value ? std::string(value) : fallback;
}

std::string RangeText(const pugs::vlm::Range& range) {
  std::ostringstream out;
  out << range.low << "-" << range.high;
  return out.str();
}

bool IsOpenAiEndpoint(const std::string& url) {
  const std::string prefix = "https://api.openai.com";
  return url.rfind(prefix, 0) == 0 && (url.size() == prefix.size() || url[prefix.size()] == '/');
}

void PrintMaterialTable() {
  const pugs::vlm::MaterialTable& table = pugs::vlm::MaterialTable::Builtin();
  std::cout << "name | density kg/m^3 | Young's modulus GPa | Shore (A, D+100) | friction | sources\n";
  for (const auto& entry : table.materials()) {
    std::cout << entry.name << " | " << RangeText(entry.density_kg_m3) << " | "
              << (entry.youngs_modulus_gpa ? RangeText(*entry.youngs_modulus_gpa) : "-") << " | "
              << (entry.hardness_shore ? RangeText(*entry.hardness_shore) : "-") << " | "
              << (entry.friction ? RangeText(*entry.friction) : "-") << " | ";
    for (std::size_t i = 0; i < entry.sources.size(); ++i)
      std::cout << (i ? "; " : "") << table.Source(entry.sources[i]);
    std::cout << "\n";
  }
}

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_vlm",
                 "Propose the object's materials (density, optionally Young's modulus, hardness, friction) and "
                 "pure volume with a vision-language model, a stored answer or the material table.",
                 "pugs_vlm INPUT OUTPUT_materials.json [options]   (INPUT: scene folder or image)",
                 "PUGS_VLM_URL=http://localhost:11434/v1 PUGS_VLM_MODEL=qwen2.5vl:7b "
                 "pugs_vlm samples/scenes/pugs_mug_0001 materials.json"});
  pugs::vlm::VlmOptions options;
  std::string input, output, url, model, api_key, cache_dir, response_file, from_table, save_image;
  double pure_volume = 0.0;
  bool no_cache = false, list_materials = false, list_prompts = false;
  CLI::App& cli = app.cli();
  cli.add_option("input", input, "Scene folder (images/*.png or transforms.json) or one image");
  cli.add_option("output", output, "materials.json to write");
  cli.add_option("--url", url, "OpenAI-compatible base URL (default: $PUGS_VLM_URL, else " +
                                   options.client.endpoint + ")");
  cli.add_option("--model", model, "Model name (default: $PUGS_VLM_MODEL, else " + options.client.model + ")");
  cli.add_option("--api-key", api_key,
                 "API key (prefer $PUGS_VLM_API_KEY or $OPENAI_API_KEY: the command line is visible to "
                 "other users); never printed or written");
  cli.add_option("--prompt", options.prompt, "Shipped prompt version (see --list-prompts) or a prompt file");
  cli.add_option("--view", options.view.view, "Image to send, by file name (default: chosen by mask area)");
  cli.add_option("--view-percentile", options.view.percentile, "Mask-area percentile of the chosen view (0-1)");
  cli.add_option("--max-image-side", options.view.max_image_side, "Downscale the image sent to this longest side (0 = never)");
  cli.add_option("--cache", cache_dir, "Answer cache folder (default: $XDG_CACHE_HOME/pugs/vlm or ~/.cache/pugs/vlm)");
  cli.add_flag("--no-cache", no_cache, "Neither read nor write the answer cache");
  cli.add_flag("--offline", options.offline, "Never contact the model: use the cache, fail if nothing is cached");
  cli.add_option("--response", response_file, "Use a stored answer (raw model text or a reference answer JSON)");
  cli.add_option("--from-table", from_table, "Build from these table materials, comma-separated (no model)");
  cli.add_option("--pure-volume", pure_volume, "Pure volume in m^3; replaces the answer's (needed with --from-table)")
      ->default_str("");
  cli.add_option("--temperature", options.client.temperature, "Sampling temperature");
  cli.add_option("--seed", options.client.seed, "Sampling seed (the n-th re-ask uses seed + n)");
  cli.add_option("--max-tokens", options.client.max_tokens, "Answer length limit in tokens (0 = not sent)");
  cli.add_flag("--json-mode", options.client.json_mode, "Ask the server for a JSON object response_format");
  cli.add_option("--connect-timeout", options.client.connect_timeout_s, "Connect timeout per request, s");
  cli.add_option("--timeout", options.client.request_timeout_s, "Total timeout per request, s");
  cli.add_option("--attempts", options.client.max_attempts, "Requests in all on timeouts, 429 and 5xx");
  cli.add_option("--backoff", options.client.initial_backoff_s, "First retry wait, s (doubles, up to 30 s)");
  cli.add_option("--max-retry-after", options.client.max_retry_after_s, "Longest Retry-After wait honoured, s");
  cli.add_option("--answer-attempts", options.answer_attempts, "Questions asked until an answer parses");
  cli.add_option("--save-image", save_image, "Also write the image sent to the model (PNG)");
  cli.add_flag("--list-materials", list_materials, "Print the material table and exit");
  cli.add_flag("--list-prompts", list_prompts, "Print the shipped prompt versions and exit");

  return app.Run(argc, argv, [&] {
    if (list_materials) return PrintMaterialTable();
    if (list_prompts) {
      for (const std::string& version : pugs::vlm::ShippedPromptVersions()) std::cout << version << "\n";
      return;
    }
    if (input.empty() || output.empty())
      throw pugs::OptionError("input and output are required: pugs_vlm INPUT OUTPUT_materials.json (see --help)");
    options.client.endpoint = !url.empty() ? url : EnvOr("PUGS_VLM_URL", options.client.endpoint);
    options.client.model = !model.empty() ? model : EnvOr("PUGS_VLM_MODEL", options.client.model);
    options.client.api_key = !api_key.empty() ? api_key : EnvOr("PUGS_VLM_API_KEY", "");
    if (options.client.api_key.empty() && !EnvOr("OPENAI_API_KEY", "").empty()) {
      // An OpenAI key goes only to OpenAI: a local or third-party server must not receive it
      // just because it is in the environment.
      if (IsOpenAiEndpoint(options.client.endpoint)) {
        options.client.api_key = EnvOr("OPENAI_API_KEY", "");
      } else {
        pugs::LogWarn("OPENAI_API_KEY is sent only to api.openai.com, not to " +
                      pugs::vlm::EndpointForRecord(options.client.endpoint) +
                      "; set PUGS_VLM_API_KEY if this server needs a key");
      }
    }
    options.cache_dir = cache_dir;
    options.use_cache = !no_cache;
    options.response_file = response_file;
    options.save_image = save_image;
    if (cli.count("--pure-volume")) options.pure_volume_m3 = pure_volume;
    std::stringstream names(from_table);
    for (std::string name; std::getline(names, name, ',');) {
      name.erase(0, name.find_first_not_of(" \t"));
      name.erase(name.find_last_not_of(" \t") + 1);
      if (!name.empty()) options.from_table.push_back(name);
    }
    if (!from_table.empty() && options.from_table.empty()) throw pugs::OptionError("--from-table lists no material");
    pugs::CheckOptions(options);

    const pugs::vlm::MaterialsDocument document = pugs::vlm::RunVlmStage(input, options);
    pugs::TicToc timer;
    pugs::LogHighlight("Writing " + output + " ");
    pugs::vlm::WriteMaterialsDocument(output, document);
    timer.LogDone(document.answer.materials.size(), "materials");
    for (const auto& material : document.answer.materials)
      pugs::LogInfo("  " + material.name + ": " + RangeText(material.density_kg_m3) + " kg/m^3");
    std::ostringstream volume;
    if (document.answer.pure_volume_m3) volume << *document.answer.pure_volume_m3 << " m^3";
    else volume << "unknown";
    pugs::LogInfo("  pure volume: " + volume.str() + " (source: " + document.provenance.source + ")");
  });
}
