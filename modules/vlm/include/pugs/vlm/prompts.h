/// \file prompts.h
/// \brief The versioned prompts (modules/vlm/prompts/<version>.txt, embedded at build time)
/// and custom prompt files. A prompt file holds the system message, then a line
/// `---- user ----`, then the user text sent together with the image.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace pugs::vlm {

inline constexpr const char* kDefaultPromptVersion = "materials_density_v1";

struct Prompt {
  std::string version;        ///< File stem, e.g. "materials_density_v1".
  std::string system_message;
  std::string user_text;
  std::string sha256;         ///< Of the whole file text; part of the cache key.
};

/// \brief Splits a prompt file's text; throws std::runtime_error if the separator is missing.
Prompt ParsePrompt(const std::string& version, const std::string& text);

/// \brief Versions of the shipped prompts.
std::vector<std::string> ShippedPromptVersions();

/// \brief A shipped prompt by version, or a prompt file by path (version = file stem).
/// Throws OptionError for an unknown version, DataError for an unreadable or malformed file.
Prompt LoadPrompt(const std::string& version_or_path);

}  // namespace pugs::vlm
