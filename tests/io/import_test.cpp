// Every format read_mesh accepts, read back to the exact positions, polygons and normals.
// (The other import tests: import_topology_, import_errors_, import_robustness_,
// import_real_mesh_test.cpp; mesh.cpp on its own: diagnose_test.cpp.)
#include "io/import_fixtures.hpp"

#include <cmath>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

namespace quadvis::test {
namespace {

using Indices = std::vector<std::uint32_t>;

// A quad and two triangles of a square pyramid, consistently oriented (a halfedge mesh holds
// them): the fan and the kept polygon are both visible. Vertices 0-3 a square, 4 the apex.
const std::vector<Vec3f> kPyramid{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5f, 0.5f, 1}};

void expect_pyramid(const Mesh& m) {
  expect_mesh_invariants(m);
  EXPECT_EQ(m.positions, kPyramid);
  ASSERT_EQ(m.polygon_count(), 3u);
  EXPECT_EQ(polygon(m, 0), (Indices{0, 1, 2, 3}));
  EXPECT_EQ(polygon(m, 1), (Indices{1, 0, 4}));
  EXPECT_EQ(polygon(m, 2), (Indices{2, 1, 4}));
  // The quad is fanned from its first corner for tracing; its triangles remember it.
  ASSERT_EQ(m.triangle_count(), 4u);
  EXPECT_EQ(m.triangles[0], (Triangle{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (Triangle{0, 2, 3}));
  EXPECT_EQ(m.triangle_polygon, (Indices{0, 0, 1, 2}));
  EXPECT_EQ(m.diagnostics.halfedge_rejected_faces, 0u);
  EXPECT_EQ(m.diagnostics.boundary_edges, 4u);
  EXPECT_EQ(m.diagnostics.components, 1u);
}

constexpr const char* kPyramidOff =
    "OFF\n5 3 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1\n4 0 1 2 3\n3 1 0 4\n3 2 1 4\n";

TEST(ImportFormat, OffAsciiKeepsPositionsAndPolygons) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write("pyramid.off", kPyramidOff));
  expect_pyramid(m);
  EXPECT_TRUE(m.normals.empty());
}

TEST(ImportFormat, NumbersReadAsOpenMeshReadsThem) {
  TempDir dir;
  // A leading '+' is a number; a value below float's range is zero (as iostream reads it, and
  // so OpenMesh), while one above it is refused (see ImportError.NonFiniteCoordinates).
  const Mesh m = io::read_mesh(dir.write("n.off", "OFF\n3 1 0\n+1 1e-50 -1e-500\n1.5 0 0\n0 .25 3.\n3 0 1 2\n"));
  EXPECT_EQ(m.positions, (std::vector<Vec3f>{{1, 0, -0.0f}, {1.5f, 0, 0}, {0, 0.25f, 3}}));
  EXPECT_TRUE(std::signbit(m.positions[0].z));
  const Mesh o = io::read_mesh(dir.write("n.obj", "v +1 1e-50 -1e-500\nv 1.5 0 0\nv 0 .25 3.\nf 1 2 3\n"));
  EXPECT_EQ(o.positions, m.positions);
}

TEST(ImportFormat, OffBinaryReadsTheSameMeshAsAscii) {
  TempDir dir;
  Bytes b;
  b.text("OFF BINARY\n").i32(5).i32(3).i32(0);
  for (const Vec3f& p : kPyramid) b.vec(p);
  b.i32(4).i32(0).i32(1).i32(2).i32(3).i32(3).i32(1).i32(0).i32(4).i32(3).i32(2).i32(1).i32(4);
  expect_pyramid(io::read_mesh(dir.write("pyramid.off", b)));
}

TEST(ImportFormat, NoffGivesTheFileNormals) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write(
      "n.off", "NOFF\n3 1 0\n0 0 0  0 0 1\n1 0 0  0 0.6 0.8\n0 1 0  1 0 0\n3 0 1 2\n"));
  EXPECT_EQ(m.normals, (std::vector<Vec3f>{{0, 0, 1}, {0, 0.6f, 0.8f}, {1, 0, 0}}));
}

