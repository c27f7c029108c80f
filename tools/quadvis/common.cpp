#include "common.hpp"

#include <quadvis/io.hpp>

#include <fmt/core.h>
#include <tbb/info.h>

#include <algorithm>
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

std::string extension_of(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace quadvis::cli
