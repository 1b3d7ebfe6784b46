// Stale temporaries of killed writers and whole-folder outputs (atomic_file.h; issue 12).
// Killed writers are real: a forked child that SIGKILLs itself inside the write callback.
#include "pugs/core/atomic_file.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "pugs/core/error.h"

namespace pugs {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  explicit TempDir(const std::string& tag)
      : path_(fs::temp_directory_path() / ("pugs_atomic_" + tag + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

std::set<std::string> Entries(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

std::string Read(const fs::path& path) { return ReadTextFile(path); }

// Runs `body` in a child that is SIGKILLed at its end; returns the child's pid (now gone).
template <typename Body>
pid_t RunAndKill(Body body) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    body();
    ::kill(::getpid(), SIGKILL);
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status));
  return pid;
}

// Killed inside the write: the temporary of `path` stays behind (its name carries the pid).
fs::path KilledWriteLeavesTemporary(const fs::path& path) {
  RunAndKill([&] {
    WriteFileAtomically(path, [](const fs::path& tmp) {
      std::ofstream(tmp) << "half";
      ::kill(::getpid(), SIGKILL);
    });
  });
  for (const auto& e : fs::directory_iterator(path.parent_path()))
    if (e.path().filename().string().rfind("." + path.filename().string() + ".", 0) == 0) return e.path();
  ADD_FAILURE() << "no temporary of " << path;
  return {};
}

TEST(AtomicFileStaleTemporaries, KilledWritersTemporaryIsRemovedByTheNextWrite) {
  TempDir dir("stale");
  const fs::path stale = KilledWriteLeavesTemporary(dir / "out.txt");
  ASSERT_TRUE(fs::exists(stale));
  EXPECT_FALSE(fs::exists(dir / "out.txt"));
  // The same temporary in the format without a host (earlier versions): also this host's.
  const std::string name = stale.filename().string();
  const std::string legacy = name.substr(0, name.find('-')) + name.substr(name.rfind('.', name.size() - 5));
  std::ofstream(dir / legacy) << "old format";
  // Another host's (a shared folder on a cluster) and another output's are not ours to remove.
  const std::string other_host = name.substr(0, name.find('-') + 1) + "otherhost" +
                                 name.substr(name.rfind('.', name.size() - 5));
  std::ofstream(dir / other_host) << "other host";
  std::ofstream(dir / ("." + std::string("out.txt.bak") + name.substr(8))) << "other output";
  WriteTextAtomically(dir / "out.txt", "new\n");
  EXPECT_EQ(Read(dir / "out.txt"), "new\n");
  const std::set<std::string> left = Entries(dir.path());
  EXPECT_FALSE(left.count(name)) << name;
  EXPECT_FALSE(left.count(legacy)) << legacy;
  EXPECT_TRUE(left.count(other_host)) << other_host;
  EXPECT_EQ(left.size(), 3u);  // out.txt, the other host's, the other output's
}

TEST(AtomicFileStaleTemporaries, LiveWritersTemporaryIsKept) {
  TempDir dir("live");
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t writer = ::fork();
  if (writer == 0) {  // a concurrent run still writing the same output
    WriteFileAtomically(dir / "out.txt", [&](const fs::path& tmp) {
      std::ofstream(tmp) << "in progress";
      (void)!::write(ready[1], "x", 1);
      ::pause();
    });
    ::_exit(0);
  }
  char c;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  ASSERT_EQ(Entries(dir.path()).size(), 1u);
  const std::string live = *Entries(dir.path()).begin();
  WriteTextAtomically(dir / "out.txt", "mine\n");
  EXPECT_TRUE(fs::exists(dir / live)) << "a live writer's temporary was removed";
  EXPECT_EQ(RemoveStaleTemporaries(dir.path(), "out.txt"), 0);
  ::kill(writer, SIGKILL);
  ::waitpid(writer, nullptr, 0);
  EXPECT_EQ(RemoveStaleTemporaries(dir.path(), "out.txt"), 1);
  EXPECT_EQ(Entries(dir.path()), std::set<std::string>{"out.txt"});
  ::close(ready[0]);
  ::close(ready[1]);
}

bool OwnedByTest(const std::string& name) { return name == "a.txt" || name == "b.txt" || name == "c.txt"; }

void WriteAB(const fs::path& folder, const std::string& tag) {
  WriteFolderAtomically(folder, [&](const fs::path& staging) {
    std::ofstream(staging / "a.txt") << tag;
    std::ofstream(staging / "b.txt") << tag;
  }, OwnedByTest);
}

TEST(AtomicFolder, ReplacesTheFolderAsAWholeAndKeepsForeignFiles) {
  TempDir dir("folder");
  const fs::path model = dir / "model";
  WriteAB(model, "first");
  EXPECT_EQ(Entries(model), (std::set<std::string>{"a.txt", "b.txt"}));
  // A file another tool put there survives (same inode: carried as a hard link); an owned file
  // the new output does not write goes with the previous output.
  std::ofstream(model / "notes.ini") << "keep me";
  std::ofstream(model / "c.txt") << "first";
  struct stat before {};
  ASSERT_EQ(::stat((model / "notes.ini").c_str(), &before), 0);
  WriteAB(model, "second");
  EXPECT_EQ(Entries(model), (std::set<std::string>{"a.txt", "b.txt", "notes.ini"}));
  EXPECT_EQ(Read(model / "a.txt"), "second");
  EXPECT_EQ(Read(model / "notes.ini"), "keep me");
  struct stat after {};
  ASSERT_EQ(::stat((model / "notes.ini").c_str(), &after), 0);
  EXPECT_EQ(before.st_ino, after.st_ino);
  EXPECT_EQ(Entries(dir.path()), std::set<std::string>{"model"});  // no staging or previous left
}

TEST(AtomicFolder, FailedOrRefusedWriteKeepsThePreviousFolder) {
  TempDir dir("folder_fail");
  const fs::path model = dir / "model";
  WriteAB(model, "first");
  EXPECT_THROW(WriteFolderAtomically(model, [](const fs::path& staging) {
    std::ofstream(staging / "a.txt") << "partial";
    throw DataError(staging / "b.txt", "write failed (disk full?)");
  }, OwnedByTest), DataError);
  EXPECT_EQ(Read(model / "a.txt"), "first");
  EXPECT_EQ(Entries(dir.path()), std::set<std::string>{"model"});
  // A subfolder the writer does not own: refused before anything is written.
  fs::create_directories(model / "images");
  bool called = false;
  try {
    WriteFolderAtomically(model, [&](const fs::path&) { called = true; }, OwnedByTest);
    ADD_FAILURE() << "a folder holding a foreign subfolder was replaced";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("holds the folder 'images'"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(called);
  EXPECT_EQ(Read(model / "a.txt"), "first");
  // The same refusal, asked for up front (a writer that works for minutes first).
  EXPECT_THROW(CheckFolderCanBeWrittenAtomically(model, OwnedByTest), DataError);
  EXPECT_NO_THROW(CheckFolderCanBeWrittenAtomically(
      model, [](const std::string& n) { return n == "images" || OwnedByTest(n); }));
  EXPECT_NO_THROW(CheckFolderCanBeWrittenAtomically(dir / "absent", OwnedByTest));
  fs::remove_all(model / "images");
  EXPECT_NO_THROW(CheckFolderCanBeWrittenAtomically(model, OwnedByTest));  // files are carried, not refused
}

TEST(AtomicFolder, KilledWriteLeavesThePreviousFolderAndItsStagingIsRemovedNextTime) {
  TempDir dir("folder_kill");
  const fs::path model = dir / "model";
  WriteAB(model, "first");
  RunAndKill([&] {
    WriteFolderAtomically(model, [&](const fs::path& staging) {
      std::ofstream(staging / "a.txt") << "second";  // b.txt never comes
      ::kill(::getpid(), SIGKILL);
    }, OwnedByTest);
  });
  EXPECT_EQ(Read(model / "a.txt"), "first");
  EXPECT_EQ(Read(model / "b.txt"), "first");
  ASSERT_EQ(Entries(dir.path()).size(), 2u);  // model and the killed run's staging folder
  WriteAB(model, "third");
  EXPECT_EQ(Entries(dir.path()), std::set<std::string>{"model"});
  EXPECT_EQ(Read(model / "b.txt"), "third");
}

}  // namespace
}  // namespace pugs