TEST(ImportFormat, ObjKeepsQuadsAndPolygonsAndFansThemForTracing) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write("poly.obj",
                                         "# a quad and a pentagon sharing an edge\n"
                                         "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv 1.5 2 0\n"
                                         "f 1 2 3 4\nf 2 5 6 7 3\n"));
  expect_mesh_invariants(m);
  ASSERT_EQ(m.polygon_count(), 2u);
  EXPECT_EQ(polygon(m, 0), (Indices{0, 1, 2, 3}));
  EXPECT_EQ(polygon(m, 1), (Indices{1, 4, 5, 6, 2}));
  EXPECT_EQ(m.triangle_count(), 2u + 3u);
  EXPECT_EQ(m.triangle_polygon, (Indices{0, 0, 1, 1, 1}));
  EXPECT_EQ(m.triangles[4], (Triangle{1, 6, 2}));
}

TEST(ImportFormat, ObjResolvesNegativeIndicesAndSlashForms) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write("rel.obj",
                                         "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
                                         "f -3/1/1 -2//1 -1/1\n"
                                         "v 1 1 0\nf 2/1 4 -2\n"));
  expect_mesh_invariants(m);
  ASSERT_EQ(m.polygon_count(), 2u);
  EXPECT_EQ(polygon(m, 0), (Indices{0, 1, 2}));
  EXPECT_EQ(polygon(m, 1), (Indices{1, 3, 2}));
}

TEST(ImportFormat, ObjNormalsComeFromTheFacesCorners) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write(
      "n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 1 0\nvn 1 0 0\nf 1//3 2//1 3//2\n"));
  EXPECT_EQ(m.normals, (std::vector<Vec3f>{{1, 0, 0}, {0, 0, 1}, {0, 1, 0}}));
}

TEST(ImportFormat, ObjWithNormalsForSomeCornersOnlyHasNone) {
  TempDir dir;
  // Vertex 3 gets no normal: a partial set is not passed on as if it were the file's normals.
  const Mesh m = io::read_mesh(dir.write("n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3\n"));
  EXPECT_TRUE(m.normals.empty());
  EXPECT_EQ(m.polygon_count(), 1u);
}

constexpr const char* kPlyHeaderAscii =
    "ply\nformat ascii 1.0\ncomment written by a test\nelement vertex 5\n"
    "property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
    "property uchar red\nelement face 3\nproperty list uchar int vertex_indices\nproperty uchar flags\n"
    "element edge 1\nproperty int vertex1\nend_header\n";

TEST(ImportFormat, PlyAsciiWithNormals) {
  TempDir dir;
  std::string s = kPlyHeaderAscii;
  for (const Vec3f& p : kPyramid)
    s += std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + " 0 0 1 200\n";
  s += "4 0 1 2 3 7\n3 1 0 4 7\n3 2 1 4 7\n0\n";
  const Mesh m = io::read_mesh(dir.write("pyramid.ply", s));
  expect_pyramid(m);
  EXPECT_EQ(m.normals, std::vector<Vec3f>(5, Vec3f{0, 0, 1}));
}

std::string binary_pyramid_ply(bool big_endian) {
  Bytes b;
  if (big_endian) b.big();
  b.text(std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
         " 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\n"
         "property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\n"
         "element face 3\nproperty list uchar uint vertex_indices\nproperty uchar flags\n"
         "element edge 1\nproperty int vertex1\nend_header\n");
  for (const Vec3f& p : kPyramid) b.f64(p.x).f64(p.y).f64(p.z).f32(0).f32(0).f32(1).u8(200);
  b.u8(4).u32(0).u32(1).u32(2).u32(3).u8(7);
  b.u8(3).u32(1).u32(0).u32(4).u8(7);
  b.u8(3).u32(2).u32(1).u32(4).u8(7);
  b.i32(0);  // the edge element, after the faces
  return b.str();
}

