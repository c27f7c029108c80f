#pragma once
// What every subcommand shares: thread limits, the progress bar, loading a mesh and its tree.
#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/memory.hpp>
#include <quadvis/mesh.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <tbb/global_control.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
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

/// The coordinates quadvis traces correctly in 32-bit floats (README, "Limits"); outside them
/// inputs are refused, never answered wrongly.
/// - Huge: the watertight test multiplies three coordinate differences (t = (U·Az + …)/det, U
///   a product of two), so |coordinates| ≤ 1e11 keep every product below FLT_MAX (3.4e38)
///   with margin; beyond about 1e13 closest-hit distances come out infinite and, further on,
///   hits are lost.
/// - Tiny: a mesh less than 1e-12 across has coordinate differences whose products fall into
///   float's subnormal range, where the edge functions lose their bits (tested: rays escape a
///   closed sphere 3.5e-14 across), and its default line-of-sight epsilon underflows to 0.
inline constexpr double kMaxCoordinate = 1e11;
inline constexpr double kMinMeshDiagonal = 1e-12;
/// Throws InputError "<file>: …" when the mesh is outside the range above.
void check_traceable_scale(const std::string& file, const Mesh& mesh);
/// Throws InputError "<file>:<line>: …" for a point of a CSV input beyond ±kMaxCoordinate.
void check_point_coordinates(const std::string& file, std::size_t line, Vec3f p);

/// Reads a mesh, first refusing (InputError, before OpenMesh reads the file: from the counts of its
/// pre-check) a job that would not fit in the memory this process may use: estimate_job_memory for
/// `trees` on the threads TBB may use now, against memory_room() (memory.hpp). For `info`, which
/// shows any mesh; the commands that trace read through read_traceable_mesh.
Mesh read_mesh_within_memory(const std::filesystem::path& path, const JobTrees& trees = {});
/// read_mesh_within_memory, then check_traceable_scale: how every command that traces a mesh
/// (ao, los, visibility, check, build, render, bench) reads it.
Mesh read_traceable_mesh(const std::filesystem::path& path, const JobTrees& trees = {});

/// The mesh with its AO results as `ao -o OUT.vtp` writes them; `max_distance` as the user gave it
/// (the tracer's float would show 0.9 as 0.899999976). Defined in cmd_ao.cpp; bench writes it too.
io::PolyData ao_polydata(const Mesh& mesh, const AoOptions& ao, double max_distance, const AoResult& result);

/// --bvh FILE (when not empty): everything about the file that needs no mesh (read_qbvh_info),
/// checked before a mesh import that can take minutes, so a damaged or foreign file is refused
/// first; load_qbvh checks it again against the mesh. Throws InputError "<FILE>: ...".
void precheck_bvh_file(const std::string& bvh_file);

/// A mesh and its quad-BVH, with the time each took.
struct Scene {
  Mesh mesh;
  std::unique_ptr<Qbvh> bvh;
  double load_seconds = 0;
  double build_seconds = 0;     ///< 0 when the tree was loaded (--bvh)
  std::string bvh_file;         ///< --bvh: the .qbvh file the tree was loaded from; "" when built
  double bvh_load_seconds = 0;  ///< the time loading and verifying it took
};
/// Reads the mesh (read_traceable_mesh: refused when the job would not fit in memory or the mesh is
/// outside the traceable scale), then builds the tree (under mpirun: every rank its own, then
/// a checkpoint, dist::rank_tree) — or, given `bvh_file` (--bvh), loads it from
/// that .qbvh (bvh_file.hpp), which throws InputError "<bvh_file>: ..." for a file that is damaged
/// or built for another mesh. `other_bytes`: what else the command will hold at its peak, and
/// `writes_mesh`: whether it writes its results with the whole mesh (ao, visibility), for the
/// memory estimate (JobTrees::writes_mesh).
enum class WritesMesh : bool { no = false, yes = true };
Scene load_scene(const std::filesystem::path& mesh_path, const std::string& bvh_file = {},
                 std::uint64_t other_bytes = 0, WritesMesh writes_mesh = WritesMesh::yes);
/// `--bvh FILE` of every command that traces: the tree from `quadvis build` instead of built.
CLI::Option* add_bvh_option(CLI::App& cmd, std::string& bvh_file);
/// The JSON fields that say where the tree came from: bvh_file (null when built), bvh_load_seconds.
void add_bvh_json(nlohmann::json& j, const Scene& scene);
/// "tree built in 0.123 s" or "tree loaded from F in 0.004 s", for the text summaries.
std::string tree_text(const Scene& scene);

/// `--verify K`: a random K-subset of a run's rays re-traced through CGAL's AABB_tree and
/// compared ray by ray with the quad-BVH (check.hpp); genuine disagreements make the command
/// fail. `run_verify` returns the report; `verify_summary` turns it into JSON fields/text.
struct VerifyReport {
  std::size_t rays = 0, occlusion_agree = 0, closest_agree = 0, grazing = 0, genuine = 0;
  double seconds = 0;
};
VerifyReport run_verify(const Mesh& mesh, const Tracer& fast, std::span<const Ray> rays);
/// `--verify K` beyond this is refused (InputError) before any work: CGAL re-traces about half a
/// million rays a second and the K rays are held at once, so 10^7 is already half a minute and
/// 400 MB, and an absurd K (10^9, 10^12) would end in an out-of-memory kill, not an answer.
inline constexpr long long kMaxVerify = 10'000'000;
void check_verify_count(long long k);
/// Fails (RunError naming the count) when the report has a genuine disagreement.
void require_no_genuine(const VerifyReport& report);
std::string verify_text(const VerifyReport& report);
nlohmann::json verify_json(const VerifyReport& report);
/// The rays (both halves, segment_rays) of up to k segments drawn at random, with a fixed seed,
/// from n: segment(i) gives segment i and skip(i) the vertex its rays skip (kInvalid: none).
std::vector<Ray> sample_segment_rays(std::size_t n, long long k, float epsilon,
                                     const std::function<Segment(std::size_t)>& segment,
                                     const std::function<std::uint32_t(std::size_t)>& skip = {});

/// A CLI11 check for a whole-number option, with the text as typed in its messages: "'1e9' is not
/// a whole number", "'99999999999999999999' is too large" (CLI11 alone says "Could not convert", or
/// silently saturates a count beyond 64 bits), "must be at least 0, got -5". Upper limits, which
/// have reasons to give, are checked by the commands.
CLI::Validator whole_number(long long min = std::numeric_limits<long long>::min());

/// Lower-case extension with the dot (".vtp"), "" when there is none.
std::string extension_of(const std::filesystem::path& path);

/// Seconds since `start`.
double seconds_since(std::chrono::steady_clock::time_point start);

}  // namespace quadvis::cli
