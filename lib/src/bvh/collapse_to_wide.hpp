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
/// SAH choice). One limit overrules it: no leaf of the wide tree deeper than two levels below
/// the fewest the binary tree can be collapsed to (computed bottom up beforehand); a slot whose
/// subtree could no longer fit under that is opened first. By area alone the deep, unbalanced
/// subtrees of the interior scenes collapsed one wide level per binary level: the living room's
/// tree was 15 levels deep where 10 are possible, 12 with the limit, for nodes and blocks
/// visited per ray within -1.1% to +0.7% of before on the AO and LOS rays of ten meshes (the
/// five scanned meshes' trees unchanged: the limit binds only in thin deep subtrees).
/// Leaves of the binary tree become leaf slots with their triangles packed 4 to a block.
/// The tree's prim_index names mesh triangles (as gather_primitives' records make it).
WideBvh4 collapse_to_wide(const BinaryBvh& bvh, std::span<const Vec3f> positions, std::span<const Triangle> triangles);

}  // namespace quadvis::bvh