TEST(ImportFormat, PlyBinaryLittleEndianWithDoublesAndNormals) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write("le.ply", binary_pyramid_ply(false)));
  expect_pyramid(m);
  EXPECT_EQ(m.normals, std::vector<Vec3f>(5, Vec3f{0, 0, 1}));
}

TEST(ImportFormat, PlyBinaryBigEndian) {
  TempDir dir;
  const Mesh m = io::read_mesh(dir.write("be.ply", binary_pyramid_ply(true)));
  expect_pyramid(m);
  EXPECT_EQ(m.normals, std::vector<Vec3f>(5, Vec3f{0, 0, 1}));
}

void expect_merged_tetra(const Mesh& m) {
  expect_mesh_invariants(m);
  // 12 triangle corners in the file, 4 distinct positions: one shared vertex each, numbered
  // in the order the file first uses them (triangle 0 is 0, 2, 1).
  const std::vector<Vec3f>& p = tetra_positions();
  EXPECT_EQ(m.positions, (std::vector<Vec3f>{p[0], p[2], p[1], p[3]}));
  ASSERT_EQ(m.polygon_count(), 4u);
  for (std::size_t k = 0; k < 4; ++k)
    for (std::size_t c = 0; c < 3; ++c) EXPECT_EQ(m.positions[polygon(m, k)[c]], tetra_corners()[k][c]);
  EXPECT_TRUE(m.diagnostics.closed());
  EXPECT_EQ(m.diagnostics.components, 1u);
  EXPECT_EQ(m.diagnostics.halfedge_rejected_faces, 0u);
  // OpenMesh's STL reader claims vertex normals and leaves them zero: none are passed on.
  EXPECT_TRUE(m.normals.empty());
}

TEST(ImportFormat, StlBinaryMergesCoincidentCornersIntoSharedVertices) {
  TempDir dir;
  expect_merged_tetra(io::read_mesh(dir.write("tetra.stl", binary_stl(tetra_corners()))));
}

TEST(ImportFormat, StlAsciiMergesCoincidentCornersIntoSharedVertices) {
  TempDir dir;
  expect_merged_tetra(io::read_mesh(dir.write("tetra.stl", ascii_stl(tetra_corners()))));
}

TEST(ImportFormat, StlBinaryWhoseHeaderSaysSolidIsStillBinary) {
  TempDir dir;
  std::string s = binary_stl(tetra_corners());
  s.replace(0, 11, "solid fools");
  expect_merged_tetra(io::read_mesh(dir.write("tetra.stl", s)));
}

TEST(ImportFormat, StlMergesMinusZeroWithZero) {
  TempDir dir;
  std::vector<Corners> t = tetra_corners();
  t[1][0] = {-0.0f, 0, -0.0f};  // the same point as vertex 0, as == sees it
  const Mesh m = io::read_mesh(dir.write("tetra.stl", binary_stl(t)));
  EXPECT_EQ(m.vertex_count(), 4u);
  EXPECT_TRUE(m.diagnostics.closed());
}

TEST(ImportFormat, StlTriangleWithCoincidentCornersIsKept) {
  TempDir dir;
  // OpenMesh's STL reader drops such a triangle; quadvis keeps it as the file has it.
  std::vector<Corners> t = tetra_corners();
  t.push_back({Vec3f{0, 0, 0}, Vec3f{0, 0, 0}, Vec3f{1, 0, 0}});
  const Mesh m = io::read_mesh(dir.write("degenerate.stl", binary_stl(t)));
  ASSERT_EQ(m.polygon_count(), 5u);
  EXPECT_EQ(polygon(m, 4), (Indices{0, 0, 2}));  // (1, 0, 0) is vertex 2 in first-use order
  EXPECT_EQ(m.diagnostics.repeated_index_faces, 1u);
  EXPECT_EQ(m.diagnostics.degenerate_triangles, 1u);
  EXPECT_TRUE(m.diagnostics.closed());  // its non-edges are not counted
}

