#include "pugs/core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "pugs/core/error.h"

namespace pugs {
namespace {

std::filesystem::path TemporaryPathFor(const std::filesystem::path& path) {
  static std::atomic<unsigned> counter{0};
  // Same folder (rename must not cross file systems); the ".tmp" suffix keeps the
  // extension-based dispatch of writers working on "name.ext.<pid>.<n>.tmp" names.
  std::ostringstream name;
  name << "." << path.filename().string() << "." << ::getpid() << "." << counter++ << ".tmp";
  return path.parent_path() / name.str();
}

void SyncFile(const std::filesystem::path& path) {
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
  const std::filesystem::path tmp = TemporaryPathFor(parent / path.filename());
  try {
    write(tmp);
    if (!std::filesystem::exists(tmp)) throw DataError(path, "writer produced no file");
    SyncFile(tmp);
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw DataError(path, "cannot replace output: " + ec.message());
  } catch (...) {
    std::filesystem::remove(tmp, ec);
    throw;
  }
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
