// The analytic scenes: their counts, their topology (closed where they should be, no cracks,
// no duplicated seam vertices) and their winding, checked from the arrays alone.
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <set>
#include <stdexcept>
#include <tuple>
#include <utility>
#include <vector>

namespace quadvis::scenes {
namespace {

using Edge = std::pair<std::uint32_t, std::uint32_t>;

struct EdgeUse {
  std::map<Edge, int> directed;    // (a, b) as the triangles traverse them
  std::map<Edge, int> undirected;  // (min, max)
};

EdgeUse edge_use(const Mesh& mesh) {
  EdgeUse use;
  for (const Triangle& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      ++use.directed[{a, b}];
      ++use.undirected[{std::min(a, b), std::max(a, b)}];
    }
  return use;
}

std::size_t count_edges_used(const EdgeUse& use, int times) {
  return static_cast<std::size_t>(
      std::count_if(use.undirected.begin(), use.undirected.end(), [&](const auto& e) { return e.second == times; }));
}

/// Every undirected edge in exactly two triangles, every directed edge in one: closed,
/// manifold along edges and consistently wound.
void expect_closed_and_consistent(const Mesh& mesh) {
  const EdgeUse use = edge_use(mesh);
  for (const auto& [edge, n] : use.undirected) {
    ASSERT_EQ(n, 2) << "edge " << edge.first << "-" << edge.second;
  }
  for (const auto& [edge, n] : use.directed) {
    ASSERT_EQ(n, 1) << "directed edge " << edge.first << "->" << edge.second << " (inconsistent winding)";
  }
}

/// For surfaces with a boundary: no directed edge twice (consistent winding), no edge in more
/// than two triangles unless `non_manifold` says how many may be (three, where a wall stands on
/// a floor; one direction of such an edge is necessarily used twice, so they are not checked).
void expect_consistent(const Mesh& mesh, std::size_t non_manifold = 0) {
  const EdgeUse use = edge_use(mesh);
  for (const auto& [edge, n] : use.directed) {
    if (use.undirected.at({std::min(edge.first, edge.second), std::max(edge.first, edge.second)}) > 2) continue;
    ASSERT_EQ(n, 1) << "directed edge " << edge.first << "->" << edge.second;
  }
  EXPECT_EQ(count_edges_used(use, 3), non_manifold);
  EXPECT_EQ(use.undirected.size(), count_edges_used(use, 1) + count_edges_used(use, 2) + count_edges_used(use, 3));
}

/// V − E + F over the triangles: 2 for a sphere, 0 for a torus, 1 for a disc.
long euler_characteristic(const Mesh& mesh) {
  return static_cast<long>(mesh.vertex_count()) - static_cast<long>(edge_use(mesh).undirected.size()) +
         static_cast<long>(mesh.triangle_count());
}

/// Σ a·(b×c)/6: the enclosed volume, positive when the winding is outward.
double signed_volume(const Mesh& mesh) {
  double v = 0;
  for (const Triangle& t : mesh.triangles) {
    const Vec3d a = to_double(mesh.positions[t[0]]), b = to_double(mesh.positions[t[1]]), c = to_double(mesh.positions[t[2]]);
    v += dot(a, cross(b, c)) / 6.0;
  }
  return v;
}

Vec3d normal_of(const Mesh& mesh, const Triangle& t) {
  const Vec3d a = to_double(mesh.positions[t[0]]), b = to_double(mesh.positions[t[1]]), c = to_double(mesh.positions[t[2]]);
  return cross(b - a, c - a);
}

Vec3d centroid_of(const Mesh& mesh, const Triangle& t) {
  return (to_double(mesh.positions[t[0]]) + to_double(mesh.positions[t[1]]) + to_double(mesh.positions[t[2]])) * (1.0 / 3.0);
}

/// The Mesh invariants of mesh.hpp, plus what every scene promises: the triangles are the fan
/// split of the polygons, nothing is degenerate, no position appears twice, every vertex is used.
void expect_well_formed(const Mesh& mesh) {
  ASSERT_FALSE(mesh.triangles.empty());
  ASSERT_EQ(mesh.triangle_polygon.size(), mesh.triangles.size());
  ASSERT_EQ(mesh.polygon_offsets.front(), 0u);
  ASSERT_EQ(mesh.polygon_offsets.back(), mesh.polygon_indices.size());
  std::size_t t = 0;
  for (std::size_t k = 0; k < mesh.polygon_count(); ++k) {
    const std::uint32_t* p = mesh.polygon_indices.data() + mesh.polygon_offsets[k];
    const std::size_t n = mesh.polygon_offsets[k + 1] - mesh.polygon_offsets[k];
    ASSERT_GE(n, 3u);
    for (std::size_t i = 1; i + 1 < n; ++i, ++t) {
      ASSERT_LT(t, mesh.triangles.size());
      EXPECT_EQ(mesh.triangles[t], (Triangle{p[0], p[i], p[i + 1]})) << "polygon " << k;
      EXPECT_EQ(mesh.triangle_polygon[t], k);
    }
  }
  EXPECT_EQ(t, mesh.triangles.size());
  std::vector<bool> used(mesh.vertex_count(), false);
  for (const Triangle& tri : mesh.triangles) {
    for (const std::uint32_t v : tri) {
      ASSERT_LT(v, mesh.vertex_count());
      used[v] = true;
    }
    EXPECT_GT(length(normal_of(mesh, tri)), 0.0) << "degenerate triangle";
  }
  EXPECT_EQ(std::count(used.begin(), used.end(), false), 0) << "unused vertices";
  std::set<std::tuple<float, float, float>> distinct;
  for (const Vec3f& p : mesh.positions) {
    EXPECT_TRUE(is_finite(p));
    distinct.insert({p.x, p.y, p.z});
  }
  EXPECT_EQ(distinct.size(), mesh.vertex_count()) << "a position appears twice: a seam is not shared";
  EXPECT_TRUE(mesh.normals.empty());

  // The scene comes diagnosed, and diagnose() agrees with the edge count made here.
  const EdgeUse use = edge_use(mesh);
  const MeshDiagnostics& d = mesh.diagnostics;
  EXPECT_EQ(d.boundary_edges, count_edges_used(use, 1));
  EXPECT_EQ(d.non_manifold_edges, count_edges_used(use, 3));
  EXPECT_EQ(d.degenerate_triangles, 0u);
  EXPECT_EQ(d.duplicate_faces, 0u);
  EXPECT_EQ(d.repeated_index_faces, 0u);
  EXPECT_EQ(d.unreferenced_vertices, 0u);
  EXPECT_EQ(d.components, 1u);
  EXPECT_EQ(d.halfedge_rejected_faces, 0u);
}

bool same_mesh(const Mesh& a, const Mesh& b) {
  return a.positions == b.positions && a.triangles == b.triangles && a.polygon_offsets == b.polygon_offsets &&
         a.polygon_indices == b.polygon_indices;
}

TEST(SceneGridPlane, HasTheDocumentedCountsExactCornersAndUpwardNormals) {
  const unsigned n = 7;
  const Mesh mesh = grid_plane(n, 3.0f);
  expect_well_formed(mesh);
  EXPECT_EQ(mesh.vertex_count(), (n + 1) * (n + 1));
  EXPECT_EQ(mesh.triangle_count(), 2 * n * n);
  EXPECT_EQ(mesh.polygon_count(), n * n);
  for (const Triangle& t : mesh.triangles) {
    const Vec3d nrm = normal_of(mesh, t);
    EXPECT_GT(nrm.z, 0.0);
    EXPECT_EQ(nrm.x, 0.0);
    EXPECT_EQ(nrm.y, 0.0);
  }
  for (const Vec3f& p : mesh.positions) EXPECT_EQ(p.z, 0.0f);
  EXPECT_EQ(mesh.positions.back(), (Vec3f{3.0f, 3.0f, 0.0f})) << "the far corner lands exactly on size";
  expect_consistent(mesh);
  EXPECT_EQ(count_edges_used(edge_use(mesh), 1), 4 * n) << "boundary: the square's outline";
  EXPECT_EQ(euler_characteristic(mesh), 1);
}

TEST(SceneTorus, IsClosedConsistentlyOutwardWithTheTorusTopology) {
  const float R = 1.0f, r = 0.3f;
  const unsigned nu = 24, nv = 12;
  const Mesh mesh = torus(R, r, nu, nv);
  expect_well_formed(mesh);
  EXPECT_EQ(mesh.vertex_count(), nu * nv);
  EXPECT_EQ(mesh.triangle_count(), 2 * nu * nv);
  expect_closed_and_consistent(mesh);
  EXPECT_TRUE(mesh.diagnostics.closed());
  EXPECT_EQ(euler_characteristic(mesh), 0);
  const double analytic = 2.0 * std::numbers::pi * std::numbers::pi * R * r * r;
  const double volume = signed_volume(mesh);
  EXPECT_GT(volume, 0.0) << "outward winding";
  // The polyhedron is inscribed in the torus: a little smaller (6% for this 24×12 one).
  EXPECT_LT(volume, analytic);
  EXPECT_GT(volume, 0.9 * analytic);
  for (const Vec3f& p : mesh.positions) {
    const double rho = std::hypot(double(p.x), double(p.y));
    EXPECT_NEAR(std::hypot(rho - R, double(p.z)), r, 1e-6) << "on the tube";
  }
  for (const Triangle& t : mesh.triangles) {  // every face looks away from the tube's centre line
    const Vec3d c = centroid_of(mesh, t);
    const double rho = std::hypot(c.x, c.y);
    const Vec3d axis_point{c.x * R / rho, c.y * R / rho, 0.0};
    EXPECT_GT(dot(normal_of(mesh, t), c - axis_point), 0.0);
  }
}

TEST(SceneIcosphere, HasTheSubdivisionCountsAndIsClosedOutwardOnTheSphere) {
  for (unsigned levels = 0; levels <= 3; ++levels) {
    SCOPED_TRACE(levels);
    const float r = 2.5f;
    const Mesh mesh = icosphere(levels, r);
    expect_well_formed(mesh);
    const unsigned faces = 20u << (2 * levels);
    EXPECT_EQ(mesh.triangle_count(), faces);
    EXPECT_EQ(mesh.polygon_count(), faces);
    EXPECT_EQ(mesh.vertex_count(), faces / 2 + 2);
    expect_closed_and_consistent(mesh);
    EXPECT_TRUE(mesh.diagnostics.closed());
    EXPECT_EQ(euler_characteristic(mesh), 2);
    for (const Vec3f& p : mesh.positions) EXPECT_NEAR(length(to_double(p)), r, 2e-6);
    for (const Triangle& t : mesh.triangles) EXPECT_GT(dot(normal_of(mesh, t), centroid_of(mesh, t)), 0.0);
    const double ball = 4.0 / 3.0 * std::numbers::pi * r * r * r;
    EXPECT_GT(signed_volume(mesh), 0.0);
    EXPECT_LT(signed_volume(mesh), ball) << "inscribed polyhedron";
    if (levels == 3) {
      EXPECT_NEAR(signed_volume(mesh) / ball, 1.0, 0.01);
    }
  }
}

TEST(SceneOpenBox, HasFiveSharedSidesWithInwardNormalsAndAnOpenTop) {
  const unsigned n = 5;
  const Mesh mesh = open_box(n);
  expect_well_formed(mesh);
  EXPECT_EQ(mesh.vertex_count(), 5 * n * n + 2 * n + 1);
  EXPECT_EQ(mesh.triangle_count(), 10 * n * n);
  EXPECT_EQ(mesh.polygon_count(), 5 * n * n);
  expect_consistent(mesh);
  const EdgeUse use = edge_use(mesh);
  EXPECT_EQ(count_edges_used(use, 1), 4 * n) << "the only boundary is the rim of the missing top";
  for (const auto& [edge, k] : use.undirected)
    if (k == 1) {
      EXPECT_EQ(mesh.positions[edge.first].z, 1.0f);
      EXPECT_EQ(mesh.positions[edge.second].z, 1.0f);
    }
  EXPECT_EQ(euler_characteristic(mesh), 1);
  const Vec3d centre{0.5, 0.5, 0.5};
  for (const Triangle& t : mesh.triangles) {
    EXPECT_GT(dot(normal_of(mesh, t), centre - centroid_of(mesh, t)), 0.0) << "normals point into the box";
    EXPECT_LT(centroid_of(mesh, t).z, 1.0) << "no top face";
  }
  for (const Vec3f& p : mesh.positions)
    for (int c = 0; c < 3; ++c) EXPECT_TRUE(p[c] >= 0.0f && p[c] <= 1.0f);
}

TEST(SceneFloorWithWall, FloorFacesUpWallFacesPlusXAndTheyShareTheFoot) {
  const unsigned n = 4;
  const Mesh mesh = floor_with_wall(n);
  expect_well_formed(mesh);
  EXPECT_EQ(mesh.vertex_count(), (2 * n + 1) * (n + 1) + n * (n + 1));
  EXPECT_EQ(mesh.triangle_count(), 2 * (2 * n * n + n * n));
  std::size_t floor = 0, wall = 0;
  for (const Triangle& t : mesh.triangles) {
    const Vec3d nrm = normal_of(mesh, t);
    if (centroid_of(mesh, t).z == 0.0) {
      ++floor;
      EXPECT_GT(nrm.z, 0.0);
      EXPECT_EQ(nrm.x, 0.0);
    } else {
      ++wall;
      EXPECT_GT(nrm.x, 0.0);
      EXPECT_EQ(nrm.z, 0.0);
      EXPECT_EQ(centroid_of(mesh, t).x, 0.0);
    }
  }
  EXPECT_EQ(floor, 4 * n * n);
  EXPECT_EQ(wall, 2 * n * n);
  // The foot's n edges carry two floor triangles and one wall triangle: shared, so no crack.
  expect_consistent(mesh, n);
  EXPECT_EQ(mesh.diagnostics.non_manifold_edges, n);
  EXPECT_EQ(mesh.diagnostics.boundary_edges, 9 * n) << "floor outline 6n, wall's top and sides 3n";
  const Aabb box = [&] {
    Aabb b;
    for (const Vec3f& p : mesh.positions) b.extend(p);
    return b;
  }();
  EXPECT_EQ(box.lo, (Vec3f{-1, 0, 0}));
  EXPECT_EQ(box.hi, (Vec3f{1, 1, 1}));
}

TEST(SceneWell, VertexZeroIsTheBottomCentreAndEverythingFacesTheOpenSide) {
  const float r = 1.0f, h = 2.0f;
  const unsigned segments = 32;
  const Mesh mesh = well(r, h, segments);
  expect_well_formed(mesh);
  EXPECT_EQ(mesh.positions[0], (Vec3f{0, 0, 0}));
  std::size_t fan = 0;
  for (const Triangle& t : mesh.triangles) {
    const Vec3d nrm = normal_of(mesh, t), c = centroid_of(mesh, t);
    const double radius = std::hypot(c.x, c.y);
    if (std::find(t.begin(), t.end(), 0u) != t.end()) ++fan;
    if (c.z == 0.0 || c.z == double(h)) {  // bottom disc and ground ring face the sky
      EXPECT_GT(nrm.z, 0.0);
      EXPECT_NEAR(nrm.x, 0.0, 1e-12);
      EXPECT_NEAR(nrm.y, 0.0, 1e-12);
      if (c.z == 0.0) {
        EXPECT_LT(radius, r);
      } else {
        EXPECT_GT(radius, r);
      }
    } else {  // the wall faces the axis
      EXPECT_LT(dot(nrm, Vec3d{c.x, c.y, 0.0}), 0.0);
      EXPECT_NEAR(nrm.z, 0.0, 1e-9);
    }
  }
  EXPECT_EQ(fan, segments) << "the bottom is a fan around vertex 0";
  expect_consistent(mesh);
  const EdgeUse use = edge_use(mesh);
  EXPECT_EQ(count_edges_used(use, 1), segments) << "the only boundary is the ground's outer ring";
  for (const auto& [edge, k] : use.undirected)
    if (k == 1) {
      EXPECT_NEAR(std::hypot(mesh.positions[edge.first].x, mesh.positions[edge.first].y), 2.0 * r, 1e-6);
    }
  EXPECT_EQ(euler_characteristic(mesh), 1);
  // The mouth: vertices at radius r at the top, exactly `segments` of them.
  std::size_t mouth = 0;
  for (const Vec3f& p : mesh.positions)
    if (p.z == h && std::abs(std::hypot(p.x, p.y) - r) < 1e-6) ++mouth;
  EXPECT_EQ(mouth, segments);
}

TEST(SceneWell, DepthAndRadiusAreWhatWasAskedFor) {
  for (const auto& [r, h] : {std::pair{1.0f, 1.0f}, std::pair{1.0f, 2.0f}, std::pair{2.0f, 1.0f}}) {
    const Mesh mesh = well(r, h, 16);
    float top = 0, widest = 0;
    for (const Vec3f& p : mesh.positions) {
      top = std::max(top, p.z);
      widest = std::max(widest, std::hypot(p.x, p.y));
      EXPECT_GE(p.z, 0.0f);
    }
    EXPECT_EQ(top, h);
    EXPECT_NEAR(widest, 2 * r, 1e-6);
    EXPECT_EQ(mesh.positions[0], (Vec3f{0, 0, 0}));
  }
}

TEST(SceneCityBlock, SmallestBlockHasTheCountedCells) {
  // k = 1, n = 3: one box on the middle cell, height 1: 8 ground cells, a top and four walls.
  const Mesh mesh = city_block(1, 3.0f, 3);
  expect_well_formed(mesh);
  EXPECT_EQ(mesh.polygon_count(), 8u + 1u + 4u);
  EXPECT_EQ(mesh.vertex_count(), 16u + 4u);
  expect_consistent(mesh);
  EXPECT_EQ(euler_characteristic(mesh), 1);
}

TEST(SceneCityBlock, IsOneCracklessSurfaceFacingTheSky) {
  const unsigned k = 3, n = 15;
  const float size = 10.0f;
  const Mesh mesh = city_block(k, size, n);
  expect_well_formed(mesh);
  expect_consistent(mesh);
  const EdgeUse use = edge_use(mesh);
  EXPECT_EQ(count_edges_used(use, 1), 4 * n) << "the only boundary is the ground's outline";
  EXPECT_EQ(euler_characteristic(mesh), 1) << "ground with boxes on it is still a disc";
  std::set<float> tops;
  for (const Triangle& t : mesh.triangles) {
    const Vec3d nrm = normal_of(mesh, t), c = centroid_of(mesh, t);
    const int axes = (nrm.x != 0) + (nrm.y != 0) + (nrm.z != 0);
    EXPECT_EQ(axes, 1) << "every face is axis-aligned";
    EXPECT_GE(nrm.z, 0.0) << "nothing faces down";
    if (nrm.z > 0 && c.z > 0) tops.insert(static_cast<float>(c.z));
  }
  EXPECT_GE(tops.size(), 3u) << "heights vary";
  for (const Vec3f& p : mesh.positions) {
    EXPECT_TRUE(p.x >= 0 && p.x <= size && p.y >= 0 && p.y <= size);
    EXPECT_LE(p.z, 2.0f * size / k);
  }
}

TEST(Scenes, AreDeterministic) {
  EXPECT_TRUE(same_mesh(torus(1, 0.25f, 16, 8), torus(1, 0.25f, 16, 8)));
  EXPECT_TRUE(same_mesh(icosphere(2), icosphere(2)));
  EXPECT_TRUE(same_mesh(well(1, 1, 12), well(1, 1, 12)));
  EXPECT_TRUE(same_mesh(city_block(2, 10, 8), city_block(2, 10, 8)));
  EXPECT_TRUE(same_mesh(open_box(3), open_box(3)));
  EXPECT_TRUE(same_mesh(floor_with_wall(3), floor_with_wall(3)));
}

TEST(Scenes, RefuseParametersWithoutAMeaningfulMesh) {
  EXPECT_THROW(grid_plane(0), std::invalid_argument);
  EXPECT_THROW(grid_plane(2, -1.0f), std::invalid_argument);
  EXPECT_THROW(torus(1, 0.25f, 2, 8), std::invalid_argument);
  EXPECT_THROW(torus(0.2f, 0.25f, 8, 8), std::invalid_argument);
  EXPECT_THROW(icosphere(11), std::invalid_argument);
  EXPECT_THROW(icosphere(1, 0.0f), std::invalid_argument);
  EXPECT_THROW(open_box(0), std::invalid_argument);
  EXPECT_THROW(floor_with_wall(0), std::invalid_argument);
  EXPECT_THROW(well(1, 1, 2), std::invalid_argument);
  EXPECT_THROW(well(0, 1, 8), std::invalid_argument);
  EXPECT_THROW(well(1, NAN, 8), std::invalid_argument);
  EXPECT_THROW(city_block(4, 10, 11), std::invalid_argument);
  Mesh mesh = grid_plane(1);
  EXPECT_THROW(transform(mesh, -1.0f), std::invalid_argument);
  EXPECT_THROW(transform(mesh, 1.0f, {INFINITY, 0, 0}), std::invalid_argument);
}

TEST(Scenes, TransformScalesThenOffsetsPositionsOnly) {
  Mesh mesh = well(1, 1, 8);
  const Mesh original = mesh;
  transform(mesh, 2.0f, {1, -2, 0.5f});
  ASSERT_EQ(mesh.vertex_count(), original.vertex_count());
  for (std::size_t i = 0; i < mesh.vertex_count(); ++i)
    EXPECT_EQ(mesh.positions[i], (original.positions[i] * 2.0f + Vec3f{1, -2, 0.5f}));
  EXPECT_EQ(mesh.triangles, original.triangles);
  EXPECT_EQ(mesh.polygon_indices, original.polygon_indices);
}

TEST(Subdivide, FourTimesTheTrianglesOnTheSameClosedSurface) {
  const Mesh coarse = torus(1.0f, 0.3f, 12, 8);
  const Mesh fine = subdivide(coarse, 2);
  ASSERT_EQ(fine.triangles.size(), 16 * coarse.triangles.size());
  // Each level adds one vertex per edge: V' = V + E, with E = 3F/2 on a closed mesh.
  EXPECT_EQ(fine.positions.size(), coarse.positions.size() + 3 * coarse.triangles.size() / 2 +
                                       3 * 4 * coarse.triangles.size() / 2);
  EXPECT_TRUE(fine.diagnostics.closed());
  EXPECT_EQ(fine.diagnostics.components, coarse.diagnostics.components);
  EXPECT_EQ(fine.diagnostics.non_manifold_vertices, 0u);
  EXPECT_NEAR(surface_area(fine), surface_area(coarse), 1e-5 * surface_area(coarse));
  // The original vertices keep their index and position; every new one is an edge midpoint,
  // so it lies on the coarse surface.
  for (std::size_t v = 0; v < coarse.positions.size(); ++v) EXPECT_EQ(fine.positions[v], coarse.positions[v]);
  // Winding is kept: the four children of triangle t (triangles 4t..4t+3 after one level)
  // face the way their parent does.
  const Mesh once = subdivide(coarse, 1);
  const auto normal = [](const Mesh& m, std::size_t t) {
    const Triangle& v = m.triangles[t];
    return cross(m.positions[v[1]] - m.positions[v[0]], m.positions[v[2]] - m.positions[v[0]]);
  };
  for (std::size_t t = 0; t < coarse.triangles.size(); ++t)
    for (std::size_t k = 0; k < 4; ++k) EXPECT_GT(dot(normal(once, 4 * t + k), normal(coarse, t)), 0.0f) << t;
  EXPECT_EQ(subdivide(coarse, 0).triangles, coarse.triangles);
  EXPECT_THROW(subdivide(coarse, 15), std::invalid_argument);
}

}  // namespace
}  // namespace quadvis::scenes
