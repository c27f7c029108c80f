#pragma once
// Running the quadvis binary from end-to-end tests.
#include <filesystem>
#include <string>
#include <vector>

namespace quadvis::test {

struct RunResult {
  int status = -1;      ///< exit status (128 + signal when killed)
  std::string out, err; ///< stdout and stderr
  long peak_kib = 0;    ///< peak resident memory of the run (getrusage of the waited-for child)
};

/// The whole file as bytes ("" when it cannot be read).
std::string read_file(const std::filesystem::path& path);

/// Runs the quadvis binary under test with `args` (no shell), in working directory `cwd`
/// (default: the current one), and waits for it.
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
