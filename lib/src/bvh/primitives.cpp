#include "bvh/primitives.hpp"

#include <tbb/blocked_range.h>
#include <smmintrin.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>

namespace quadvis::bvh {
namespace {

/// A point in an SSE register (lane 3 zero), loaded without reading past the Vec3f: movq
/// through _mm_loadl_epi64, whose operand may have any alignment (Vec3f is 4-byte aligned;
/// _mm_load_sd dereferences a double*, which UBSan reports as misaligned).
__m128 load_point(const Vec3f& p) {
  const __m128 xy = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&p.x)));
  return _mm_insert_ps(xy, _mm_load_ss(&p.z), 0x20);
}

}  // namespace

Primitives gather_primitives(const Mesh& mesh) {
  Primitives p;
  // The area test in parallel, the (cheap, ordered) compaction serially.
  const std::size_t n = mesh.triangles.size();
  std::vector<std::uint8_t> keep(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) keep[t] = !is_degenerate(mesh, t);
  });
  p.triangle.reserve(n);
  for (std::uint32_t t = 0; t < n; ++t)
    if (keep[t]) p.triangle.push_back(t);
  p.boxes.resize(p.triangle.size());
  p.centroids.resize(p.triangle.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, p.triangle.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const Triangle& t = mesh.triangles[p.triangle[i]];
      // Aabb::extend and Aabb::center with the same float operations, three lanes at once.
      const __m128 a = load_point(mesh.positions[t[0]]), b = load_point(mesh.positions[t[1]]),
                   c = load_point(mesh.positions[t[2]]);
      // minps(x, y) is x < y ? x : y, as Aabb::extend(x) on a box at y (the order decides -0 vs +0).
      const __m128 lo = _mm_min_ps(c, _mm_min_ps(b, a)), hi = _mm_max_ps(c, _mm_max_ps(b, a));
      const __m128 center = _mm_mul_ps(_mm_add_ps(lo, hi), _mm_set1_ps(0.5f));
      alignas(16) float l[4], h[4], m[4];
      _mm_store_ps(l, lo);
      _mm_store_ps(h, hi);
      _mm_store_ps(m, center);
      p.boxes[i] = {{l[0], l[1], l[2]}, {h[0], h[1], h[2]}};
      p.centroids[i] = {m[0], m[1], m[2]};
    }
  });
  return p;
}

BvhStats binary_stats(const BinaryBvh& bvh) {
  BvhStats s;
  s.triangles = bvh.prim_index.size();
  if (bvh.nodes.empty()) return s;
  const double root_area = std::max(double(bvh.nodes[0].bounds.half_area()), 1e-300);
  // Depth-first walk with an explicit stack of (node, depth).
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 0u}};
  double depth_sum = 0;
  while (!stack.empty()) {
    const auto [i, depth] = stack.back();
    stack.pop_back();
    const BinaryNode& n = bvh.nodes[i];
    const double rel = double(n.bounds.half_area()) / root_area;
    if (n.leaf()) {
      ++s.leaves;
      depth_sum += double(depth);
      s.max_leaf_depth = std::max(s.max_leaf_depth, depth);
      s.sah_cost += rel * n.count * kSahTriangleCost;
    } else {
      ++s.inner_nodes;
      s.sah_cost += rel * kSahNodeCost;
      stack.push_back({i + 1, depth + 1});
      stack.push_back({n.index, depth + 1});
    }
  }
  s.mean_leaf_depth = depth_sum / double(s.leaves);
  s.mean_leaf_size = double(s.triangles) / double(s.leaves);
  return s;
}

}  // namespace quadvis::bvh
