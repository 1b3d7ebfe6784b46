#include "pugs/vlm/answer_cache.h"

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/vlm/encoding.h"

namespace pugs::vlm {

std::string CacheKey(const CacheKeyParts& parts) {
  // A separator that cannot occur in the parts keeps ("ab","c") and ("a","bc") apart.
  const std::string joined = "pugs.vlm.cache/1\x1f" + parts.endpoint + "\x1f" + parts.model + "\x1f" +
                             parts.prompt_version + "\x1f" + parts.prompt_sha256 + "\x1f" +
                             parts.image_sha256;
  return Sha256Hex(joined);
}

std::filesystem::path DefaultCacheDir() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg)
    return std::filesystem::path(xdg) / "pugs" / "vlm";
  if (const char* home = std::getenv("HOME"); home && *home)
    return std::filesystem::path(home) / ".cache" / "pugs" / "vlm";
  return std::filesystem::path(".pugs-cache") / "vlm";
}

std::filesystem::path CacheEntryPath(const std::filesystem::path& cache_dir, const std::string& key) {
  return cache_dir / (key + ".json");
}

std::optional<CachedAnswer> LoadCachedAnswer(const std::filesystem::path& cache_dir,
                                             const std::string& key) {
  std::ifstream in(CacheEntryPath(cache_dir, key), std::ios::binary);
  if (!in) return std::nullopt;
  std::stringstream text;
  text << in.rdbuf();
  const nlohmann::json entry = nlohmann::json::parse(text.str(), nullptr, false);
  if (entry.is_discarded() || !entry.is_object() || !entry.contains("raw_answer") ||
      !entry["raw_answer"].is_string())
    return std::nullopt;
  CachedAnswer answer;
  answer.parts.endpoint = entry.value("endpoint", "");
  answer.parts.model = entry.value("model", "");
  answer.parts.prompt_version = entry.value("prompt_version", "");
  answer.parts.prompt_sha256 = entry.value("prompt_sha256", "");
  answer.parts.image_sha256 = entry.value("image_sha256", "");
  answer.raw_answer = entry["raw_answer"].get<std::string>();
  answer.temperature = entry.value("temperature", 0.0);
  answer.seed = entry.value("seed", 0);
  return answer;
}

void StoreCachedAnswer(const std::filesystem::path& cache_dir, const std::string& key,
                       const CachedAnswer& answer) {
  nlohmann::ordered_json entry;
  entry["format"] = "pugs.vlm_cache/1";
  entry["endpoint"] = answer.parts.endpoint;
  entry["model"] = answer.parts.model;
  entry["prompt_version"] = answer.parts.prompt_version;
  entry["prompt_sha256"] = answer.parts.prompt_sha256;
  entry["image_sha256"] = answer.parts.image_sha256;
  entry["temperature"] = answer.temperature;
  entry["seed"] = answer.seed;
  entry["raw_answer"] = answer.raw_answer;
  WriteTextAtomically(CacheEntryPath(cache_dir, key),
                      entry.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n");
}

}  // namespace pugs::vlm
