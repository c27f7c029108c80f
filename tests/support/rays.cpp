#include "support/rays.hpp"

#include <cmath>
#include <random>
#include <map>

namespace quadvis::test {
float uniform(std::mt19937_64& rng) { return std::uniform_real_distribution<float>(0.0f, 1.0f)(rng); }

namespace {
Vec3f direction(std::mt19937_64& rng) {
  const float z = 2.0f * uniform(rng) - 1.0f, phi = 6.2831853f * uniform(rng);
  const float s = std::sqrt(std::fmax(0.0f, 1.0f - z * z));
  return {s * std::cos(phi), s * std::sin(phi), z};
}
}  // namespace

Vec3f random_direction(std::uint64_t& state) {
  std::mt19937_64 rng(state++);
  return direction(rng);
}

std::vector<Ray> rays_from_vertices(const Mesh& mesh, std::size_t per_vertex, std::uint64_t seed) {
  std::vector<Ray> rays;
  std::uint64_t state = seed;
  for (std::uint32_t v = 0; v < mesh.positions.size(); v += 3)
    for (std::size_t k = 0; k < per_vertex; ++k) {
      Ray r;
      r.origin = mesh.positions[v];
      r.dir = random_direction(state);
      r.skip_vertex = v;
      rays.push_back(r);
    }
  return rays;
}

std::vector<Ray> random_rays(const Mesh& mesh, std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Aabb b = bounds(mesh);
  const Vec3f lo = b.lo - b.extent() * 0.5f, size = b.extent() * 2.0f;
  auto point = [&] { return Vec3f{lo.x + size.x * uniform(rng), lo.y + size.y * uniform(rng), lo.z + size.z * uniform(rng)}; };
  std::vector<Ray> rays(n);
  for (std::size_t i = 0; i < n; ++i) {
    Ray& r = rays[i];
    r.origin = point();
    if (i % 2) {
      r.dir = point() - r.origin;
      r.tfar = 1.0f;
    } else {
      r.dir = direction(rng);
    }
  }
  return rays;
}

namespace {
Vec3d face_normal(const Mesh& mesh, const Triangle& t) {
  const Vec3d a = to_double(mesh.positions[t[0]]);
  return cross(to_double(mesh.positions[t[1]]) - a, to_double(mesh.positions[t[2]]) - a);
}
// True when direction d meets every listed face from the same side, clearly (cosine beyond
// 1e-3): the ray line then crosses the surface there instead of grazing a silhouette.
bool crosses(const Mesh& mesh, const std::vector<std::uint32_t>& faces, Vec3f d) {
  int sign = 0;
  const Vec3d dd = to_double(d);
  for (std::uint32_t f : faces) {
    const Vec3d n = face_normal(mesh, mesh.triangles[f]);
    const double c = dot(n, dd) / (length(n) * length(dd));
    if (!(std::fabs(c) > 1e-3)) return false;
    const int s = c > 0 ? 1 : -1;
    if (sign != 0 && s != sign) return false;
    sign = s;
  }
  return sign != 0;
}
}  // namespace

std::vector<Ray> rays_at_vertices_and_edges(const Mesh& mesh, bool edges, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Aabb b = bounds(mesh);
  const float radius = 2.0f * b.diagonal();
  std::vector<std::vector<std::uint32_t>> vertex_faces(mesh.positions.size());
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::uint32_t>> edge_faces;
  for (std::uint32_t f = 0; f < mesh.triangles.size(); ++f) {
    if (is_degenerate(mesh, f)) continue;
    const Triangle& t = mesh.triangles[f];
    for (int k = 0; k < 3; ++k) {
      vertex_faces[t[k]].push_back(f);
      if (edges) edge_faces[{std::min(t[k], t[(k + 1) % 3]), std::max(t[k], t[(k + 1) % 3])}].push_back(f);
    }
  }
  std::vector<Ray> rays;
  auto aim = [&](Vec3f target, const std::vector<std::uint32_t>& faces) {
    Ray r;
    r.origin = b.center() + direction(rng) * radius;
    r.dir = target - r.origin;
    if (crosses(mesh, faces, r.dir)) rays.push_back(r);
  };
  for (std::size_t v = 0; v < mesh.positions.size(); ++v)
    if (!vertex_faces[v].empty()) aim(mesh.positions[v], vertex_faces[v]);
  for (const auto& [e, faces] : edge_faces) aim((mesh.positions[e.first] + mesh.positions[e.second]) * 0.5f, faces);
  return rays;
}

std::vector<Ray> rays_from_point(Vec3f inside, std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Ray> rays(n);
  for (auto& r : rays) {
    r.origin = inside;
    r.dir = direction(rng);
  }
  return rays;
}

}  // namespace quadvis::test
