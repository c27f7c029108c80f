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

/// How far past the known hit of the half at `to` the third ray reaches, in t: its t for that
/// triangle is rounded differently (another origin), by a few ulps of 1 (2^-23 each).
constexpr float kRefindSlack = 0x1p-20f;

/// The answer for segment s from hit h of the ray origin + t·dir.
LosAnswer blocked_at(const Segment& s, Vec3d origin, Vec3d dir, const Hit& h) {
  const Vec3d p = origin + dir * double(h.t);
  LosAnswer a;
  a.visible = false;
  a.distance = float(length(p - to_double(s.from)));
  a.point = {float(p.x), float(p.y), float(p.z)};
  a.triangle = h.triangle;
  return a;
}

}  // namespace

// The diagonal in double: in float its square under- or overflows for meshes far from unit size.
float default_epsilon(const Mesh& mesh) {
  const Aabb b = bounds(mesh);
  if (b.empty()) return 0.0f;
  return float(1e-6 * length(to_double(b.hi) - to_double(b.lo)));
}

void check_epsilon(float epsilon) {
  if (std::isfinite(epsilon) && epsilon >= 0.0f) return;
  char text[32];
  const auto end = std::to_chars(text, text + sizeof text, epsilon).ptr;  // "nan", "-0.5": as typed
  throw InputError("--epsilon must be a finite number >= 0, got " + std::string(text, end));
}

float resolve_epsilon(std::optional<float> epsilon, const Mesh& mesh) {
  if (!epsilon) return default_epsilon(mesh);
  check_epsilon(*epsilon);
  return *epsilon;
}

bool segment_is_traceable(const Segment& s) { return is_finite(s.to - s.from); }

std::optional<SegmentRays> segment_rays(const Segment& s, float epsilon) {
  const Vec3f dir = s.to - s.from;
  // In double: the length of a tiny float vector can be below float's smallest normal.
  const double length = std::sqrt(dot(to_double(dir), to_double(dir)));
  if (length <= 2.0 * double(epsilon)) return std::nullopt;
  SegmentRays r;
  r.from_start.origin = s.from;
  r.from_start.dir = dir;
  r.from_start.tnear = float(double(epsilon) / length);
  r.from_start.tfar = 0.5f + kHalfOverlap;
  r.from_end = r.from_start;
  r.from_end.origin = s.to;
  r.from_end.dir = s.from - s.to;
  return r;
}

