// The analytic scenes: meshes built in code whose visibility answers are known in closed form
// (see scenes.hpp and data/README.md). Core layer: plain arrays, no OpenMesh, VTK or CGAL.
#include <quadvis/scenes.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace quadvis::scenes {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

void require(bool ok, const char* scene, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("scenes::") + scene + ": " + what);
}

/// Vertex indices are 32-bit: refuse sizes whose counts would not fit, before allocating.
void require_fits(double count, const char* scene) {
  require(count < static_cast<double>(std::numeric_limits<std::uint32_t>::max()), scene,
          "too many vertices or triangles for 32-bit indices");
}

Vec3f to_float(double x, double y, double z) {
  return {static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)};
}

/// Mesh::add_polygon for a brace list: the fan split from the first vertex, the split the
/// importers make, so a scene written to a file and read back traces the very same triangles.
void append_polygon(Mesh& mesh, std::initializer_list<std::uint32_t> ids) {
  mesh.add_polygon(ids.begin(), ids.size());
}

/// Every scene ends here: the diagnostics describe the mesh as built (closed, boundary, ...).
Mesh diagnosed(Mesh mesh) {
  diagnose(mesh);
  return mesh;
}

using LatticePoint = std::array<int, 3>;

/// Surfaces made of unit squares of an integer lattice, scaled by `extent / divisions`.
/// Every vertex is looked up by its lattice point, so patches that meet along a seam share
/// their vertices there (no duplicated positions, no cracks), whichever patch came first.
class LatticeSurface {
public:
  LatticeSurface(double extent, int divisions) : extent_(extent), divisions_(divisions) {}

  std::uint32_t vertex(LatticePoint p) {
    const auto [it, added] = index_.try_emplace(p, static_cast<std::uint32_t>(mesh_.positions.size()));
    if (added) mesh_.positions.push_back(to_float(coordinate(p[0]), coordinate(p[1]), coordinate(p[2])));
    return it->second;
  }

  /// The unit square with corner `c` spanned by lattice directions u and v, wound so that its
  /// normal is u × v.
  void add_square(LatticePoint c, LatticePoint u, LatticePoint v) {
    const auto at = [&](int a, int b) {
      return vertex({c[0] + a * u[0] + b * v[0], c[1] + a * u[1] + b * v[1], c[2] + a * u[2] + b * v[2]});
    };
    append_polygon(mesh_, {at(0, 0), at(1, 0), at(1, 1), at(0, 1)});
  }

  /// nu × nv unit squares from `origin` along u and v, normal u × v.
  void add_patch(LatticePoint origin, LatticePoint u, LatticePoint v, int nu, int nv) {
    for (int b = 0; b < nv; ++b)
      for (int a = 0; a < nu; ++a)
        add_square({origin[0] + a * u[0] + b * v[0], origin[1] + a * u[1] + b * v[1],
                    origin[2] + a * u[2] + b * v[2]},
                   u, v);
  }

  Mesh take() { return diagnosed(std::move(mesh_)); }

private:
  // i·extent/divisions in double: exact at i = divisions, so the far side lands on `extent`.
  double coordinate(int i) const { return static_cast<double>(i) * extent_ / static_cast<double>(divisions_); }

  double extent_;
  int divisions_;
  Mesh mesh_;
  std::map<LatticePoint, std::uint32_t> index_;
};

constexpr LatticePoint kX{1, 0, 0}, kY{0, 1, 0}, kZ{0, 0, 1};

/// The 12 vertices (0, ±1, ±φ) and cyclic permutations; faces are the 20 triples at mutual
/// distance 2 (the edge length), found rather than typed in, and wound outward by testing
/// against the centre, which is inside because the solid is convex around the origin.
void icosahedron(std::vector<Vec3d>& vertices, std::vector<Triangle>& faces) {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  for (const double a : {-1.0, 1.0})
    for (const double b : {-phi, phi}) {
      vertices.push_back({0.0, a, b});
      vertices.push_back({a, b, 0.0});
      vertices.push_back({b, 0.0, a});
    }
  const auto is_edge = [&](std::size_t i, std::size_t j) {
    const Vec3d d = vertices[i] - vertices[j];
    return std::abs(dot(d, d) - 4.0) < 1e-9;
  };
  const std::size_t n = vertices.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      for (std::size_t k = j + 1; k < n; ++k) {
        if (!is_edge(i, j) || !is_edge(j, k) || !is_edge(i, k)) continue;
        const Vec3d a = vertices[i], b = vertices[j], c = vertices[k];
        const bool outward = dot(cross(b - a, c - a), a + b + c) > 0.0;
        faces.push_back(outward ? Triangle{std::uint32_t(i), std::uint32_t(j), std::uint32_t(k)}
                                : Triangle{std::uint32_t(i), std::uint32_t(k), std::uint32_t(j)});
      }
  for (Vec3d& v : vertices) v = v * (1.0 / length(v));
}

}  // namespace

