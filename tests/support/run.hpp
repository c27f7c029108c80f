#pragma once
// Running the quadvis binary from end-to-end tests: run_quadvis waits for it; start_quadvis
// returns a running process to signal (interrupt tests). Both go through one launcher, which can
// also limit the size of the files the child writes (full-disk tests).
#include <sys/types.h>

#include <filesystem>
#include <string>
#include <vector>

namespace quadvis::test {

struct RunResult {
  int status = -1;      ///< exit status (128 + signal when killed)
  int signal = 0;       ///< the signal that killed it; 0 when it exited
  std::string out, err; ///< stdout and stderr
  long peak_kib = 0;    ///< peak resident memory of the run (getrusage of the waited-for child)
};

/// How to start the binary.
struct RunOptions {
  std::filesystem::path cwd{};      ///< working directory (default: the current one)
  /// RLIMIT_FSIZE of the child in bytes, with SIGXFSZ ignored, so that a write beyond it fails
  /// with EFBIG just as one fails with ENOSPC on a full disk (-1: no limit). Its stdout and
  /// stderr go to files too: keep what it prints below the limit.
  long long file_size_limit = -1;
  /// Signals the child starts with ignored (as `nohup` or a background job would start it).
  std::vector<int> ignored_signals{};
  /// A program (absolute path) and its arguments to start the binary with, e.g. {mpiexec, "-n",
  /// "2"}: the binary and `args` follow. Empty: the binary itself.
  std::vector<std::string> launcher{};
};

/// The whole file as bytes ("" when it cannot be read).
std::string read_file(const std::filesystem::path& path);

/// A running quadvis process. Its signal dispositions and mask are reset to the defaults (a test
/// run in the background would otherwise pass on an ignored SIGINT). Killed and reaped by the
/// destructor when not waited for.
class Process {
public:
  Process(const std::vector<std::string>& args, const RunOptions& options);
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  pid_t pid() const { return pid_; }
  /// Sends `sig` to the process.
  void send(int sig) const;
  /// True while it has not exited (does not reap it).
  bool running() const;
  /// Waits for it to end and collects its status and output.
  RunResult wait();

private:
  pid_t pid_ = -1;
  bool waited_ = false;
  std::filesystem::path out_path_, err_path_;
};

/// Runs the quadvis binary under test with `args` (no shell) and waits for it.
RunResult run_quadvis(const std::vector<std::string>& args, const RunOptions& options);
/// The same in working directory `cwd` (default: the current one).
RunResult run_quadvis(const std::vector<std::string>& args, const std::filesystem::path& cwd = {});

/// A fresh empty directory under the test temp dir, removed by the destructor.
class TempDir {
public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }
  /// Writes `text` to a file in the directory and returns its path.
  std::filesystem::path write(const std::string& name, const std::string& text) const;
  /// File names in the directory, sorted (to check that nothing else was left behind).
  std::vector<std::string> files() const;

private:
  std::filesystem::path path_;
};

/// A file shipped in data/ (generated analytic scenes).
std::filesystem::path data_file(const std::string& name);

}  // namespace quadvis::test
