#include "bvh/primitives.hpp"

#include <smmintrin.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <vector>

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

PrimRefs gather_primitives(const Mesh& mesh) {
  // Two passes over fixed chunks of the mesh, both in parallel: the area test and each chunk's
  // count, then (from the counts' prefix sums, so each chunk knows where its primitives go, the
  // same for any thread count) the records, written once, where the builder partitions them —
  // no serial compaction, and no array filled first and overwritten after.
  constexpr std::size_t kChunk = 1u << 14;
  const std::size_t n = mesh.triangles.size();
  check_primitive_count(n);  // so every triangle's index fits a record's id
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  BigVector<std::uint8_t> keep(n);  // each flag written by the first pass (not zeroed first)
  std::vector<std::size_t> first(chunks + 1, 0);  // first[k]: the primitives before chunk k
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t k) {
    std::size_t count = 0;
    for (std::size_t t = k * kChunk; t < std::min(n, (k + 1) * kChunk); ++t) {
      keep[t] = !is_degenerate(mesh, t);
      count += keep[t];
    }
    first[k + 1] = count;
  });
  for (std::size_t k = 0; k < chunks; ++k) first[k + 1] += first[k];
  PrimRefs refs(first[chunks]);
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t k) {
    std::size_t i = first[k];
    for (std::size_t t = k * kChunk; t < std::min(n, (k + 1) * kChunk); ++t) {
      if (!keep[t]) continue;
      const Triangle& tri = mesh.triangles[t];
      // Aabb::extend and Aabb::center with the same float operations, three lanes at once (lane
      // 3 is 0 in all three points, so in lo, hi and the center too).
      const __m128 a = load_point(mesh.positions[tri[0]]), b = load_point(mesh.positions[tri[1]]),
                   c = load_point(mesh.positions[tri[2]]);
      // minps(x, y) is x < y ? x : y, as Aabb::extend(x) on a box at y (the order decides -0 vs +0).
      const __m128 lo = _mm_min_ps(c, _mm_min_ps(b, a)), hi = _mm_max_ps(c, _mm_max_ps(b, a));
      const __m128 center = _mm_mul_ps(_mm_add_ps(lo, hi), _mm_set1_ps(0.5f));
      PrimRef& r = refs[i++];
      _mm_store_ps(r.lo, lo);
      _mm_store_ps(r.hi, hi);
      _mm_store_ps(r.c, center);
      r.id = std::uint32_t(t);
    }
  });
  return refs;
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
