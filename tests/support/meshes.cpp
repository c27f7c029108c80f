#include "support/meshes.hpp"

#include <quadvis/scenes.hpp>

#include <random>

namespace quadvis::test {

Mesh make_mesh(std::vector<Vec3f> positions, const std::vector<Triangle>& triangles) {
  Mesh m;
  m.positions = std::move(positions);
  for (const Triangle& t : triangles) m.add_polygon(t.data(), 3);
  diagnose(m);
  return m;
}

Mesh random_soup(std::size_t n, std::uint64_t seed, float size) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, size), d(-size / 20, size / 20);
  std::vector<Vec3f> p;
  std::vector<Triangle> t;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f c{u(rng), u(rng), u(rng)};
    const auto base = std::uint32_t(p.size());
    for (int k = 0; k < 3; ++k) p.push_back(c + Vec3f{d(rng), d(rng), d(rng)});
    t.push_back({base, base + 1, base + 2});
  }
  return make_mesh(std::move(p), t);
}

SeamScene seam_scene(unsigned n) {
  const Mesh grid = scenes::grid_plane(n, 1.0f);
  std::vector<Vec3f> p;
  std::vector<Triangle> t;
  for (int layer = 0; layer < 2; ++layer)
    for (const Triangle& g : grid.triangles) {
      const auto base = std::uint32_t(p.size());
      for (int k = 0; k < 3; ++k) p.push_back(grid.positions[g[k]]);
      t.push_back({base, base + 1, base + 2});
    }
  SeamScene s;
  s.top_vertices = std::uint32_t(p.size());
  s.top_triangles = std::uint32_t(t.size());
  const auto base = std::uint32_t(p.size());
  for (const Vec3f& q : grid.positions) p.push_back({5.0f * q.x - 2.0f, 5.0f * q.y - 2.0f, -1.0f});
  for (const Triangle& g : grid.triangles) t.push_back({base + g[0], base + g[1], base + g[2]});
  s.mesh = make_mesh(std::move(p), t);
  return s;
}

}  // namespace quadvis::test
