#pragma once
// Ray sets for the tracer tests, all from fixed seeds.
#include <quadvis/mesh.hpp>
#include <quadvis/ray.hpp>

#include <cstdint>
#include <random>
#include <vector>

namespace quadvis::test {

/// n rays with origins uniform in the mesh's bounding box grown by half its size on each side,
/// directions uniform on the sphere; every other ray is a segment (tfar finite, ending in the
/// same grown box), the rest unbounded.
std::vector<Ray> random_rays(const Mesh& mesh, std::size_t n, std::uint64_t seed);
/// Rays from random points far outside the mesh, aimed exactly at each vertex (and, when
/// `edges`, at each edge midpoint), unbounded — kept only where the ray line crosses the
/// surface there (it meets every incident face from the same side, not grazing a silhouette):
/// each of these must hit, whatever the mesh, or the tracer leaks through an edge or vertex.
std::vector<Ray> rays_at_vertices_and_edges(const Mesh& mesh, bool edges, std::uint64_t seed);
/// n rays from `inside` in uniformly random directions, unbounded.
std::vector<Ray> rays_from_point(Vec3f inside, std::size_t n, std::uint64_t seed);
/// per_vertex rays from every third vertex of the mesh, in random directions, with the vertex's
/// skip rule: what AO casts (a kernel must drop exactly the triangles around the origin).
std::vector<Ray> rays_from_vertices(const Mesh& mesh, std::size_t per_vertex, std::uint64_t seed);
/// A uniformly random unit vector.
Vec3f random_direction(std::uint64_t& state);
/// A uniform float in [0, 1).
float uniform(std::mt19937_64& rng);

}  // namespace quadvis::test
