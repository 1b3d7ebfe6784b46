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

/// \brief Writes a multi-file output folder as a whole. `write(staging)` fills a new sibling
/// folder (`.<name>.<pid>-<host>.<n>.tmp`), which then replaces `folder` in one
/// `renameat2(RENAME_EXCHANGE)` (or one rename when `folder` does not exist yet), so a reader or
/// a kill sees either the previous folder or the new one, never files of both. Regular files
/// of the previous folder that `owned(name)` does not claim (files another tool put there) are
/// carried over into the new folder as hard links (copies where the file system has none);
/// a subfolder `owned` does not claim is refused with a DataError before anything is written
/// (the folder is not this writer's alone). The previous folder is removed after the swap.
/// Where the file system cannot exchange (EINVAL), the previous folder is first renamed
/// aside: a kill in the microseconds between the two renames leaves `folder` absent.
/// If `write` throws, the staging folder is removed and `folder` is untouched.
void WriteFolderAtomically(const std::filesystem::path& folder,
                           const std::function<void(const std::filesystem::path& staging)>& write,
                           const std::function<bool(const std::string& name)>& owned);

/// \brief Throws the DataError `WriteFolderAtomically(folder, ..., owned)` would throw for a
/// subfolder of `folder` that `owned` does not claim; nothing when `folder` does not exist. For
/// writers that work for minutes before they write: refuse at the start, not at the end.
void CheckFolderCanBeWrittenAtomically(const std::filesystem::path& folder,
                                       const std::function<bool(const std::string& name)>& owned);

/// \brief Removes the temporaries (files or folders) of `WriteFileAtomically` /
/// `WriteFolderAtomically` for output `name` in `dir` whose writer is gone: written on this
/// host by a process that no longer exists (a SIGKILLed run). A live writer's temporaries,
/// and those of other hosts sharing the folder, are kept. Both writers call it before they
/// write; returns the number removed.
int RemoveStaleTemporaries(const std::filesystem::path& dir, const std::string& name);

/// \brief Writes `content` to `path` atomically.
void WriteTextAtomically(const std::filesystem::path& path, std::string_view content);

/// \brief Reads a whole file; throws DataError naming the file if it cannot be read.
std::string ReadTextFile(const std::filesystem::path& path);

}  // namespace pugs