Mesh grid_plane(unsigned n, float size) {
  require(n >= 1, "grid_plane", "n must be at least 1");
  require(std::isfinite(size) && size > 0.0f, "grid_plane", "size must be positive");
  require_fits(double(n + 1) * double(n + 1) + 2.0 * double(n) * double(n), "grid_plane");
  Mesh mesh;
  const std::uint32_t row = n + 1;
  mesh.positions.reserve(std::size_t(row) * row);
  for (std::uint32_t j = 0; j <= n; ++j)
    for (std::uint32_t i = 0; i <= n; ++i)
      mesh.positions.push_back(to_float(double(i) * size / n, double(j) * size / n, 0.0));
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t v = j * row + i;
      append_polygon(mesh, {v, v + 1, v + row + 1, v + row});  // counter-clockwise seen from +z
    }
  return diagnosed(std::move(mesh));
}

Mesh torus(float R, float r, unsigned nu, unsigned nv) {
  require(nu >= 3 && nv >= 3, "torus", "nu and nv must be at least 3");
  require(std::isfinite(R) && std::isfinite(r) && r > 0.0f && R > r, "torus",
          "radii must satisfy R > r > 0 (else the surface intersects itself)");
  require_fits(3.0 * double(nu) * double(nv), "torus");
  Mesh mesh;
  mesh.positions.reserve(std::size_t(nu) * nv);
  for (unsigned i = 0; i < nu; ++i) {
    const double u = kTwoPi * i / nu;
    for (unsigned j = 0; j < nv; ++j) {
      const double v = kTwoPi * j / nv;
      const double rho = R + r * std::cos(v);
      mesh.positions.push_back(to_float(rho * std::cos(u), rho * std::sin(u), r * std::sin(v)));
    }
  }
  // Indices wrap around in both directions, so the seams share vertices and the torus is
  // closed. ∂p/∂u × ∂p/∂v points away from the tube's centre line: u, then v, is outward.
  const auto at = [&](unsigned i, unsigned j) { return std::uint32_t((i % nu) * nv + (j % nv)); };
  for (unsigned i = 0; i < nu; ++i)
    for (unsigned j = 0; j < nv; ++j) append_polygon(mesh, {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
  return diagnosed(std::move(mesh));
}

Mesh icosphere(unsigned levels, float r) {
  require(levels <= 10, "icosphere", "at most 10 subdivisions (10 million vertices)");
  require(std::isfinite(r) && r > 0.0f, "icosphere", "radius must be positive");
  std::vector<Vec3d> vertices;
  std::vector<Triangle> faces;
  icosahedron(vertices, faces);
  for (unsigned level = 0; level < levels; ++level) {
    // One midpoint per edge, shared by the edge's two triangles: keyed by the sorted pair.
    std::unordered_map<std::uint64_t, std::uint32_t> midpoint;
    const auto middle = [&](std::uint32_t a, std::uint32_t b) {
      const std::uint64_t key = a < b ? (std::uint64_t(a) << 32 | b) : (std::uint64_t(b) << 32 | a);
      const auto [it, added] = midpoint.try_emplace(key, static_cast<std::uint32_t>(vertices.size()));
      if (added) {
        const Vec3d m = vertices[a] + vertices[b];
        vertices.push_back(m * (1.0 / length(m)));
      }
      return it->second;
    };
    std::vector<Triangle> finer;
    finer.reserve(faces.size() * 4);
    for (const auto& [a, b, c] : faces) {
      const std::uint32_t ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
      // The four children keep the parent's winding.
      finer.push_back({a, ab, ca});
      finer.push_back({ab, b, bc});
      finer.push_back({ca, bc, c});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }
  Mesh mesh;
  mesh.positions.reserve(vertices.size());
  for (const Vec3d& v : vertices) mesh.positions.push_back(to_float(v.x * r, v.y * r, v.z * r));
  for (const auto& [a, b, c] : faces) append_polygon(mesh, {a, b, c});
  return diagnosed(std::move(mesh));
}

Mesh open_box(unsigned n) {
  require(n >= 1 && n <= 10000, "open_box", "n must be between 1 and 10000");
  const int m = static_cast<int>(n);
  LatticeSurface box(1.0, m);
  box.add_patch({0, 0, 0}, kX, kY, m, m);  // bottom z = 0, normal +z
  box.add_patch({0, 0, 0}, kY, kZ, m, m);  // x = 0, normal +x
  box.add_patch({m, 0, 0}, kZ, kY, m, m);  // x = 1, normal -x
  box.add_patch({0, 0, 0}, kZ, kX, m, m);  // y = 0, normal +y
  box.add_patch({0, m, 0}, kX, kZ, m, m);  // y = 1, normal -y
  return box.take();
}

Mesh floor_with_wall(unsigned n) {
  require(n >= 1 && n <= 10000, "floor_with_wall", "n must be between 1 and 10000");
  const int m = static_cast<int>(n);
  LatticeSurface scene(1.0, m);
  scene.add_patch({-m, 0, 0}, kX, kY, 2 * m, m);  // floor [-1,1]×[0,1], normal +z
  scene.add_patch({0, 0, 0}, kY, kZ, m, m);       // wall x = 0, normal +x; its foot is shared
  return scene.take();
}

Mesh well(float r, float h, unsigned segments) {
  require(segments >= 3, "well", "segments must be at least 3");
  require(std::isfinite(r) && std::isfinite(h) && r > 0.0f && h > 0.0f, "well", "r and h must be positive");
  // Wall and ground rings spaced like the segments, so the quads are roughly square.
  const double spacing = kTwoPi * r / segments;
  const double wall_rings_d = std::ceil(h / spacing);
  require_fits(double(segments) * (wall_rings_d + double(segments)), "well");
  const unsigned wall_rings = std::max(1u, static_cast<unsigned>(wall_rings_d));
  const unsigned ground_rings = std::max(1u, static_cast<unsigned>(std::ceil(segments / kTwoPi)));

  std::vector<double> cosines(segments), sines(segments);
  for (unsigned j = 0; j < segments; ++j) {
    cosines[j] = std::cos(kTwoPi * j / segments);
    sines[j] = std::sin(kTwoPi * j / segments);
  }
  Mesh mesh;
  mesh.positions.push_back({0.0f, 0.0f, 0.0f});  // vertex 0: the centre of the bottom
  const auto add_ring = [&](double radius, double z) {
    const auto first = static_cast<std::uint32_t>(mesh.positions.size());
    for (unsigned j = 0; j < segments; ++j)
      mesh.positions.push_back(to_float(radius * cosines[j], radius * sines[j], z));
    return first;
  };
  // Ring k of the wall at z = h·k/wall_rings; ring 0 is the bottom's rim, the last the top rim.
  std::vector<std::uint32_t> rings;
  for (unsigned k = 0; k <= wall_rings; ++k)
    rings.push_back(add_ring(r, k == wall_rings ? double(h) : double(h) * k / wall_rings));
  for (unsigned k = 1; k <= ground_rings; ++k)
    rings.push_back(add_ring(double(r) + double(r) * k / ground_rings, h));

  const auto at = [&](std::size_t ring, unsigned j) { return rings[ring] + (j % segments); };
  for (unsigned j = 0; j < segments; ++j) append_polygon(mesh, {0, at(0, j), at(0, j + 1)});  // bottom, +z
  for (unsigned k = 0; k < wall_rings; ++k)  // up, then around: the normal points to the axis
    for (unsigned j = 0; j < segments; ++j)
      append_polygon(mesh, {at(k, j), at(k + 1, j), at(k + 1, j + 1), at(k, j + 1)});
  for (std::size_t k = wall_rings; k + 1 < rings.size(); ++k)  // outward, then around: +z
    for (unsigned j = 0; j < segments; ++j)
      append_polygon(mesh, {at(k, j), at(k + 1, j), at(k + 1, j + 1), at(k, j + 1)});
  return diagnosed(std::move(mesh));
}

Mesh city_block(unsigned k, float size, unsigned n) {
  require(k >= 1, "city_block", "k must be at least 1");
  require(n >= 3 * k && n <= 10000, "city_block", "n must be at least 3k (a street, a box, a street) and at most 10000");
  require(std::isfinite(size) && size > 0.0f, "city_block", "size must be positive");
  const int cells = static_cast<int>(n);
  const int blocks = static_cast<int>(k);
  LatticeSurface city(size, cells);
  std::vector<bool> built(std::size_t(n) * n, false);  // ground cells covered by a box

  const int district = cells / blocks;  // the narrowest district, for the heights
  for (int bj = 0; bj < blocks; ++bj)
    for (int bi = 0; bi < blocks; ++bi) {
      // District [lo, hi) in cells; the box leaves one cell of street on each side.
      const int x0 = bi * cells / blocks + 1, x1 = (bi + 1) * cells / blocks - 1;
      const int y0 = bj * cells / blocks + 1, y1 = (bj + 1) * cells / blocks - 1;
      const int height = 1 + (7 * bi + 3 * bj + 2 * bi * bj) % (2 * district);
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) built[std::size_t(y) * n + std::size_t(x)] = true;
      // Walls outward, top up; they share the ground's vertices along the foot, so ground
      // and boxes make one surface without cracks (the ground under a box is left out).
      city.add_patch({x0, y0, height}, kX, kY, x1 - x0, y1 - y0);  // top, +z
      city.add_patch({x0, y0, 0}, kX, kZ, x1 - x0, height);        // y = y0, -y
      city.add_patch({x0, y1, 0}, kZ, kX, height, x1 - x0);        // y = y1, +y
      city.add_patch({x0, y0, 0}, kZ, kY, height, y1 - y0);        // x = x0, -x
      city.add_patch({x1, y0, 0}, kY, kZ, y1 - y0, height);        // x = x1, +x
    }
  for (int y = 0; y < cells; ++y)
    for (int x = 0; x < cells; ++x)
      if (!built[std::size_t(y) * n + std::size_t(x)]) city.add_square({x, y, 0}, kX, kY);
  return city.take();
}

Mesh subdivide(const Mesh& mesh, unsigned levels) {
  require(levels <= 15 && (double(mesh.triangles.size()) * std::pow(4.0, levels) < 2147483648.0), "subdivide",
          "the result would have 2^31 triangles or more");
  std::vector<Vec3f> positions = mesh.positions;
  std::vector<Triangle> triangles = mesh.triangles;
  for (unsigned level = 0; level < levels; ++level) {
    // Edges numbered by sorting (lower, higher) vertex pairs: deterministic, no hash table.
    std::vector<std::pair<std::uint64_t, std::uint32_t>> edges;  // key, slot = 3·triangle + side
    edges.reserve(3 * triangles.size());
    for (std::uint32_t t = 0; t < triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = triangles[t][k], b = triangles[t][(k + 1) % 3];
        edges.push_back({(std::uint64_t(std::min(a, b)) << 32) | std::max(a, b), 3 * t + k});
      }
    std::sort(edges.begin(), edges.end());
    std::vector<std::uint32_t> midpoint(edges.size());
    for (std::size_t i = 0; i < edges.size();) {
      const std::uint64_t key = edges[i].first;
      const auto a = std::uint32_t(key >> 32), b = std::uint32_t(key);
      const auto m = std::uint32_t(positions.size());
      positions.push_back((positions[a] + positions[b]) * 0.5f);
      for (; i < edges.size() && edges[i].first == key; ++i) midpoint[edges[i].second] = m;
    }
    std::vector<Triangle> finer;
    finer.reserve(4 * triangles.size());
    for (std::uint32_t t = 0; t < triangles.size(); ++t) {
      const Triangle& v = triangles[t];
      const std::uint32_t m0 = midpoint[3 * t], m1 = midpoint[3 * t + 1], m2 = midpoint[3 * t + 2];
      finer.push_back({v[0], m0, m2});
      finer.push_back({m0, v[1], m1});
      finer.push_back({m2, m1, v[2]});
      finer.push_back({m0, m1, m2});
    }
    triangles = std::move(finer);
  }
  Mesh out;
  out.positions = std::move(positions);
  for (const Triangle& t : triangles) out.add_polygon(t.data(), 3);
  return diagnosed(std::move(out));
}

void transform(Mesh& mesh, float scale, Vec3f offset) {
  require(std::isfinite(scale) && scale > 0.0f, "transform", "scale must be positive (a negative one turns the mesh inside out)");
  require(is_finite(offset), "transform", "offset must be finite");
  for (Vec3f& p : mesh.positions) p = p * scale + offset;
}

}  // namespace quadvis::scenes
