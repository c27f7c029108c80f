#pragma once
// What both trees are built from: the mesh's non-degenerate triangles as boxes and centroids.

#include "bvh/build_binned_sah.hpp"

#include <quadvis/mesh.hpp>

#include <smmintrin.h>

#include <vector>

namespace quadvis::bvh {

struct Primitives {
  std::vector<Aabb> boxes;
  std::vector<Vec3f> centroids;
  std::vector<std::uint32_t> triangle;  ///< primitive → mesh triangle
};

/// Advises the whole 2 MiB pages inside [data, data + bytes) as transparent huge pages (Linux,
/// where THP is "madvise"; a no-op elsewhere): large arrays first touched in huge pages fault
/// once per 2 MiB instead of once per 4 KiB, which on a virtual machine costs several µs each.
void advise_huge_pages(void* data, std::size_t bytes);

/// Every triangle of nonzero area (zero-area triangles are never hit, so never stored).
Primitives gather_primitives(const Mesh& mesh);

/// A point in an SSE register (lane 3 zero), loaded without reading past the Vec3f: movq
/// through _mm_loadl_epi64, whose operand may have any alignment (Vec3f is 4-byte aligned;
/// _mm_load_sd dereferences a double*, which UBSan reports as misaligned).
inline __m128 load_point(const Vec3f& p) {
  const __m128 xy = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&p.x)));
  return _mm_insert_ps(xy, _mm_load_ss(&p.z), 0x20);
}

/// Shape statistics of a binary tree (node_bytes/triangle_bytes left to the caller).
BvhStats binary_stats(const BinaryBvh& bvh);

}  // namespace quadvis::bvh
