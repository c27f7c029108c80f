#pragma once
// What both trees are built from: the mesh's non-degenerate triangles as the builder's records.

#include "bvh/build_binned_sah.hpp"

#include <quadvis/mesh.hpp>

#include <vector>

namespace quadvis::bvh {

/// Every triangle of nonzero area (zero-area triangles are never hit, so never stored), in mesh
/// order, as the builder's records (build_binned_sah(PrimRefs...), which consumes them), each with
/// its triangle's index as its id — so the tree's prim_index names mesh triangles: written once,
/// in parallel, where they will be partitioned.
PrimRefs gather_primitives(const Mesh& mesh);

/// Shape statistics of a binary tree (node_bytes/triangle_bytes left to the caller).
BvhStats binary_stats(const BinaryBvh& bvh);

}  // namespace quadvis::bvh
