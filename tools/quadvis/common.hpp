#pragma once
// What every subcommand shares: thread limits, the progress bar, loading a mesh and its tree.
#include <quadvis/bvh.hpp>
#include <quadvis/los.hpp>
#include <quadvis/mesh.hpp>

#include <nlohmann/json.hpp>

#include <tbb/global_control.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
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

/// `--verify K`: a random K-subset of a run's rays re-traced through CGAL's AABB_tree and
/// compared ray by ray with the quad-BVH (check.hpp); genuine disagreements make the command
/// fail. `run_verify` returns the report; `verify_summary` turns it into JSON fields/text.
struct VerifyReport {
  std::size_t rays = 0, occlusion_agree = 0, closest_agree = 0, grazing = 0, genuine = 0;
  double seconds = 0;
};
VerifyReport run_verify(const Mesh& mesh, const Tracer& fast, std::span<const Ray> rays);
/// Fails (RunError naming the count) when the report has a genuine disagreement.
void require_no_genuine(const VerifyReport& report);
std::string verify_text(const VerifyReport& report);
nlohmann::json verify_json(const VerifyReport& report);
/// The rays (both halves, segment_rays) of up to k segments drawn at random, with a fixed seed,
/// from n: segment(i) gives segment i and skip(i) the vertex its rays skip (kInvalid: none).
std::vector<Ray> sample_segment_rays(std::size_t n, long long k, float epsilon,
                                     const std::function<Segment(std::size_t)>& segment,
                                     const std::function<std::uint32_t(std::size_t)>& skip = {});

/// Lower-case extension with the dot (".vtp"), "" when there is none.
std::string extension_of(const std::filesystem::path& path);

/// Seconds since `start`.
double seconds_since(std::chrono::steady_clock::time_point start);

}  // namespace quadvis::cli
