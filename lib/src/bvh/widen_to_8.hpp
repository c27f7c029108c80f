#pragma once
// The AVX2 single-ray kernels' 8-wide nodes, made from a quad-BVH's 4-wide ones.

#include "bvh/big_array.hpp"
#include "bvh/wide_node.hpp"

#include <span>

namespace quadvis::bvh {

/// Each 8-wide node takes a 4-wide node's children and then, while the children of one more
/// inner child (of two or more children) fit in the free slots, opens the inner child with the
/// largest surface area (the greedy SAH choice of collapse_to_wide, one level up); an opened child's children take its
/// slot, in their order. Leaf slots are copied as they are (same blocks, same block counts), so
/// a ray meets the same triangles in either tree. Depth-first order, the root first; no node
/// more than the quad-BVH has; empty for an empty tree.
BigVector<WideNode8> widen_to_8(std::span<const WideNode4> nodes);

/// The 4-wide nodes `nodes` were widened from, bit for bit, from what each WideNode8 records of
/// them (its owner and treelet_parent); an opened node's box is the union of its children's,
/// which it is in every tree collapse_to_wide makes (a node's box is the union of its triangles').
BigVector<WideNode4> narrow_to_4(std::span<const WideNode8> nodes);

}  // namespace quadvis::bvh
