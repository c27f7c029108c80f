#include <quadvis/error.hpp>
#include <quadvis/los.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <charconv>
#include <cmath>
#include <string>

namespace quadvis {

namespace {

/// Rays are traced in batches of this many: small enough to live on a worker's stack, large
/// enough that the virtual call per batch costs nothing.
constexpr std::size_t kBatch = 256;

}  // namespace

float default_epsilon(const Mesh& mesh) { return 1e-6f * bounds(mesh).diagonal(); }

void check_epsilon(float epsilon) {
  if (!std::isfinite(epsilon) || epsilon < 0.0f)
  {
    char text[32];
    const auto end = std::to_chars(text, text + sizeof text, epsilon).ptr;  // "nan", "-0.5": as typed
    throw InputError("--epsilon must be a finite number >= 0, got " + std::string(text, end));
  }
}

float resolve_epsilon(std::optional<float> epsilon, const Mesh& mesh) {
  if (!epsilon) return default_epsilon(mesh);
  check_epsilon(*epsilon);
  return *epsilon;
}

bool segment_is_traceable(const Segment& s) { return is_finite(s.to - s.from); }

std::optional<Ray> segment_ray(const Segment& s, float epsilon) {
  const Vec3f dir = s.to - s.from;
  const double length = std::sqrt(dot(to_double(dir), to_double(dir)));
  // Compared in double: `length` of a float vector can be below float's smallest normal.
  if (length <= 2.0 * double(epsilon)) return std::nullopt;
  Ray r;
  r.origin = s.from;
  r.dir = dir;
  r.tnear = float(double(epsilon) / length);
  r.tfar = float(1.0 - double(epsilon) / length);
  return r;
}

LosResult line_of_sight(const Tracer& tracer, const Mesh& mesh, std::span<const Segment> segments,
                        const LosOptions& options) {
  LosResult result;
  result.epsilon = resolve_epsilon(options.epsilon, mesh);
  result.answers.assign(segments.size(), LosAnswer{});
  const float eps = result.epsilon;
  std::atomic<std::uint64_t> traced{0}, done{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, segments.size(), kBatch),
                    [&](const tbb::blocked_range<std::size_t>& range) {
    std::array<Ray, kBatch> rays;
    std::array<Hit, kBatch> hits;
    std::array<std::size_t, kBatch> which;
    std::size_t n = 0;
    // A range from the partitioner can exceed one batch: trace whenever the batch is full.
    const auto flush = [&] {
      tracer.intersect(std::span<const Ray>(rays.data(), n), std::span<Hit>(hits.data(), n));
      for (std::size_t k = 0; k < n; ++k) {
        if (!hits[k].hit()) continue;
        const Segment& s = segments[which[k]];
        const Vec3d from = to_double(s.from), dir = to_double(s.to - s.from);
        const Vec3d p = from + dir * double(hits[k].t);
        LosAnswer& a = result.answers[which[k]];
        a.visible = false;
        a.distance = float(double(hits[k].t) * length(dir));
        a.point = {float(p.x), float(p.y), float(p.z)};
        a.triangle = hits[k].triangle;
      }
      traced.fetch_add(n);
      n = 0;
    };
    for (std::size_t i = range.begin(); i < range.end(); ++i) {
      const std::optional<Ray> ray = segment_ray(segments[i], eps);
      if (!ray) continue;  // shorter than the window: visible by definition
      rays[n] = *ray;
      which[n++] = i;
      if (n == kBatch) flush();
    }
    flush();
    const std::uint64_t now = done.fetch_add(range.size()) + range.size();
    if (options.progress) options.progress(now, segments.size());
  });
  result.traced = traced.load();
  result.visible = std::uint64_t(std::count_if(result.answers.begin(), result.answers.end(),
                                               [](const LosAnswer& a) { return a.visible; }));
  return result;
}

AllPairsResult all_pairs_line_of_sight(const Tracer& tracer, const Mesh& mesh, std::span<const Vec3f> observers,
                                       std::span<const Vec3f> targets, const LosOptions& options,
                                       const AllPairsRowFn& on_row) {
  AllPairsResult result;
  result.epsilon = resolve_epsilon(options.epsilon, mesh);
  result.sees.assign(observers.size(), 0);
  result.seen_by.assign(targets.size(), 0);
  result.pairs = std::uint64_t(observers.size()) * targets.size();
  if (result.pairs == 0) return result;
  const float eps = result.epsilon;

  // Whole observer rows per block, so rows can be handed out in order as soon as a block is done.
  const std::size_t n_targets = targets.size();
  const std::size_t rows_per_block = std::max<std::size_t>(1, options.max_pairs_in_memory / n_targets);
  const std::size_t tiles_per_row = (n_targets + kBatch - 1) / kBatch;
  std::vector<std::uint8_t> block;
  std::atomic<std::uint64_t> traced{0}, done{0};

  for (std::size_t first = 0; first < observers.size(); first += rows_per_block) {
    const std::size_t rows = std::min(rows_per_block, observers.size() - first);
    block.assign(rows * n_targets, 1);
    // Tasks are tiles of one row: kBatch targets of one observer, traced as one batch.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows * tiles_per_row, 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
      std::array<Ray, kBatch> rays;
      std::array<std::uint8_t, kBatch> occluded;
      std::array<std::size_t, kBatch> which;
      for (std::size_t task = range.begin(); task < range.end(); ++task) {
        const std::size_t row = task / tiles_per_row;
        const std::size_t t0 = (task % tiles_per_row) * kBatch, t1 = std::min(n_targets, t0 + kBatch);
        const Vec3f from = observers[first + row];
        std::size_t n = 0;
        for (std::size_t t = t0; t < t1; ++t) {
          const std::optional<Ray> ray = segment_ray({from, targets[t]}, eps);
          if (!ray) continue;
          rays[n] = *ray;
          which[n++] = t;
        }
        tracer.occluded(std::span<const Ray>(rays.data(), n), std::span<std::uint8_t>(occluded.data(), n));
        std::uint8_t* out = block.data() + row * n_targets;
        for (std::size_t k = 0; k < n; ++k) out[which[k]] = occluded[k] ? 0 : 1;
        traced.fetch_add(n);
        const std::uint64_t now = done.fetch_add(t1 - t0) + (t1 - t0);
        if (options.progress) options.progress(now, result.pairs);
      }
    });
    // Counting and handing out rows in order on this thread keeps both deterministic.
    for (std::size_t row = 0; row < rows; ++row) {
      const std::span<const std::uint8_t> r(block.data() + row * n_targets, n_targets);
      std::int32_t sees = 0;
      for (std::size_t t = 0; t < n_targets; ++t) {
        sees += r[t];
        result.seen_by[t] += r[t];
      }
      result.sees[first + row] = sees;
      result.visible += std::uint64_t(sees);
      if (on_row) on_row(first + row, r);
    }
  }
  result.traced = traced.load();
  return result;
}

}  // namespace quadvis
