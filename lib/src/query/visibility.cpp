#include <quadvis/los.hpp>
#include <quadvis/visibility.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <optional>

namespace quadvis {

namespace {

constexpr std::size_t kBatch = 256;              // rays per tracer call (see los.cpp)
constexpr std::size_t kPairsPerBlock = 1 << 22;  // visibility bits held at once, about

}  // namespace

VisibilityResult visibility(const Tracer& tracer, const Mesh& mesh, std::span<const Vec3f> viewpoints,
                            const VisibilityOptions& options, const VisibilityBlockFn& on_block) {
  VisibilityResult result;
  result.epsilon = resolve_epsilon(options.epsilon, mesh);
  result.normals = vertex_normals(mesh, options.normals);
  const std::size_t begin = std::min(options.first_vertex, mesh.vertex_count());
  const std::size_t end = begin + std::min(options.vertex_count, mesh.vertex_count() - begin);
  const std::size_t n_vertices = end - begin, n_views = viewpoints.size();
  result.view_count.assign(n_vertices, 0);
  result.seen_vertices.assign(n_views, 0);
  if (n_views <= kMaxVisibleArrays) result.visible.assign(n_views, std::vector<std::uint8_t>(n_vertices, 0));
  result.pairs = std::uint64_t(n_vertices) * n_views;
  if (result.pairs == 0) return result;

  const float eps = result.epsilon;
  const std::size_t words = (n_views + 63) / 64;
  const std::size_t block_vertices = std::clamp<std::size_t>(kPairsPerBlock / n_views, 64, 65536);
  const std::size_t grain = std::max<std::size_t>(1, kBatch / n_views);
  std::vector<std::uint64_t> bits;
  std::atomic<std::uint64_t> traced{0}, rays_traced{0}, done{0};

  for (std::size_t first = begin; first < end; first += block_vertices) {
    const std::size_t count = std::min(block_vertices, end - first);
    bits.assign(count * words, 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, grain), [&](const tbb::blocked_range<std::size_t>& range) {
      std::array<Ray, kBatch> rays, start_rays;
      std::array<std::uint8_t, kBatch> occluded;
      std::array<std::uint32_t, kBatch> which;
      for (std::size_t i = range.begin(); i < range.end(); ++i) {
        const std::uint32_t v = std::uint32_t(first + i);
        const Vec3d p = to_double(mesh.positions[v]), normal = to_double(result.normals[v]);
        std::uint64_t* out = bits.data() + i * words;
        std::int32_t seen_by = 0;
        std::size_t n = 0;
        const auto see = [&](std::size_t k) {
          out[k / 64] |= std::uint64_t(1) << (k % 64);
          ++seen_by;
        };
        // The half at the vertex first (blockers near a surface are the common case), the half
        // at the viewpoint only where that one is clear.
        const auto flush = [&] {
          // The halves at the vertex share its origin; the halves at the viewpoints do not.
          tracer.occluded_from_origin(std::span<const Ray>(rays.data(), n), std::span<std::uint8_t>(occluded.data(), n));
          std::size_t m = 0;
          for (std::size_t k = 0; k < n; ++k) {
            if (occluded[k]) continue;
            rays[m] = start_rays[k];
            which[m++] = which[k];
          }
          tracer.occluded(std::span<const Ray>(rays.data(), m), std::span<std::uint8_t>(occluded.data(), m));
          for (std::size_t k = 0; k < m; ++k)
            if (!occluded[k]) see(which[k]);
          traced.fetch_add(n);
          rays_traced.fetch_add(n + m);
          n = 0;
        };
        for (std::size_t k = 0; k < n_views; ++k) {
          // In double: a viewpoint almost in the tangent plane gets a sign, not a rounding.
          if (options.facing && !(dot(normal, to_double(viewpoints[k]) - p) > 0.0)) continue;
          std::optional<SegmentRays> r = segment_rays({viewpoints[k], mesh.positions[v]}, eps);
          if (!r) {  // closer than 2ε: visible by definition, as in line_of_sight
            see(k);
            continue;
          }
          // Traced from both ends as line_of_sight does, so the ε window holds at v for a viewpoint
          // at any distance; the triangles with a corner at v's position (v's own and those of
          // unwelded copies of v) are also skipped outright, which keeps them from blocking even
          // with --epsilon 0. The skip is exact, not a loss: each of them lies in a plane through
          // v, which the line c→v meets only at v (or contains, when the ray grazes it edge-on
          // and no watertight test reports a hit).
          r->from_start.skip_vertex = v;
          r->from_end.skip_vertex = v;
          start_rays[n] = r->from_start;
          rays[n] = r->from_end;
          which[n++] = std::uint32_t(k);
          if (n == kBatch) flush();
        }
        flush();
        result.view_count[v - begin] = seen_by;
      }
      const std::uint64_t pairs = std::uint64_t(range.size()) * n_views;
      const std::uint64_t now = done.fetch_add(pairs) + pairs;
      if (options.progress) options.progress(now, result.pairs);
    });
    // Per-viewpoint sums and arrays on this thread, in vertex order: deterministic.
    for (std::size_t i = 0; i < count; ++i) {
      const std::size_t v = first + i;
      for (std::size_t w = 0; w < words; ++w)
        for (std::uint64_t word = bits[i * words + w]; word; word &= word - 1) {
          const std::size_t k = w * 64 + std::size_t(std::countr_zero(word));
          ++result.seen_vertices[k];
          if (!result.visible.empty()) result.visible[k][v - begin] = 1;
        }
      result.seen += std::uint64_t(result.view_count[v - begin]);
    }
    if (on_block) on_block({first, count, words, std::span<const std::uint64_t>(bits)});
  }
  result.traced = traced.load();
  result.rays = rays_traced.load();
  return result;
}

}  // namespace quadvis
