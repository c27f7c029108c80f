#pragma once
// Collapse of the binary BVH into 4-wide nodes, and packing of the leaves into Tri4 blocks.

#include "bvh/build_binned_sah.hpp"
#include "bvh/wide_node.hpp"

#include <quadvis/mesh.hpp>

#include <span>
#include <vector>

namespace quadvis::bvh {

struct WideBvh4 {
  BigVector<WideNode4> nodes;  ///< depth-first order, nodes[0] the root; empty for an empty tree
  BigVector<Tri4> blocks;
};

/// Each wide node takes a binary node's two children and then, while it has fewer than four,
/// opens the inner child with the largest surface area (the one a ray is most likely to
/// enter, so replacing it by its children removes the most expected node visits: the greedy
/// SAH choice). Leaves of the binary tree become leaf slots with their triangles packed 4 to
/// a block. `prim_triangle[p]` is the mesh triangle of builder primitive p.
WideBvh4 collapse_to_wide(const BinaryBvh& bvh, std::span<const Vec3f> positions,
                          std::span<const Triangle> triangles, std::span<const std::uint32_t> prim_triangle);

}  // namespace quadvis::bvh