using OmMesh = OpenMesh::PolyMesh_ArrayKernelT<>;

/// Writes the pyramid through OpenMesh's own OM writer (the only way to get an OM file).
std::filesystem::path write_om_pyramid(const TempDir& dir, bool with_normals) {
  OmMesh om;
  std::vector<OmMesh::VertexHandle> v;
  for (const Vec3f& p : kPyramid) v.push_back(om.add_vertex({p.x, p.y, p.z}));
  om.add_face(std::vector<OmMesh::VertexHandle>{v[0], v[1], v[2], v[3]});
  om.add_face(std::vector<OmMesh::VertexHandle>{v[1], v[0], v[4]});
  om.add_face(std::vector<OmMesh::VertexHandle>{v[2], v[1], v[4]});
  OpenMesh::IO::Options options;
  if (with_normals) {
    om.request_vertex_normals();
    for (const auto vh : om.vertices()) om.set_normal(vh, {0, 0, 1});
    options += OpenMesh::IO::Options::VertexNormal;
  }
  const std::filesystem::path p = dir.path() / "pyramid.om";
  omlog().disable();  // the OM writer logs the bytes it wrote
  const bool written = OpenMesh::IO::write_mesh(om, p.string(), options);
  omlog().enable();
  if (!written) ADD_FAILURE() << "OpenMesh could not write " << p;
  return p;
}

TEST(ImportFormat, OmWrittenByOpenMeshReadsBack) {
  TempDir dir;
  const Mesh m = io::read_mesh(write_om_pyramid(dir, false));
  expect_pyramid(m);
  EXPECT_TRUE(m.normals.empty());
}

TEST(ImportFormat, OmNormals) {
  TempDir dir;
  const Mesh m = io::read_mesh(write_om_pyramid(dir, true));
  expect_pyramid(m);
  EXPECT_EQ(m.normals, std::vector<Vec3f>(5, Vec3f{0, 0, 1}));
}

TEST(ImportFormat, ExtensionsAreCaseInsensitive) {
  EXPECT_TRUE(io::is_mesh_extension("a.obj"));
  EXPECT_TRUE(io::is_mesh_extension("dir.x/a.OFF"));
  EXPECT_TRUE(io::is_mesh_extension("a.Ply"));
  EXPECT_TRUE(io::is_mesh_extension("a.STL"));
  EXPECT_TRUE(io::is_mesh_extension("a.om"));
  EXPECT_FALSE(io::is_mesh_extension("a.vtp"));
  EXPECT_FALSE(io::is_mesh_extension("obj"));
  EXPECT_FALSE(io::is_mesh_extension("a.off.gz"));
  TempDir dir;
  expect_pyramid(io::read_mesh(dir.write("PYRAMID.OFF", kPyramidOff)));
}

TEST(ImportFormat, OpenMeshPrintsNothingOfItsOwn) {
  TempDir dir;
  // OpenMesh logs a missing material file and an unknown material while reading, and
  // "complex edge" for each face the halfedge check refuses: none of it may reach the terminal.
  const auto p = dir.write("fan.obj",
                           "mtllib missing.mtl\nusemtl nothing\n"
                           "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\nf 1 2 3\nf 1 2 4\nf 1 2 5\n");
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  const Mesh m = io::read_mesh(p);
  const std::string out = testing::internal::GetCapturedStdout();
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_GE(m.diagnostics.halfedge_rejected_faces, 1u);
  EXPECT_EQ(out, "");
  EXPECT_EQ(err, "");
}

TEST(ImportFormat, ReadingIsDeterministic) {
  TempDir dir;
  const auto p = dir.write("t.stl", binary_stl(tetra_corners()));
  const Mesh a = io::read_mesh(p), b = io::read_mesh(p);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.polygon_indices, b.polygon_indices);
  EXPECT_EQ(a.triangles, b.triangles);
}

}  // namespace
}  // namespace quadvis::test
