#include "common.hpp"
#include "distributed.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/check.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <fmt/core.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <charconv>
#include <string_view>
#include <system_error>
#include <cmath>
#include <random>
#include <cctype>
#include <cstdio>
#include <unistd.h>

namespace quadvis::cli {

ThreadLimit::ThreadLimit(int threads) : threads_(threads > 0 ? threads : tbb::info::default_concurrency()) {
  if (threads > 0) control_.emplace(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
}

Progress::Progress(std::string label, bool quiet)
    : label_(std::move(label)), enabled_(!quiet && ::isatty(STDERR_FILENO)), start_(std::chrono::steady_clock::now()),
      last_(start_) {}

Progress::~Progress() { finish(); }

void Progress::update(std::uint64_t done, std::uint64_t total) {
  if (!enabled_) return;
  std::lock_guard lock(mutex_);
  const auto now = std::chrono::steady_clock::now();
  if (finished_ || (now - last_ < std::chrono::milliseconds(100) && done < total)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? double(done) / elapsed : 0.0;
  const double left = rate > 0 ? double(total - std::min(done, total)) / rate : 0.0;
  const int width = 30;
  const int filled = total ? int(double(width) * double(done) / double(total)) : width;
  fmt::print(stderr, "\r{} [{}{}] {}/{}  {:.2f} M/s  {:.0f} s left ", label_, std::string(std::size_t(filled), '#'),
             std::string(std::size_t(width - std::min(filled, width)), '.'), done, total, rate * 1e-6, left);
  std::fflush(stderr);
}

void Progress::finish() {
  std::lock_guard lock(mutex_);
  if (!enabled_ || finished_) return;
  finished_ = true;
  fmt::print(stderr, "\n");
}

void check_traceable_scale(const std::string& file, const Mesh& mesh) {
  for (std::size_t v = 0; v < mesh.positions.size(); ++v)
    for (int k = 0; k < 3; ++k)
      if (std::fabs(double(mesh.positions[v][k])) > kMaxCoordinate)
        throw InputError(fmt::format("{}: vertex {} has coordinate {:g}, beyond +-{:g}: quadvis traces in 32-bit "
                                     "floats, where distances this large overflow (move the mesh nearer the origin "
                                     "or change its unit)",
                                     file, v, mesh.positions[v][k], kMaxCoordinate));
  const Aabb box = bounds(mesh);
  if (box.empty()) return;
  const Vec3d e = to_double(box.hi) - to_double(box.lo);
  const double diagonal = length(e);
  if (diagonal > 0 && diagonal < kMinMeshDiagonal)
    throw InputError(fmt::format("{}: the mesh is only {:g} across (its bounding-box diagonal); below {:g}, products "
                                 "of its coordinates underflow 32-bit floats (change its unit)",
                                 file, diagonal, kMinMeshDiagonal));
}

void check_point_coordinates(const std::string& file, std::size_t line, Vec3f p) {
  for (int k = 0; k < 3; ++k)
    if (std::fabs(double(p[k])) > kMaxCoordinate)
      throw InputError(fmt::format("{}:{}: coordinate {:g} is beyond +-{:g}: quadvis traces in 32-bit floats, where "
                                   "distances this large overflow",
                                   file, line, p[k], kMaxCoordinate));
}

namespace {
/// The worker threads TBB may use now (a ThreadLimit alive lowers it).
unsigned tbb_threads() {
  const std::size_t allowed = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  return unsigned(std::max<std::size_t>(1, std::min<std::size_t>(allowed, std::size_t(tbb::info::default_concurrency()))));
}
}  // namespace

Mesh read_mesh_within_memory(const std::filesystem::path& path, const JobTrees& trees) {
  const unsigned threads = tbb_threads();
  return io::read_mesh(
      path,
      [&](const MeshCounts& counts) {
        check_memory(path.string(), counts, estimate_job_memory(counts, trees, threads), dist::memory_room_per_rank());
      },
      trees.diagnoses_mesh ? MeshDiagnosis::full : MeshDiagnosis::none);
}

Mesh read_traceable_mesh(const std::filesystem::path& path, const JobTrees& trees) {
  Mesh mesh = read_mesh_within_memory(path, trees);
  check_traceable_scale(path.string(), mesh);
  return mesh;
}

void precheck_bvh_file(const std::string& bvh_file) {
  if (!bvh_file.empty()) (void)read_qbvh_info(bvh_file);
}

Scene load_scene(const std::filesystem::path& mesh_path, const std::string& bvh_file, std::uint64_t other_bytes,
                 WritesMesh writes_mesh) {
  Scene s;
  const auto t0 = std::chrono::steady_clock::now();
  JobTrees trees;
  trees.qbvh_built = bvh_file.empty() ? 1 : 0;
  trees.qbvh_mapped = !bvh_file.empty();
  trees.qbvh_wide8 = default_isa() == Isa::avx2 ? 1 : 0;
  trees.other_bytes = other_bytes;
  trees.writes_mesh = writes_mesh == WritesMesh::yes;
  precheck_bvh_file(bvh_file);
  s.mesh = read_traceable_mesh(mesh_path, trees);
  s.load_seconds = seconds_since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  if (bvh_file.empty()) {
    s.bvh = dist::rank_tree(s.mesh, s.build_seconds);
  } else {
    s.bvh = load_qbvh(s.mesh, bvh_file);
    s.bvh_file = bvh_file;
    s.bvh_load_seconds = seconds_since(t1);
  }
  return s;
}

CLI::Option* add_bvh_option(CLI::App& cmd, std::string& bvh_file) {
  return cmd.add_option("--bvh", bvh_file,
                        "load the quad-BVH from this .qbvh file (quadvis build MESH -o FILE) instead of building it");
}

void add_bvh_json(nlohmann::json& j, const Scene& scene) {
  j["bvh_file"] = scene.bvh_file.empty() ? nlohmann::json(nullptr) : nlohmann::json(scene.bvh_file);
  j["bvh_load_seconds"] = scene.bvh_load_seconds;
}

std::string tree_text(const Scene& scene) {
  if (scene.bvh_file.empty()) return fmt::format("tree built in {:.3f} s", scene.build_seconds);
  return fmt::format("tree loaded from {} in {:.3f} s", scene.bvh_file, scene.bvh_load_seconds);
}

VerifyReport run_verify(const Mesh& mesh, const Tracer& fast, std::span<const Ray> rays) {
  const auto start = std::chrono::steady_clock::now();
  const auto oracle = check::make_cgal_tracer(mesh);
  const check::Agreement a = check::compare_tracers(fast, *oracle, mesh, rays, {});
  VerifyReport r;
  r.rays = a.rays;
  r.occlusion_agree = a.occlusion_agree;
  r.closest_agree = a.closest_agree;
  r.grazing = a.grazing;
  r.genuine = a.genuine;
  r.seconds = seconds_since(start);
  return r;
}

void check_verify_count(long long k) {
  if (k > kMaxVerify)
    throw InputError(fmt::format("--verify must be at most {}, got {} (CGAL re-traces about half a million rays a "
                                 "second; a subset this large would take too long and too much memory)",
                                 kMaxVerify, k));
}

void require_no_genuine(const VerifyReport& r) {
  if (r.genuine > 0)
    throw RunError(fmt::format("--verify: {} of {} re-traced rays disagree with CGAL beyond rounding (genuine); "
                               "no output written (run `quadvis check` on the mesh for details)",
                               r.genuine, r.rays));
}

std::string verify_text(const VerifyReport& r) {
  return fmt::format("verified {} rays against CGAL: {} occlusion and {} closest-hit agree, {} grazing, {} genuine "
                     "({:.2f} s)",
                     r.rays, r.occlusion_agree, r.closest_agree, r.grazing, r.genuine, r.seconds);
}

nlohmann::json verify_json(const VerifyReport& r) {
  return {{"rays", r.rays},       {"occlusion_agree", r.occlusion_agree}, {"closest_agree", r.closest_agree},
          {"grazing", r.grazing}, {"genuine", r.genuine},                 {"seconds", r.seconds}};
}

std::vector<Ray> sample_segment_rays(std::size_t n, long long k, float epsilon,
                                     const std::function<Segment(std::size_t)>& segment,
                                     const std::function<std::uint32_t(std::size_t)>& skip) {
  std::vector<Ray> rays;
  std::mt19937_64 rng(0x5645524946590000ull);
  for (long long j = 0; j < k && n > 0; ++j) {
    const std::size_t i = rng() % n;
    const auto sr = segment_rays(segment(i), epsilon);
    if (!sr) continue;  // too short to trace: visible by definition, nothing to verify
    Ray a = sr->from_start, b = sr->from_end;
    if (skip) a.skip_vertex = b.skip_vertex = skip(i);
    rays.push_back(a);
    rays.push_back(b);
  }
  return rays;
}

CLI::Validator whole_number(long long min) {
  return CLI::Validator(
      [min](std::string& value) -> std::string {
        std::string_view v = value;
        if (v.size() > 1 && v[0] == '+') v.remove_prefix(1);
        long long n = 0;
        const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), n);
        if (ec == std::errc::result_out_of_range) return "'" + value + "' is too large";
        if (ec != std::errc() || end != v.data() + v.size()) return "'" + value + "' is not a whole number";
        if (n < min) return "must be at least " + std::to_string(min) + ", got " + value;
        return {};
      },
      "INT");
}

std::string extension_of(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace quadvis::cli
