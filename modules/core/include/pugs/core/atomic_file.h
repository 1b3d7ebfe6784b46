/// \file atomic_file.h
/// \brief Atomic outputs: every file pugs writes is written to a temporary file in the same
/// folder and renamed over the target only when complete, so an interrupted run leaves either
/// the previous output or none, never a truncated file.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace pugs {

/// \brief Calls `write(tmp_path)`, then fsyncs and renames `tmp_path` to `path`.
/// If `write` throws, the temporary file is removed and the exception propagates.
/// Creates the parent folder if needed. Throws DataError if the folder is not writable.
void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& tmp_path)>& write);

/// \brief Writes `content` to `path` atomically.
void WriteTextAtomically(const std::filesystem::path& path, std::string_view content);

/// \brief Reads a whole file; throws DataError naming the file if it cannot be read.
std::string ReadTextFile(const std::filesystem::path& path);

}  // namespace pugs
