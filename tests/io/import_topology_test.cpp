// Faces OpenMesh's halfedge mesh cannot hold are still imported, and the diagnostics count them.
#include "io/import_fixtures.hpp"

namespace quadvis::test {
namespace {

using Indices = std::vector<std::uint32_t>;

TEST(ImportDiagnostics, ThreeTrianglesOnOneEdgeAreAllKept) {
  TempDir dir;
  // Edge 1-2 is used by three triangles: no halfedge mesh can hold the third.
  const Mesh m = io::read_mesh(
      dir.write("fin.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 0 -1 0\nf 1 2 3\nf 2 1 4\nf 1 2 5\n"));
  expect_mesh_invariants(m);
  ASSERT_EQ(m.polygon_count(), 3u);
  EXPECT_EQ(polygon(m, 2), (Indices{0, 1, 4}));
  EXPECT_EQ(m.diagnostics.non_manifold_edges, 1u);
  EXPECT_GE(m.diagnostics.halfedge_rejected_faces, 1u);
  EXPECT_EQ(m.diagnostics.boundary_edges, 6u);
  EXPECT_FALSE(m.diagnostics.closed());
}

TEST(ImportDiagnostics, DuplicateFacesAreKeptAndCounted) {
  TempDir dir;
  // Face 0 again as face 2, and reversed as face 3 (the same vertex set).
  const Mesh m = io::read_mesh(dir.write("dup.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n"
                                                   "3 0 1 2\n3 1 3 2\n3 0 1 2\n3 2 1 0\n"));
  ASSERT_EQ(m.polygon_count(), 4u);
  EXPECT_EQ(m.diagnostics.duplicate_faces, 2u);
  EXPECT_EQ(m.diagnostics.halfedge_rejected_faces, 2u);
  EXPECT_EQ(m.diagnostics.non_manifold_edges, 3u);  // edges 0-1, 1-2, 0-2 used 3 times each
  EXPECT_EQ(m.diagnostics.repeated_index_faces, 0u);
}

TEST(ImportDiagnostics, WithoutDiagnosisTheSameMeshComesBackWithEveryCountZero) {
  TempDir dir;
  // Duplicates, a fin, a repeated index, a zero-area triangle, an unreferenced vertex, a boundary.
  const auto path = dir.write("odd.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 0 -1 0\nv 2 0 0\nv 9 9 9\n"
                                         "f 1 2 3\nf 2 1 4\nf 1 2 5\nf 1 2 3\nf 1 2 6\nf 1 1 3\n");
  const Mesh full = io::read_mesh(path);
  const Mesh none = io::read_mesh(path, MeshDiagnosis::none);
  EXPECT_EQ(none.positions, full.positions);
  EXPECT_EQ(none.triangles, full.triangles);
  EXPECT_EQ(none.polygon_offsets, full.polygon_offsets);
  EXPECT_EQ(none.polygon_indices, full.polygon_indices);
  EXPECT_EQ(none.triangle_polygon, full.triangle_polygon);
  const MeshDiagnostics& d = full.diagnostics;
  EXPECT_GE(d.halfedge_rejected_faces, 2u);
  EXPECT_GE(d.non_manifold_edges, 1u);
  EXPECT_EQ(d.duplicate_faces, 1u);
  EXPECT_EQ(d.repeated_index_faces, 1u);
  EXPECT_GE(d.degenerate_triangles, 2u);  // 1-2-6 is on a line, 1-1-3 repeats a corner
  EXPECT_EQ(d.unreferenced_vertices, 1u);
  EXPECT_GE(d.components, 1u);
  const MeshDiagnostics& z = none.diagnostics;
  EXPECT_EQ(z.halfedge_rejected_faces, 0u);
  EXPECT_EQ(z.non_manifold_edges, 0u);
  EXPECT_EQ(z.duplicate_faces, 0u);
  EXPECT_EQ(z.repeated_index_faces, 0u);
  EXPECT_EQ(z.degenerate_triangles, 0u);
  EXPECT_EQ(z.unreferenced_vertices, 0u);
  EXPECT_EQ(z.boundary_edges, 0u);
  EXPECT_EQ(z.components, 0u);
}

TEST(ImportDiagnostics, RepeatedIndexFacesAreKeptAsWritten) {
  TempDir dir;
  // OFF passes these through; OpenMesh's OBJ reader would turn "1 2 2 3" into a triangle and
  // drop "1 2 2" entirely. Both are kept as the file writes them.
  const Mesh off = io::read_mesh(dir.write("rep.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 1 2\n"));
  ASSERT_EQ(off.polygon_count(), 1u);
  EXPECT_EQ(polygon(off, 0), (Indices{0, 1, 1, 2}));
  EXPECT_EQ(off.triangle_count(), 2u);
  EXPECT_EQ(off.diagnostics.repeated_index_faces, 1u);
  EXPECT_EQ(off.diagnostics.degenerate_triangles, 1u);  // the fan's (0, 1, 1)
  EXPECT_EQ(off.diagnostics.halfedge_rejected_faces, 1u);

  const Mesh obj = io::read_mesh(dir.write("rep.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2 3\nf 1 2 2\n"));
  ASSERT_EQ(obj.polygon_count(), 2u);
  EXPECT_EQ(polygon(obj, 0), (Indices{0, 1, 1, 2}));
  EXPECT_EQ(polygon(obj, 1), (Indices{0, 1, 1}));
  EXPECT_EQ(obj.diagnostics.repeated_index_faces, 2u);
  EXPECT_EQ(obj.diagnostics.halfedge_rejected_faces, 2u);
  EXPECT_EQ(obj.diagnostics.degenerate_triangles, 2u);
  EXPECT_EQ(obj.diagnostics.boundary_edges, 3u);  // only the real triangle (0, 1, 2) has edges
}

TEST(ImportDiagnostics, ZeroAreaTriangleIsCountedAsDegenerate) {
  TempDir dir;
  // Vertex 3 lies on the segment 0-1: a sliver of exactly zero area, with three distinct vertices.
  const Mesh m = io::read_mesh(
      dir.write("sliver.off", "OFF\n4 2 0\n0 0 0\n2 0 0\n0 1 0\n1 0 0\n3 0 1 2\n3 0 3 1\n"));
  EXPECT_EQ(m.diagnostics.degenerate_triangles, 1u);
  EXPECT_TRUE(is_degenerate(m, 1));
  EXPECT_FALSE(is_degenerate(m, 0));
  EXPECT_EQ(m.diagnostics.repeated_index_faces, 0u);
}

TEST(ImportDiagnostics, UnreferencedVertexIsCounted) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write("lonely.off", "OFF\n5 1 0\n0 0 0\n1 0 0\n0 1 0\n9 9 9\n8 8 8\n3 0 1 2\n"));
  EXPECT_EQ(m.vertex_count(), 5u);  // kept: indices stay as in the file
  EXPECT_EQ(m.diagnostics.unreferenced_vertices, 2u);
  EXPECT_EQ(m.diagnostics.components, 1u);
}

