// A real scanned mesh (libcgal-demo's armadillo) read by read_mesh and by a second, independent
// OFF reader written here: both must see the same vertices.
#include "io/import_fixtures.hpp"
#include "support/real_meshes.hpp"

#include <cstdlib>
#include <fstream>

namespace quadvis::test {
namespace {

struct OffCounts {
  std::size_t vertices = 0, faces = 0;
  Aabb box;
};

/// Whitespace tokens and strtof: no code shared with quadvis's scanner (from_chars) or with
/// OpenMesh's reader (iostream >> float).
OffCounts read_off_independently(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string token;
  OffCounts c;
  in >> token;  // OFF
  in >> c.vertices >> c.faces >> token;
  for (std::size_t v = 0; v < c.vertices; ++v) {
    Vec3f q;
    for (int k = 0; k < 3; ++k) {
      in >> token;
      q[k] = std::strtof(token.c_str(), nullptr);
    }
    c.box.extend(q);
  }
  return c;
}

TEST(ImportRealMesh, ArmadilloMatchesAnIndependentReader) {
  QUADVIS_REQUIRE_REAL_MESH(p, "armadillo.off");
  const Mesh m = io::read_mesh(p);
  const OffCounts independent = read_off_independently(p);
  expect_mesh_invariants(m);
  EXPECT_EQ(m.vertex_count(), 26002u);
  EXPECT_EQ(m.polygon_count(), 52000u);
  EXPECT_EQ(independent.vertices, 26002u);
  EXPECT_EQ(independent.faces, 52000u);
  const Aabb box = bounds(m);
  EXPECT_EQ(box.lo, independent.box.lo);
  EXPECT_EQ(box.hi, independent.box.hi);
  // A clean scan: closed, one piece, nothing OpenMesh's halfedge mesh refuses.
  EXPECT_TRUE(m.diagnostics.closed());
  EXPECT_EQ(m.diagnostics.components, 1u);
  EXPECT_EQ(m.diagnostics.halfedge_rejected_faces, 0u);
  EXPECT_EQ(m.diagnostics.non_manifold_vertices, 0u);
  EXPECT_EQ(m.diagnostics.degenerate_triangles, 0u);
}

}  // namespace
}  // namespace quadvis::test
