#pragma once
// gather_primitives' records as plain arrays, for the tests that build over boxes and centroids
// (build_binned_sah's span overload) and check trees against them.

#include "bvh/primitives.hpp"

#include <quadvis/mesh.hpp>
#include <quadvis/vec3.hpp>

#include <cstdint>
#include <vector>

namespace quadvis::test {

struct PrimitiveArrays {
  std::vector<Aabb> boxes;
  std::vector<Vec3f> centroids;
  std::vector<std::uint32_t> triangle;  ///< primitive → mesh triangle
};

/// The mesh's primitives as gather_primitives makes them (record i: boxes[i], centroids[i]).
inline PrimitiveArrays primitive_arrays(const Mesh& mesh) {
  const bvh::Primitives p = bvh::gather_primitives(mesh);
  PrimitiveArrays a;
  for (std::size_t i = 0; i < p.refs.size(); ++i) {
    const bvh::PrimRef& r = p.refs[i];
    a.boxes.push_back({{r.lo[0], r.lo[1], r.lo[2]}, {r.hi[0], r.hi[1], r.hi[2]}});
    a.centroids.push_back({r.c[0], r.c[1], r.c[2]});
  }
  a.triangle.assign(p.triangle.begin(), p.triangle.end());
  return a;
}

}  // namespace quadvis::test
