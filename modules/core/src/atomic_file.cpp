#include "pugs/core/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <string_view>
#include <vector>

#include "pugs/core/error.h"

namespace pugs {
namespace {

// This host's name as it appears in temporary names: letters, digits, '_' and '-' only (no
// '.', so names parse from the right).
const std::string& HostTag() {
  static const std::string tag = [] {
    char host[256] = {};
    if (::gethostname(host, sizeof(host) - 1) != 0 || host[0] == '\0') return std::string("localhost");
    std::string out;
    for (const char* c = host; *c; ++c)
      out.push_back(std::isalnum(static_cast<unsigned char>(*c)) || *c == '-' ? *c : '_');
    return out;
  }();
  return tag;
}

std::filesystem::path TemporaryPathFor(const std::filesystem::path& path) {
  static std::atomic<unsigned> counter{0};
  // Same folder (rename must not cross file systems); the ".tmp" suffix keeps the
  // extension-based dispatch of writers working on "name.ext.<pid>-<host>.<n>.tmp" names. The
  // pid and host say whose it is, so a later run removes it only once its writer is gone.
  std::ostringstream name;
  name << "." << path.filename().string() << "." << ::getpid() << "-" << HostTag() << "." << counter++
       << ".tmp";
  return path.parent_path() / name.str();
}

bool AllDigits(std::string_view text) {
  return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// The writer of a temporary named `.<name>.<pid>[-<host>].<n>.tmp` (the form without a host
// is that of earlier versions: taken as this host's). False when `entry` is no temporary.
struct TemporaryOwner {
  long pid = 0;
  std::string host;
};
std::optional<TemporaryOwner> ParseTemporary(const std::string& entry) {
  if (entry.size() < 2 || entry[0] != '.' || entry.size() < 5 || entry.compare(entry.size() - 4, 4, ".tmp") != 0)
    return std::nullopt;
  const std::string_view stem(entry.data(), entry.size() - 4);
  const std::size_t counter_dot = stem.rfind('.');
  if (counter_dot == std::string_view::npos || counter_dot == 0 || !AllDigits(stem.substr(counter_dot + 1)))
    return std::nullopt;
  const std::size_t owner_dot = stem.rfind('.', counter_dot - 1);
  if (owner_dot == std::string_view::npos || owner_dot == 0) return std::nullopt;
  const std::string_view owner = stem.substr(owner_dot + 1, counter_dot - owner_dot - 1);
  const std::size_t dash = owner.find('-');
  const std::string_view pid = owner.substr(0, dash);
  if (!AllDigits(pid) || pid.size() > 9) return std::nullopt;
  TemporaryOwner result;
  result.pid = std::stol(std::string(pid));
  result.host = dash == std::string_view::npos ? HostTag() : std::string(owner.substr(dash + 1));
  return result;
}

// Gone: this host's and no such process (EPERM means it exists under another user).
bool WriterIsGone(const TemporaryOwner& owner) {
  if (owner.host != HostTag() || owner.pid <= 0 || owner.pid == ::getpid()) return false;
  return ::kill(static_cast<pid_t>(owner.pid), 0) != 0 && errno == ESRCH;
}

void SyncPath(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}


}  // namespace

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path&)>& write) {
  std::error_code ec;
  const std::filesystem::path parent =
      path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  std::filesystem::create_directories(parent, ec);
  if (ec) throw DataError(path, "cannot create output folder: " + ec.message());
  RemoveStaleTemporaries(parent, path.filename().string());
  const std::filesystem::path tmp = TemporaryPathFor(parent / path.filename());
  try {
    write(tmp);
    if (!std::filesystem::exists(tmp)) throw DataError(path, "writer produced no file");
    SyncPath(tmp);
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw DataError(path, "cannot replace output: " + ec.message());
  } catch (...) {
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

int RemoveStaleTemporaries(const std::filesystem::path& dir, const std::string& name) {
  std::error_code ec;
  int removed = 0;
  const std::string prefix = "." + name + ".";
  for (std::filesystem::directory_iterator it(dir.empty() ? "." : dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string entry = it->path().filename().string();
    if (entry.rfind(prefix, 0) != 0) continue;
    // Exactly `.<name>.<owner>.<n>.tmp`: not the temporary of a longer name sharing the prefix.
    const std::string rest = entry.substr(prefix.size());
    if (std::count(rest.begin(), rest.end(), '.') != 2) continue;
    const std::optional<TemporaryOwner> owner = ParseTemporary(entry);
    if (!owner || !WriterIsGone(*owner)) continue;
    std::error_code remove_ec;
    if (std::filesystem::remove_all(it->path(), remove_ec) > 0 && !remove_ec) ++removed;
  }
  return removed;
}

namespace {

// What of the previous folder is not this writer's to replace: regular files are carried over,
// a subfolder is refused (checked before anything is written).
std::vector<std::filesystem::path> FilesToCarryOver(const std::filesystem::path& folder,
                                                    const std::function<bool(const std::string&)>& owned) {
  std::vector<std::filesystem::path> carried;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string entry = it->path().filename().string();
    if (owned(entry) || ParseTemporary(entry)) continue;
    std::error_code type_ec;
    if (it->is_directory(type_ec))
      throw DataError(folder, "holds the folder '" + entry +
                                  "' this program does not write; give it an output folder of its own");
    carried.push_back(it->path());
  }
  if (ec) throw DataError(folder, "cannot list the output folder: " + ec.message());
  return carried;
}

}  // namespace

void CheckFolderCanBeWrittenAtomically(const std::filesystem::path& folder,
                                       const std::function<bool(const std::string&)>& owned) {
  std::error_code ec;
  if (std::filesystem::is_directory(folder, ec)) FilesToCarryOver(folder, owned);
}

void WriteFolderAtomically(const std::filesystem::path& folder_in,
                           const std::function<void(const std::filesystem::path&)>& write,
                           const std::function<bool(const std::string&)>& owned) {
  std::error_code ec;
  // A symlinked output folder: replace what it points at, keep the link.
  std::filesystem::path folder = folder_in;
  if (std::filesystem::is_symlink(std::filesystem::symlink_status(folder, ec))) {
    folder = std::filesystem::canonical(folder, ec);
    if (ec) throw DataError(folder_in, "cannot resolve the output folder: " + ec.message());
  }
  ec.clear();
  if (folder.filename().empty()) folder = folder.parent_path();  // "out/model/"
  const std::filesystem::path parent = folder.parent_path().empty() ? std::filesystem::path(".") : folder.parent_path();
  std::filesystem::create_directories(parent, ec);
  if (ec) throw DataError(folder, "cannot create output folder: " + ec.message());
  const bool had_previous = std::filesystem::exists(folder, ec);
  if (had_previous && !std::filesystem::is_directory(folder, ec))
    throw DataError(folder, "exists and is not a folder");
  const std::vector<std::filesystem::path> carried =
      had_previous ? FilesToCarryOver(folder, owned) : std::vector<std::filesystem::path>();
  RemoveStaleTemporaries(parent, folder.filename().string());
  const std::filesystem::path staging = TemporaryPathFor(parent / folder.filename());
  try {
    std::filesystem::create_directory(staging, ec);
    if (ec) throw DataError(staging, "cannot create folder: " + ec.message());
    write(staging);
    for (const std::filesystem::path& file : carried) {
      const std::filesystem::path target = staging / file.filename();
      if (std::filesystem::exists(target)) continue;  // the new output has its own
      std::filesystem::create_hard_link(file, target, ec);
      if (ec) {
        ec.clear();
        std::filesystem::copy_file(file, target, ec);
        if (ec) throw DataError(file, "cannot carry over into the new output folder: " + ec.message());
      }
    }
    SyncPath(staging);
    if (had_previous) {
      // One system call swaps the two folders; the previous one is then at `staging`.
      if (::renameat2(AT_FDCWD, staging.c_str(), AT_FDCWD, folder.c_str(), RENAME_EXCHANGE) != 0) {
        if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP)
          throw DataError(folder, std::string("cannot replace the previous output: ") + std::strerror(errno));
        // No exchange on this file system: previous aside, new in (a window of two renames).
        const std::filesystem::path aside = TemporaryPathFor(parent / folder.filename());
        std::filesystem::rename(folder, aside, ec);
        if (ec) throw DataError(folder, "cannot replace the previous output: " + ec.message());
        std::filesystem::rename(staging, folder, ec);
        if (ec) {
          std::error_code restore_ec;
          std::filesystem::rename(aside, folder, restore_ec);
          throw DataError(folder, "cannot move the new output in place: " + ec.message());
        }
        std::filesystem::rename(aside, staging, ec);
        if (ec) std::filesystem::remove_all(aside, ec);
      }
    } else {
      std::filesystem::rename(staging, folder, ec);
      if (ec) throw DataError(folder, "cannot move the new output in place: " + ec.message());
    }
    SyncPath(parent);
  } catch (...) {
    std::filesystem::remove_all(staging, ec);
    throw;
  }
  std::filesystem::remove_all(staging, ec);  // the previous folder (nothing when there was none)
}

void WriteTextAtomically(const std::filesystem::path& path, std::string_view content) {
  WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw DataError(path, std::string("cannot write: ") + std::strerror(errno));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) throw DataError(path, "write failed (disk full?)");
  });
}

std::string ReadTextFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(path, "cannot open for reading");
  std::ostringstream content;
  content << in.rdbuf();
  if (in.bad()) throw DataError(path, "read failed");
  return content.str();
}

}  // namespace pugs
