#pragma once
// gather_primitives' records as plain arrays, for the tests that build over boxes and centroids
// (build_binned_sah's span overload) and check trees against them.

#include "bvh/build_binned_sah.hpp"
#include "bvh/primitives.hpp"

#include <quadvis/mesh.hpp>
#include <quadvis/vec3.hpp>

#include <cstdint>
#include <vector>

namespace quadvis::test {

struct PrimitiveArrays {
  std::vector<Aabb> boxes;
  std::vector<Vec3f> centroids;
  std::vector<std::uint32_t> triangle;  ///< primitive → mesh triangle (the record's id)
};

/// The mesh's primitives as gather_primitives makes them (record i: boxes[i], centroids[i]).
inline PrimitiveArrays primitive_arrays(const Mesh& mesh) {
  const bvh::PrimRefs refs = bvh::gather_primitives(mesh);
  PrimitiveArrays a;
  for (std::size_t i = 0; i < refs.size(); ++i) {
    const bvh::PrimRef& r = refs[i];
    a.boxes.push_back({{r.lo[0], r.lo[1], r.lo[2]}, {r.hi[0], r.hi[1], r.hi[2]}});
    a.centroids.push_back({r.c[0], r.c[1], r.c[2]});
    a.triangle.push_back(r.id);
  }
  return a;
}

/// A tree built over `p`'s arrays (its prim_index: positions in them) with its prim_index made
/// the mesh's triangles, as collapse_to_wide takes it (and as the records' build gives it).
inline bvh::BinaryBvh with_mesh_triangles(bvh::BinaryBvh b, const PrimitiveArrays& p) {
  for (std::uint32_t& i : b.prim_index) i = p.triangle[i];
  return b;
}

}  // namespace quadvis::test
