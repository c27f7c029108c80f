#include "common.hpp"

#include <quadvis/check.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <fmt/core.h>
#include <tbb/info.h>

#include <algorithm>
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

Scene load_scene(const std::filesystem::path& mesh_path) {
  Scene s;
  const auto t0 = std::chrono::steady_clock::now();
  s.mesh = io::read_mesh(mesh_path);
  s.load_seconds = seconds_since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  s.bvh = Qbvh::build(s.mesh);
  s.build_seconds = seconds_since(t1);
  return s;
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

std::string extension_of(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace quadvis::cli
