#pragma once
// What every subcommand shares: thread limits, the progress bar, loading a mesh and its tree.
#include <quadvis/bvh.hpp>
#include <quadvis/mesh.hpp>

#include <tbb/global_control.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

namespace quadvis::cli {

/// Limits TBB to `threads` workers for its lifetime (0: all cores, the default).
class ThreadLimit {
public:
  explicit ThreadLimit(int threads);
  /// The number of threads work will actually use.
  int threads() const { return threads_; }

private:
  std::optional<tbb::global_control> control_;
  int threads_;
};

/// A progress bar on stderr (done/total, rate, time left), drawn only when stderr is a
/// terminal and not `quiet`, at most ten times a second. update() may be called from any thread.
class Progress {
public:
  Progress(std::string label, bool quiet);
  ~Progress();
  void update(std::uint64_t done, std::uint64_t total);
  void finish();
  bool enabled() const { return enabled_; }

private:
  std::string label_;
  bool enabled_;
  bool finished_ = false;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point start_, last_;
};

/// A mesh and its quad-BVH, with the time each took.
struct Scene {
  Mesh mesh;
  std::unique_ptr<Qbvh> bvh;
  double load_seconds = 0;
  double build_seconds = 0;
};
Scene load_scene(const std::filesystem::path& mesh_path);

/// Lower-case extension with the dot (".vtp"), "" when there is none.
std::string extension_of(const std::filesystem::path& path);

/// Seconds since `start`.
double seconds_since(std::chrono::steady_clock::time_point start);

}  // namespace quadvis::cli
