/// \file fuzz_util.h
/// \brief What every pugs fuzz target shares: the input written to a per-process scratch file
/// (the parsers read paths), a multi-file input split on a marker line, and the rule that only
/// pugs::DataError is an accepted way to reject an input. Any other exception escaping a parser
/// is a finding (abort), as are crashes, hangs, leaks and sanitizer reports.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "pugs/core/error.h"

namespace pugs::fuzz {

/// \brief Separates the files of a multi-file input (COLMAP models, mask folders). The seed
/// generator writes it between files; the dictionaries hold it so the fuzzer keeps it.
inline constexpr std::string_view kFileMarker = "\n%%pugs-fuzz-next-file%%\n";

/// \brief This process's scratch folder: $PUGS_FUZZ_TMP (default /dev/shm, else the system
/// temporary folder) / pugs_fuzz_<pid>. Created once, emptied for each input by Reset().
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path base;
    if (const char* env = std::getenv("PUGS_FUZZ_TMP")) base = env;
    else if (std::filesystem::is_directory("/dev/shm")) base = "/dev/shm";
    else base = std::filesystem::temp_directory_path();
    auto d = base / ("pugs_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

/// \brief Empties the scratch folder (so files of one input never leak into the next).
inline void Reset() {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(ScratchDir(), ec))
    std::filesystem::remove_all(entry.path(), ec);
}

/// \brief Writes `bytes` to `ScratchDir()/relative` (creating folders) and returns the path.
inline std::filesystem::path WriteScratch(const std::filesystem::path& relative, std::string_view bytes) {
  const auto path = ScratchDir() / relative;
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write scratch file %s\n", path.c_str());
    std::abort();
  }
  return path;
}

/// \brief Splits an input into at most `max_parts` files on kFileMarker (the last part keeps
/// any further markers); missing parts are empty strings, so the result has max_parts entries.
inline std::vector<std::string_view> SplitFiles(const std::uint8_t* data, std::size_t size,
                                                std::size_t max_parts) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> parts;
  while (parts.size() + 1 < max_parts) {
    const auto at = rest.find(kFileMarker);
    if (at == std::string_view::npos) break;
    parts.push_back(rest.substr(0, at));
    rest.remove_prefix(at + kFileMarker.size());
  }
  parts.push_back(rest);
  parts.resize(max_parts);
  return parts;
}

/// \brief Runs `parse`; a DataError is the accepted rejection (its message must name a file:
/// it must not be empty). Any other exception aborts with its message, so libFuzzer keeps the
/// input as a crash.
template <typename Parse>
void Expect(Parse&& parse) {
  try {
    parse();
  } catch (const pugs::DataError& e) {
    if (std::string_view(e.what()).empty()) {
      std::fprintf(stderr, "fuzz: DataError with an empty message\n");
      std::abort();
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: parser let a non-DataError exception escape: %s\n", e.what());
    std::abort();
  }
}

}  // namespace pugs::fuzz