std::string tetra_off(std::size_t faces) {
  std::string s = "OFF\n4 " + std::to_string(faces) + " 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  for (std::size_t k = 0; k < faces; ++k) {
    const Triangle& t = tetra_faces()[k];
    s += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + "\n";
  }
  return s;
}

TEST(ImportDiagnostics, ClosedMeshHasNoBoundaryOpenMeshHasSome) {
  TempDir dir;
  const Mesh closed = io::read_mesh(dir.write("closed.off", tetra_off(4)));
  EXPECT_EQ(closed.diagnostics.boundary_edges, 0u);
  EXPECT_TRUE(closed.diagnostics.closed());
  EXPECT_EQ(closed.diagnostics.non_manifold_vertices, 0u);
  EXPECT_EQ(closed.diagnostics.halfedge_rejected_faces, 0u);
  const Mesh open = io::read_mesh(dir.write("open.off", tetra_off(3)));
  EXPECT_EQ(open.diagnostics.boundary_edges, 3u);
  EXPECT_FALSE(open.diagnostics.closed());
}

TEST(ImportDiagnostics, ComponentsAreFacesLinkedBySharedVertices) {
  TempDir dir;
  // Faces 0 and 1 share only vertex 2 (a bow tie: one component, a non-manifold vertex);
  // face 2 shares nothing.
  const Mesh m = io::read_mesh(dir.write("parts.off", "OFF\n8 3 0\n0 0 0\n1 0 0\n1 1 0\n2 1 0\n2 2 0\n"
                                                     "5 0 0\n6 0 0\n5 1 0\n3 0 1 2\n3 2 3 4\n3 5 6 7\n"));
  EXPECT_EQ(m.diagnostics.components, 2u);
  EXPECT_EQ(m.diagnostics.non_manifold_vertices, 1u);
  EXPECT_EQ(m.diagnostics.non_manifold_edges, 0u);
  EXPECT_EQ(m.diagnostics.unreferenced_vertices, 0u);
}

}  // namespace
}  // namespace quadvis::test
