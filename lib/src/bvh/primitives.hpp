#pragma once
// What both trees are built from: the mesh's non-degenerate triangles as boxes and centroids.

#include "bvh/build_binned_sah.hpp"

#include <quadvis/mesh.hpp>

#include <vector>

namespace quadvis::bvh {

struct Primitives {
  BigVector<Aabb> boxes;
  BigVector<Vec3f> centroids;
  BigVector<std::uint32_t> triangle;  ///< primitive → mesh triangle
};

/// Every triangle of nonzero area (zero-area triangles are never hit, so never stored).
Primitives gather_primitives(const Mesh& mesh);

/// Shape statistics of a binary tree (node_bytes/triangle_bytes left to the caller).
BvhStats binary_stats(const BinaryBvh& bvh);

}  // namespace quadvis::bvh
