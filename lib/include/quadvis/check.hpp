#pragma once
/// \file The oracle: a Tracer over CGAL's AABB_tree (Epick kernel), built from our own Mesh
/// so it sees bit-identical coordinates. Implemented in lib/src/check, the only place CGAL
/// types appear.

#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <memory>

namespace quadvis::check {

/// A tracer answering through CGAL's AABB_tree: `occluded` via do_intersect (exact
/// predicates; a ray when tfar is unlimited, a segment otherwise), `intersect` via
/// first_intersection with a skip functor for the self-intersection rule (ray.hpp).
/// Zero-area triangles are kept out of the tree. The mesh must outlive the tracer.
std::unique_ptr<Tracer> make_cgal_tracer(const Mesh& mesh);

}  // namespace quadvis::check
