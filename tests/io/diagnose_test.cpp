// Mesh basics and diagnose() on meshes built in memory (no file, no OpenMesh).
#include <quadvis/mesh.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace quadvis {
namespace {

using Indices = std::vector<std::uint32_t>;

void add(Mesh& m, Indices p) { m.add_polygon(p.data(), p.size()); }

/// n×n unit quads in the plane z = 0 as polygons (so fans add diagonals).
Mesh quad_grid(std::uint32_t n) {
  Mesh m;
  for (std::uint32_t j = 0; j <= n; ++j)
    for (std::uint32_t i = 0; i <= n; ++i) m.positions.push_back({float(i), float(j), 0});
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t a = j * (n + 1) + i;
      add(m, {a, a + 1, a + n + 2, a + n + 1});
    }
  return m;
}

TEST(Diagnose, AddPolygonKeepsThePolygonAndFansIt) {
  Mesh m;
  m.positions.resize(5);
  add(m, {0, 1, 2});
  add(m, {4, 3, 2, 1, 0});
  EXPECT_EQ(m.polygon_count(), 2u);
  EXPECT_EQ(m.polygon_offsets, (Indices{0, 3, 8}));
  EXPECT_EQ(m.polygon_indices, (Indices{0, 1, 2, 4, 3, 2, 1, 0}));
  ASSERT_EQ(m.triangle_count(), 4u);
  EXPECT_EQ(m.triangles[1], (Triangle{4, 3, 2}));
  EXPECT_EQ(m.triangles[3], (Triangle{4, 1, 0}));
  EXPECT_EQ(m.triangle_polygon, (Indices{0, 1, 1, 1}));
}

TEST(Diagnose, BoundsCoverEveryVertexReferencedOrNot) {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 2, 3}, {-5, 0.5f, 7}};
  add(m, {0, 1, 0});
  const Aabb b = bounds(m);
  EXPECT_EQ(b.lo, (Vec3f{-5, 0, 0}));
  EXPECT_EQ(b.hi, (Vec3f{1, 2, 7}));
  EXPECT_TRUE(bounds(Mesh{}).empty());
}

TEST(Diagnose, SurfaceAreaIsTheSumOfTriangleAreas) {
  const Mesh m = quad_grid(3);
  EXPECT_DOUBLE_EQ(surface_area(m), 9.0);
  Mesh t;
  t.positions = {{0, 0, 0}, {3, 0, 0}, {0, 4, 0}, {0, 0, 5}};
  add(t, {0, 1, 2});
  add(t, {0, 1, 3});
  EXPECT_DOUBLE_EQ(surface_area(t), 6.0 + 7.5);
}

TEST(Diagnose, DegenerateMeansExactlyZeroArea) {
  Mesh m;
  m.positions = {{0, 0, 0}, {1e-20f, 0, 0}, {0, 1e-20f, 0}, {2, 0, 0}, {1, 0, 0}};
  add(m, {0, 1, 2});  // tiny but not zero: 1e-40 in double
  add(m, {0, 3, 4});  // collinear
  add(m, {0, 0, 1});  // repeated vertex
  EXPECT_FALSE(is_degenerate(m, 0));
  EXPECT_TRUE(is_degenerate(m, 1));
  EXPECT_TRUE(is_degenerate(m, 2));
}

TEST(Diagnose, FanDiagonalsAreNotBoundaryEdges) {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5f, 1.5f, 0}};
  add(m, {0, 1, 2, 4, 3});  // a pentagon: 3 triangles, 2 inner diagonals
  diagnose(m);
  EXPECT_EQ(m.diagnostics.boundary_edges, 5u);
  EXPECT_EQ(m.diagnostics.non_manifold_edges, 0u);
  EXPECT_EQ(m.diagnostics.components, 1u);
}

TEST(Diagnose, KeepsTheImportersHalfedgeCount) {
  Mesh m = quad_grid(1);
  m.diagnostics.halfedge_rejected_faces = 7;
  m.diagnostics.duplicate_faces = 99;  // stale: recomputed
  diagnose(m);
  EXPECT_EQ(m.diagnostics.halfedge_rejected_faces, 7u);
  EXPECT_EQ(m.diagnostics.duplicate_faces, 0u);
}

TEST(Diagnose, NonManifoldVertexWhereTwoConesMeetAtTheirApex) {
  // Two closed fans around vertex 0 that share no edge: the hourglass apex.
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 1}, {-1, 1, 1}, {-1, -1, 1}, {1, 0, -1}, {-1, 1, -1}, {-1, -1, -1}};
  for (const Indices& f : std::vector<Indices>{{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {0, 5, 4}, {0, 6, 5}, {0, 4, 6}})
    add(m, f);
  diagnose(m);
  EXPECT_EQ(m.diagnostics.non_manifold_vertices, 1u);
  EXPECT_EQ(m.diagnostics.non_manifold_edges, 0u);
  EXPECT_EQ(m.diagnostics.boundary_edges, 6u);
  EXPECT_EQ(m.diagnostics.components, 1u);
}

TEST(Diagnose, DuplicatesCompareVertexSetsNotOrder) {
  Mesh m;
  m.positions.resize(6);
  add(m, {0, 1, 2});
  add(m, {2, 0, 1});     // same set, rotated: duplicate
  add(m, {1, 0, 2});     // same set, reversed: duplicate
  add(m, {0, 1, 3});     // different
  add(m, {3, 4, 5, 0});  // different size
  add(m, {5, 0, 3, 4});  // same set as the previous quad: duplicate
  diagnose(m);
  EXPECT_EQ(m.diagnostics.duplicate_faces, 3u);
}

TEST(Diagnose, MillionTriangleGridIsOneOpenManifoldComponent) {
  // Big enough that anything quadratic or map-per-edge would show; the counts are exact.
  constexpr std::uint32_t n = 700;
  Mesh m = quad_grid(n);
  diagnose(m);
  const MeshDiagnostics& d = m.diagnostics;
  EXPECT_EQ(m.triangle_count(), 2u * n * n);
  EXPECT_EQ(d.boundary_edges, 4u * n);
  EXPECT_EQ(d.non_manifold_edges, 0u);
  EXPECT_EQ(d.non_manifold_vertices, 0u);
  EXPECT_EQ(d.duplicate_faces, 0u);
  EXPECT_EQ(d.repeated_index_faces, 0u);
  EXPECT_EQ(d.degenerate_triangles, 0u);
  EXPECT_EQ(d.unreferenced_vertices, 0u);
  EXPECT_EQ(d.components, 1u);
}

}  // namespace
}  // namespace quadvis