LosResult line_of_sight(const Tracer& tracer, const Mesh& mesh, std::span<const Segment> segments,
                        const LosOptions& options) {
  LosResult result;
  result.epsilon = resolve_epsilon(options.epsilon, mesh);
  result.answers.assign(segments.size(), LosAnswer{});
  const float eps = result.epsilon;
  std::atomic<std::uint64_t> traced{0}, rays_traced{0}, done{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, segments.size(), kBatch),
                    [&](const tbb::blocked_range<std::size_t>& range) {
    // Three stages, each ray only when the one before leaves the answer open: the half at
    // `from` (blocked: done), the half at `to` (clear: visible), then the third ray.
    struct Stage {
      std::array<Ray, kBatch> rays;
      std::array<Hit, kBatch> hits;
      std::array<std::size_t, kBatch> which;
      std::size_t n = 0;
      void add(const Ray& r, std::size_t i) {
        rays[n] = r;
        which[n++] = i;
      }
      void trace(const Tracer& t) {
        t.intersect(std::span<const Ray>(rays.data(), n), std::span<Hit>(hits.data(), n));
      }
    };
    Stage start, end, third;
    std::array<Ray, kBatch> end_rays;  // the from_end ray of each segment in `start`
    // A range from the partitioner can exceed one batch: trace whenever the batch is full.
    const auto flush = [&] {
      start.trace(tracer);
      end.n = 0;
      for (std::size_t k = 0; k < start.n; ++k) {
        const Segment& s = segments[start.which[k]];
        if (start.hits[k].hit())  // the closest hit to `from` is in its own half
          result.answers[start.which[k]] = blocked_at(s, to_double(s.from), to_double(s.to - s.from), start.hits[k]);
        else
          end.add(end_rays[k], start.which[k]);
      }
      end.trace(tracer);
      third.n = 0;
      for (std::size_t k = 0; k < end.n; ++k) {
        if (!end.hits[k].hit()) continue;  // neither half blocked: visible
        // Only the half at `to` is blocked, and its ray found the hit closest to `to`; the one
        // closest to `from` lies between the middle and that hit, clear of the window at `to`.
        const Segment& s = segments[end.which[k]];
        Ray r;
        r.origin = s.from;
        r.dir = s.to - s.from;
        r.tnear = 0.5f;
        r.tfar = std::min(1.0f, 1.0f - end.hits[k].t + kRefindSlack);
        third.add(r, k);  // k: the index into `end`, whose hit is the fallback below
      }
      third.trace(tracer);
      for (std::size_t j = 0; j < third.n; ++j) {
        const std::size_t k = third.which[j], i = end.which[k];
        const Segment& s = segments[i];
        // Should rounding put the known hit outside the third ray's range, it is the answer.
        result.answers[i] = third.hits[j].hit()
                                ? blocked_at(s, to_double(s.from), to_double(s.to - s.from), third.hits[j])
                                : blocked_at(s, to_double(s.to), to_double(s.from - s.to), end.hits[k]);
      }
      traced.fetch_add(start.n);
      rays_traced.fetch_add(start.n + end.n + third.n);
      start.n = 0;
    };
    for (std::size_t i = range.begin(); i < range.end(); ++i) {
      const std::optional<SegmentRays> r = segment_rays(segments[i], eps);
      if (!r) continue;  // shorter than the window: visible by definition
      end_rays[start.n] = r->from_end;
      start.add(r->from_start, i);
      if (start.n == kBatch) flush();
    }
    flush();
    const std::uint64_t now = done.fetch_add(range.size()) + range.size();
    if (options.progress) options.progress(now, segments.size());
  });
  result.traced = traced.load();
  result.rays = rays_traced.load();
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
  std::atomic<std::uint64_t> traced{0}, rays_traced{0}, done{0};

  for (std::size_t first = 0; first < observers.size(); first += rows_per_block) {
    const std::size_t rows = std::min(rows_per_block, observers.size() - first);
    block.assign(rows * n_targets, 1);
    // Tasks are tiles of one row: one observer against kBatch targets, one batch a stage.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows * tiles_per_row, 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
      std::array<Ray, kBatch> rays, end_rays;
      std::array<std::uint8_t, kBatch> occluded;
      std::array<std::size_t, kBatch> which;
      for (std::size_t task = range.begin(); task < range.end(); ++task) {
        const std::size_t row = task / tiles_per_row;
        const std::size_t t0 = (task % tiles_per_row) * kBatch, t1 = std::min(n_targets, t0 + kBatch);
        const Vec3f from = observers[first + row];
        std::uint8_t* out = block.data() + row * n_targets;
        std::size_t n = 0;
        for (std::size_t t = t0; t < t1; ++t) {
          const std::optional<SegmentRays> r = segment_rays({from, targets[t]}, eps);
          if (!r) continue;  // closer than 2ε: visible by definition
          rays[n] = r->from_start;
          end_rays[n] = r->from_end;
          which[n++] = t;
        }
        traced.fetch_add(n);
        // The half at the observer first (one origin for the tile); the half at the target only
        // where that one is clear.
        tracer.occluded_from_origin(std::span<const Ray>(rays.data(), n), std::span<std::uint8_t>(occluded.data(), n));
        std::size_t m = 0;
        for (std::size_t k = 0; k < n; ++k) {
          if (occluded[k]) {
            out[which[k]] = 0;
          } else {
            rays[m] = end_rays[k];
            which[m++] = which[k];
          }
        }
        tracer.occluded(std::span<const Ray>(rays.data(), m), std::span<std::uint8_t>(occluded.data(), m));
        for (std::size_t k = 0; k < m; ++k)
          if (occluded[k]) out[which[k]] = 0;
        rays_traced.fetch_add(n + m);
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
  result.rays = rays_traced.load();
  return result;
}

}  // namespace quadvis
