// The temporary files of write_atomically: a leftover of a killed run (SIGKILL, power loss) at
// the name a later run would pick is neither used nor touched, and an interrupt handler's
// remove_temporary_files() removes the file being written, from any thread.
#include "support/run.hpp"

#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <fstream>
#include <string>
#include <thread>

namespace quadvis::test {
namespace {

namespace fs = std::filesystem;

/// ".out.tmp-<pid>-<n>.csv" → n.
unsigned long counter_of(const fs::path& tmp) {
  const std::string name = tmp.filename().string();
  const std::size_t dash = name.rfind('-'), dot = name.rfind('.');
  return std::stoul(name.substr(dash + 1, dot - dash - 1));
}

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

TEST(AtomicFile, LeftoversOfAKilledRunAtTheNextTemporaryNamesAreSkippedAndLeftAlone) {
  TempDir dir;
  const fs::path out = dir / "out.csv";
  fs::path first;
  io::write_atomically(out, [&](const fs::path& tmp) {
    first = tmp;
    write_text(tmp, "one\n");
  });
  // What a process with this pid, killed during its next writes, would have left: a read-only
  // file, a folder and a dangling symbolic link, at the next three names.
  const std::string prefix = first.filename().string().substr(0, first.filename().string().rfind('-') + 1);
  const unsigned long n = counter_of(first);
  const fs::path stale_file = dir / (prefix + std::to_string(n + 1) + ".csv");
  const fs::path stale_folder = dir / (prefix + std::to_string(n + 2) + ".csv");
  const fs::path stale_link = dir / (prefix + std::to_string(n + 3) + ".csv");
  write_text(stale_file, "stale\n");
  ::chmod(stale_file.c_str(), 0444);
  fs::create_directory(stale_folder);
  fs::create_symlink(dir / "elsewhere.csv", stale_link);

  fs::path second;
  io::write_atomically(out, [&](const fs::path& tmp) {
    second = tmp;
    write_text(tmp, "two\n");
  });
  EXPECT_GT(counter_of(second), n + 3);
  EXPECT_EQ(read_file(out), "two\n");
  EXPECT_EQ(read_file(stale_file), "stale\n");
  EXPECT_TRUE(fs::is_directory(stale_folder));
  EXPECT_TRUE(fs::is_symlink(stale_link));
  EXPECT_FALSE(fs::exists(dir / "elsewhere.csv"));
}

TEST(AtomicFile, RemoveTemporaryFilesRemovesTheFileBeingWrittenAndTheWriteThenFails) {
  TempDir dir;
  write_text(dir / "out.csv", "old\n");
  EXPECT_EQ(io::temporary_files_being_written(), 0u);
  try {
    io::write_atomically(dir / "out.csv", [&](const fs::path& tmp) {
      write_text(tmp, "half a fi");
      EXPECT_EQ(io::temporary_files_being_written(), 1u);
      // As a signal handler would, on another thread.
      std::thread([] { io::remove_temporary_files(); }).join();
      EXPECT_FALSE(fs::exists(tmp));
    });
    ADD_FAILURE() << "the write succeeded without its file";
  } catch (const RunError& e) {
    EXPECT_NE(std::string(e.what()).find("out.csv"), std::string::npos) << e.what();
  }
  EXPECT_EQ(dir.files(), std::vector<std::string>{"out.csv"});
  EXPECT_EQ(read_file(dir / "out.csv"), "old\n");
}

TEST(AtomicFile, EveryTemporaryIsListedWhileWrittenAndUnlistedAfterSuccessOrFailure) {
  TempDir dir;
  io::write_atomically(dir / "a.csv", [&](const fs::path& tmp) {
    io::write_atomically(dir / "b.csv", [&](const fs::path& inner) {
      EXPECT_EQ(io::temporary_files_being_written(), 2u);
      write_text(inner, "b\n");
    });
    EXPECT_EQ(io::temporary_files_being_written(), 1u);
    write_text(tmp, "a\n");
  });
  EXPECT_EQ(io::temporary_files_being_written(), 0u);
  EXPECT_THROW(io::write_atomically(dir / "c.csv", [](const fs::path&) { throw RunError("c.csv: failed"); }), RunError);
  EXPECT_EQ(io::temporary_files_being_written(), 0u);
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"a.csv", "b.csv"}));
}

TEST(AtomicFile, AGroupReplacesAllItsOutputsOnlyWhenEveryOneWasWritten) {
  TempDir dir;
  write_text(dir / "a.vtp", "old a\n");
  write_text(dir / "b.vtp", "old b\n");
  {
    io::OutputGroup group;
    io::write_atomically(dir / "a.vtp", [](const fs::path& tmp) { write_text(tmp, "new a\n"); });
    EXPECT_EQ(read_file(dir / "a.vtp"), "old a\n");  // written, not yet in place
    EXPECT_EQ(io::temporary_files_being_written(), 1u);
    // The second output fails (a full disk): the group is left without commit.
    EXPECT_THROW(io::write_atomically(dir / "b.vtp", [](const fs::path&) { throw RunError("b.vtp: disk full"); }),
                 RunError);
  }
  EXPECT_EQ(read_file(dir / "a.vtp"), "old a\n");
  EXPECT_EQ(read_file(dir / "b.vtp"), "old b\n");
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"a.vtp", "b.vtp"}));
  EXPECT_EQ(io::temporary_files_being_written(), 0u);

  io::OutputGroup group;
  io::write_atomically(dir / "a.vtp", [](const fs::path& tmp) { write_text(tmp, "new a\n"); });
  io::write_atomically(dir / "b.vtp", [](const fs::path& tmp) { write_text(tmp, "new b\n"); });
  group.commit();
  EXPECT_EQ(read_file(dir / "a.vtp"), "new a\n");
  EXPECT_EQ(read_file(dir / "b.vtp"), "new b\n");
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"a.vtp", "b.vtp"}));
  // After commit, writes are immediate again.
  io::write_atomically(dir / "c.vtp", [](const fs::path& tmp) { write_text(tmp, "c\n"); });
  EXPECT_EQ(read_file(dir / "c.vtp"), "c\n");
}

}  // namespace
}  // namespace quadvis::test
