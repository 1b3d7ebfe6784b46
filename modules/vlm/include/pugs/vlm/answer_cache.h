/// \file answer_cache.h
/// \brief On-disk cache of accepted model answers, one JSON file per key, so reruns never
/// call the model again. The key hashes endpoint, model, prompt version (and its text) and
/// the image sent; entries never hold the API key.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

namespace pugs::vlm {

struct CacheKeyParts {
  std::string endpoint, model, prompt_version, prompt_sha256, image_sha256;
};

/// \brief 64 hex digits identifying one (endpoint, model, prompt, image) question.
std::string CacheKey(const CacheKeyParts& parts);

/// \brief `$XDG_CACHE_HOME/pugs/vlm`, else `$HOME/.cache/pugs/vlm`, else `.pugs-cache/vlm`.
std::filesystem::path DefaultCacheDir();

struct CachedAnswer {
  CacheKeyParts parts;
  std::string raw_answer;
  double temperature = 0.0;
  int seed = 0;
};

/// \brief The entry for `key`, or nothing if absent or unreadable (a broken entry is a miss).
std::optional<CachedAnswer> LoadCachedAnswer(const std::filesystem::path& cache_dir,
                                             const std::string& key);

/// \brief Writes the entry atomically; throws DataError if the folder is not writable.
void StoreCachedAnswer(const std::filesystem::path& cache_dir, const std::string& key,
                       const CachedAnswer& answer);

/// \brief Path of the entry file for `key`.
std::filesystem::path CacheEntryPath(const std::filesystem::path& cache_dir, const std::string& key);

}  // namespace pugs::vlm
