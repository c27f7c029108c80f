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

}  // namespace quadvis::test
