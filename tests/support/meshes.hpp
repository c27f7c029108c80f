#pragma once
// Small meshes built in test code.
#include <quadvis/mesh.hpp>

#include <cstdint>
#include <vector>

namespace quadvis::test {

/// A mesh from positions and triangles (each triangle its own polygon), diagnosed.
Mesh make_mesh(std::vector<Vec3f> positions, const std::vector<Triangle>& triangles);
/// n random triangles (edge length up to `size`/10) in the cube [0, size]³.
Mesh random_soup(std::size_t n, std::uint64_t seed, float size = 1.0f);

/// Surfaces that touch without sharing vertex indices, as in scenes assembled from separate
/// objects: the plane z = 0 ([0,1]², n×n quads) as two coincident layers in which every
/// triangle has vertices of its own, above the welded plane z = -1 ([-2,3]²). Vertices
/// [0, top_vertices) and triangles [0, top_triangles) are the two layers at z = 0.
struct SeamScene {
  Mesh mesh;
  std::uint32_t top_vertices = 0;
  std::uint32_t top_triangles = 0;
};
SeamScene seam_scene(unsigned n);

}  // namespace quadvis::test
