#pragma once
// Scenes and segment sets shared by the line-of-sight and visibility tests.
#include "support/meshes.hpp"

#include <quadvis/los.hpp>
#include <quadvis/mesh.hpp>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace quadvis::test {

/// The square wall x = 0, y and z in [-1, 1]: triangle 0 is its z ≤ y half, triangle 1 the other.
inline Mesh wall() {
  return make_mesh({{0, -1, -1}, {0, 1, -1}, {0, 1, 1}, {0, -1, 1}}, {{0, 1, 2}, {0, 2, 3}});
}

/// The wall x = 0 over y, z in [0, 3], of 3×3 unit cells with the middle one, [1, 2]², left out:
/// a window.
inline Mesh wall_with_window() {
  std::vector<Vec3f> p;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) p.push_back({0.0f, float(i), float(j)});
  std::vector<Triangle> t;
  for (std::uint32_t j = 0; j < 3; ++j)
    for (std::uint32_t i = 0; i < 3; ++i) {
      if (i == 1 && j == 1) continue;
      const std::uint32_t a = j * 4 + i, b = a + 1, c = a + 5, d = a + 4;
      t.push_back({a, b, c});
      t.push_back({a, c, d});
    }
  return make_mesh(std::move(p), t);
}

/// n segments of three kinds in turn, from a fixed seed: both ends uniform in the mesh's bounding
/// box grown by half its size each side; from such a point to a vertex of the mesh (an end exactly
/// on the surface); from a point inside a triangle (barycentric, rounded to float) to such a point.
inline std::vector<Segment> random_segments(const Mesh& mesh, std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Aabb b = bounds(mesh);
  const Vec3f lo = b.lo - b.extent() * 0.5f, size = b.extent() * 2.0f;
  const auto point = [&] { return Vec3f{lo.x + size.x * u(rng), lo.y + size.y * u(rng), lo.z + size.z * u(rng)}; };
  std::uniform_int_distribution<std::size_t> vertex(0, mesh.vertex_count() - 1), triangle(0, mesh.triangle_count() - 1);
  std::vector<Segment> s(n);
  for (std::size_t i = 0; i < n; ++i) {
    switch (i % 3) {
      case 0: s[i] = {point(), point()}; break;
      case 1: s[i] = {point(), mesh.positions[vertex(rng)]}; break;
      default: {
        const Triangle& t = mesh.triangles[triangle(rng)];
        float r1 = u(rng), r2 = u(rng);
        if (r1 + r2 > 1) r1 = 1 - r1, r2 = 1 - r2;
        const Vec3d a = to_double(mesh.positions[t[0]]), e1 = to_double(mesh.positions[t[1]]) - a,
                    e2 = to_double(mesh.positions[t[2]]) - a;
        const Vec3d x = a + e1 * r1 + e2 * r2;
        s[i] = {{float(x.x), float(x.y), float(x.z)}, point()};
      }
    }
  }
  return s;
}

/// Random points uniform in the box [lo, hi].
inline std::vector<Vec3f> random_points(std::size_t n, Vec3f lo, Vec3f hi, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vec3f> p(n);
  for (Vec3f& x : p) x = {lo.x + (hi.x - lo.x) * u(rng), lo.y + (hi.y - lo.y) * u(rng), lo.z + (hi.z - lo.z) * u(rng)};
  return p;
}

}  // namespace quadvis::test
