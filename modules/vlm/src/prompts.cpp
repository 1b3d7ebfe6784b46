#include "pugs/vlm/prompts.h"

#include <stdexcept>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/vlm/encoding.h"
#include "pugs_vlm_embedded_data.h"

namespace pugs::vlm {
namespace {
constexpr const char* kUserSeparator = "\n---- user ----\n";

std::string TrimNewlines(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == ' '))
    text.pop_back();
  while (!text.empty() && (text.front() == '\n' || text.front() == '\r')) text.erase(text.begin());
  return text;
}
}  // namespace

Prompt ParsePrompt(const std::string& version, const std::string& text) {
  const std::size_t separator = text.find(kUserSeparator);
  if (separator == std::string::npos)
    throw std::runtime_error("no '---- user ----' line between the system message and the user text");
  Prompt prompt;
  prompt.version = version;
  prompt.system_message = TrimNewlines(text.substr(0, separator));
  prompt.user_text = TrimNewlines(text.substr(separator + std::string(kUserSeparator).size()));
  prompt.sha256 = Sha256Hex(text);
  if (prompt.system_message.empty()) throw std::runtime_error("empty system message");
  return prompt;
}

std::vector<std::string> ShippedPromptVersions() {
  std::vector<std::string> versions;
  for (const auto& [version, text] : embedded::kPrompts) versions.emplace_back(version);
  return versions;
}

Prompt LoadPrompt(const std::string& version_or_path) {
  for (const auto& [version, text] : embedded::kPrompts) {
    if (version == version_or_path) return ParsePrompt(std::string(version), std::string(text));
  }
  const std::filesystem::path path(version_or_path);
  if (version_or_path.find('/') == std::string::npos && !std::filesystem::exists(path)) {
    std::string known;
    for (const std::string& v : ShippedPromptVersions()) known += (known.empty() ? "" : ", ") + v;
    throw OptionError("unknown prompt '" + version_or_path + "' (shipped: " + known +
                      "; or give a prompt file path)");
  }
  const std::string text = ReadTextFile(path);
  try {
    return ParsePrompt(path.stem().string(), text);
  } catch (const std::runtime_error& e) {
    throw DataError(path, e.what());
  }
}

}  // namespace pugs::vlm
