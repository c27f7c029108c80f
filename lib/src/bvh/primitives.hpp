#pragma once
// What both trees are built from: the mesh's non-degenerate triangles as boxes and centroids.

#include "bvh/build_binned_sah.hpp"

#include <quadvis/mesh.hpp>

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

/// Shape statistics of a binary tree (node_bytes/triangle_bytes left to the caller).
BvhStats binary_stats(const BinaryBvh& bvh);

}  // namespace quadvis::bvh
