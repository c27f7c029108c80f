// Bad input gives an InputError whose one-line message names the file and the problem.
// Many of these files are ones OpenMesh's readers accept silently (with stale values, repeated
// faces, or lost vertices) or hang or crash on; the comments say what OpenMesh 9.0 does.
#include "io/import_fixtures.hpp"

#include <sys/stat.h>
#include <unistd.h>

namespace quadvis::test {
namespace {

// --- the file itself -------------------------------------------------------------------------

TEST(ImportError, MissingFile) {
  TempDir dir;
  const auto p = dir.path() / "bunny.off";
  EXPECT_IMPORT_ERROR(p, p.string() + ": no such file");
}

TEST(ImportError, UnknownExtension) {
  TempDir dir;
  const auto p = dir.write("x.xyz", "OFF\n");
  EXPECT_IMPORT_ERROR(p, "x.xyz: unknown mesh extension '.xyz' (expected .obj .off .ply .stl .om)");
  EXPECT_IMPORT_ERROR(dir.write("mesh", "OFF\n"), "mesh: no file extension (expected .obj .off .ply .stl .om)");
}

TEST(ImportError, DirectoryIsNotAMeshFile) {
  TempDir dir;
  std::filesystem::create_directory(dir.path() / "d.obj");
  EXPECT_IMPORT_ERROR(dir.path() / "d.obj", "d.obj: is a directory");
}

TEST(ImportError, UnreadableFile) {
  if (::geteuid() == 0) GTEST_SKIP() << "root reads files whatever their permissions";
  TempDir dir;
  const auto p = dir.write("secret.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  ASSERT_EQ(::chmod(p.c_str(), 0), 0);
  EXPECT_IMPORT_ERROR(p, "secret.off: cannot be read (permission denied)");
}

TEST(ImportError, EmptyFile) {
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("e.obj", ""), "e.obj: empty file");
}

TEST(ImportError, EmptyMeshInEveryFormat) {
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("e.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                         "property float y\nproperty float z\nend_header\n0 0 0\n"),
                      "e.ply: empty mesh (no faces)");
  EXPECT_IMPORT_ERROR(dir.write("e.off", "OFF\n1 0 0\n0 0 0\n"), "e.off: empty mesh (no faces)");
  EXPECT_IMPORT_ERROR(dir.write("e.obj", "v 0 0 0\n"), "e.obj: empty mesh (no faces)");
  EXPECT_IMPORT_ERROR(dir.write("e.stl", binary_stl({})), "e.stl: empty mesh (no faces)");
  EXPECT_IMPORT_ERROR(dir.write("a.stl", "solid x\nendsolid x\n"), "a.stl: empty mesh (no faces)");
}

TEST(ImportError, NotTheFormatItsExtensionSays) {
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("n.off", "ply\n"), "n.off:1: not an OFF file");
  EXPECT_IMPORT_ERROR(dir.write("n.ply", "OFF\n"), "n.ply:1: not a PLY file");
  EXPECT_IMPORT_ERROR(dir.write("n.om", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "n.om: not an OM file");
}

// --- truncated -------------------------------------------------------------------------------

TEST(ImportError, TruncatedOffFaces) {
  // OpenMesh repeats the last face until the declared count is reached, and reports success.
  TempDir dir;
  std::string s = "OFF\n4 100 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  for (int k = 0; k < 37; ++k) s += "3 0 1 2\n";
  EXPECT_IMPORT_ERROR(dir.write("t.off", s), "t.off: truncated: header declares 100 faces, file has 37");
}

TEST(ImportError, TruncatedOffVertices) {
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("t.off", "OFF\n8 0 0\n0 0 0\n1 0 0\n0 1"),
                      "t.off: truncated: header declares 8 vertices, file has 2");
}

TEST(ImportError, TruncatedBinaryOff) {
  TempDir dir;
  Bytes b;
  b.text("OFF BINARY\n").i32(3).i32(2).i32(0).vec({}).vec({1, 0, 0}).vec({0, 1, 0}).i32(3).i32(0).i32(1).i32(2).i32(3);
  EXPECT_IMPORT_ERROR(dir.write("t.off", b), "t.off: truncated: header declares 2 faces, file has 1");
}

TEST(ImportError, TruncatedPly) {
  TempDir dir;
  const std::string header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                             "property float z\nelement face 5\nproperty list uchar int vertex_indices\nend_header\n";
  EXPECT_IMPORT_ERROR(dir.write("a.ply", header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n"),
                      "a.ply: truncated: header declares 5 faces, file has 2");
  Bytes b;
  b.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nelement face 5\nproperty list uchar int vertex_indices\nend_header\n");
  b.vec({}).vec({1, 0, 0}).vec({0, 1, 0}).u8(3).i32(0).i32(1).i32(2).u8(3).i32(0);
  EXPECT_IMPORT_ERROR(dir.write("b.ply", b), "b.ply: truncated: header declares 5 faces, file has 1");
  EXPECT_IMPORT_ERROR(dir.write("h.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"),
                      "h.ply: truncated: the PLY header has no end_header line");
}

TEST(ImportError, TruncatedStl) {
  TempDir dir;
  const std::string full = binary_stl(tetra_corners());
  EXPECT_IMPORT_ERROR(dir.write("b.stl", full.substr(0, 84 + 50 * 2 + 10)),
                      "b.stl: truncated: header declares 4 triangles, file has 2");
  EXPECT_IMPORT_ERROR(dir.write("h.stl", full.substr(0, 40)), "h.stl: truncated: a binary STL needs an 84-byte header");
  const std::string text = ascii_stl(tetra_corners());
  EXPECT_IMPORT_ERROR(dir.write("a.stl", text.substr(0, text.find("endloop"))),
                      "a.stl: truncated: no 'endsolid' after 1 triangle");
  EXPECT_IMPORT_ERROR(dir.write("c.stl", text.substr(0, text.find('\n', text.find("vertex")) + 1)),
                      "c.stl: truncated: triangle 0 has 1 vertex of 3");
}

TEST(ImportError, StlWhoseSizeDoesNotMatchItsCount) {
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("long.stl", binary_stl(tetra_corners()) + "xx"),
                      "long.stl: malformed: header declares 4 triangles (284 bytes), file has 286 bytes");
}

TEST(ImportError, TruncatedOm) {
  TempDir dir;
  // OpenMesh reports success on many cut OM files (it stops at the end of the file).
  Bytes om;
  om.text("OM").u8('P').u8((2 << 5) | 2).u32(3).u32(1).u32(3);  // header: 3 vertices, 1 face, 3 edges
  om.u16(0x1600).u8(0);  // a chunk header (vertex positions, 3 floats each), then one byte
  EXPECT_IMPORT_ERROR(dir.write("t.om", om), "t.om: truncated: OM chunk 0 ends past the end of the file");
}

// --- values ------------------------------------------------------------------------------------

TEST(ImportError, NonFiniteCoordinates) {
  TempDir dir;
  std::string obj;
  for (int k = 1; k <= 11; ++k) obj += "v " + std::to_string(k) + " 0 0\n";
  obj += "# vertex 12 follows\nv 0 nan 0\nf 1 2 3\n";
  // OpenMesh skips the vertex line it cannot read, shifting every later index by one.
  EXPECT_IMPORT_ERROR(dir.write("n.obj", obj), "n.obj:13: vertex 12 has a non-finite coordinate");
  // OpenMesh's OFF reader goes on with stale values after an unreadable number.
  EXPECT_IMPORT_ERROR(dir.write("i.off", "OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n"),
                      "i.off:4: vertex 1 has a non-finite coordinate");
  EXPECT_IMPORT_ERROR(dir.write("o.off", "OFF\n3 1 0\n0 0 0\n1 1e39 0\n0 1 0\n3 0 1 2\n"),
                      "o.off:4: vertex 1 has a non-finite coordinate");
  EXPECT_IMPORT_ERROR(dir.write("a.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                         "end_header\n0 0 0\n1 0 0\n0 -inf 0\n3 0 1 2\n"),
                      "a.ply:12: vertex 2 has a non-finite coordinate");
  Bytes ply;
  ply.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n");
  ply.vec({}).vec({1, 0, 0}).vec({0, NAN, 0}).u8(3).i32(0).i32(1).i32(2);
  EXPECT_IMPORT_ERROR(dir.write("b.ply", ply), "b.ply: vertex 2 has a non-finite coordinate");
  std::vector<Corners> t = tetra_corners();
  t[2][1].z = INFINITY;
  EXPECT_IMPORT_ERROR(dir.write("b.stl", binary_stl(t)), "b.stl: triangle 2 has a non-finite coordinate");
  EXPECT_IMPORT_ERROR(dir.write("a.stl", ascii_stl(t)), "a.stl:19: triangle 2 has a non-finite coordinate");
  EXPECT_IMPORT_ERROR(dir.write("n.off", "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 nan 1\n0 1 0 0 0 1\n3 0 1 2\n"),
                      "n.off:4: vertex 1 has a non-finite normal");
}

TEST(ImportError, FaceIndexOutOfRange) {
  TempDir dir;
  std::string off = "OFF\n8 4 0\n";
  for (int k = 0; k < 8; ++k) off += std::to_string(k) + " 0 " + std::to_string(k * k) + "\n";
  off += "3 0 1 2\n3 1 2 3\n3 2 3 4\n3 3 4 99\n";
  EXPECT_IMPORT_ERROR(dir.write("b.off", off), "b.off:14: face 3 refers to vertex 99, mesh has 8 vertices");
  EXPECT_IMPORT_ERROR(dir.write("n.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"),
                      "n.off:6: face 0 refers to vertex -1, mesh has 3 vertices");
  EXPECT_IMPORT_ERROR(dir.write("b.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n"),
                      "b.obj:5: face refers to vertex 4, file has 3 vertices");
  EXPECT_IMPORT_ERROR(dir.write("z.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
                      "z.obj:4: face refers to vertex 0 (OBJ counts vertices from 1)");
  EXPECT_IMPORT_ERROR(dir.write("r.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n"),
                      "r.obj:3: face refers to vertex -3, file has 2 vertices before this line");
  EXPECT_IMPORT_ERROR(dir.write("vn.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n"),
                      "vn.obj:5: face refers to normal 2, file has 1 normal");
  Bytes ply;
  ply.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n");
  ply.vec({}).vec({1, 0, 0}).vec({0, 1, 0}).u8(3).u32(0).u32(1).u32(2).u8(3).u32(0).u32(1).u32(3);
  EXPECT_IMPORT_ERROR(dir.write("b.ply", ply), "b.ply: face 1 refers to vertex 3, mesh has 3 vertices");
  Bytes boff;
  boff.text("OFF BINARY\n").i32(3).i32(1).i32(0).vec({}).vec({1, 0, 0}).vec({0, 1, 0}).i32(3).i32(0).i32(7).i32(2);
  EXPECT_IMPORT_ERROR(dir.write("b.off", boff), "b.off: face 0 refers to vertex 7, mesh has 3 vertices");
}

TEST(ImportError, FacesWithFewerThanThreeVertices) {
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("s.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n"),
                      "s.off:7: face 1 has 2 vertices (a face needs at least 3)");
  EXPECT_IMPORT_ERROR(dir.write("s.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n"), "s.obj:3: face has 2 vertices (a face needs at least 3)");
  EXPECT_IMPORT_ERROR(dir.write("s.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                         "end_header\n0 0 0\n1 0 0\n0 1 0\n1 0\n"),
                      "s.ply:13: face 0 has 1 vertex (a face needs at least 3)");
}

// --- malformed, or what OpenMesh's readers would misread -----------------------------------------

TEST(ImportError, MalformedNumbers) {
  TempDir dir;
  // OpenMesh goes on with uninitialised values here (face indices like 32546).
  EXPECT_IMPORT_ERROR(dir.write("g.off", "OFF\n3 1 0\n0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n"),
                      "g.off:4: vertex 1: expected a coordinate, got 'abc'");
  EXPECT_IMPORT_ERROR(dir.write("c.off", "OFF\n# a comment\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                      "c.off:2: expected the vertex, face and edge counts, got '#'");
  EXPECT_IMPORT_ERROR(dir.write("g.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n"),
                      "g.obj:4: face: expected a vertex index, got 'x'");
  EXPECT_IMPORT_ERROR(dir.write("g.obj", "v 0 0 0\nv 1 0\n"), "g.obj:2: vertex 2: expected 3 coordinates");
  EXPECT_IMPORT_ERROR(dir.write("g.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n"),
                      "g.stl:5: expected 'vertex x y z' (corner 1 of triangle 0)");
}

TEST(ImportError, HugeListCountsAreTruncationNotAHang) {
  // OpenMesh allocates for ever on these (4 GB and counting).
  TempDir dir;
  Bytes ply;
  ply.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face 1\nproperty list int int vertex_indices\nend_header\n");
  ply.vec({}).vec({1, 0, 0}).vec({0, 1, 0}).i32(2000000000).i32(0).i32(1).i32(2);
  EXPECT_IMPORT_ERROR(dir.write("h.ply", ply), "h.ply: truncated: header declares 1 face, file has 0");
  Bytes off;
  off.text("OFF BINARY\n").i32(3).i32(1).i32(0).vec({}).vec({1, 0, 0}).vec({0, 1, 0}).i32(2000000000).i32(0);
  EXPECT_IMPORT_ERROR(dir.write("h.off", off), "h.off: truncated: header declares 1 face, file has 0");
  Bytes neg = ply;
  std::string s = neg.str();
  s.replace(s.size() - 16, 4, std::string("\xfb\xff\xff\xff", 4));  // -5
  EXPECT_IMPORT_ERROR(dir.write("n.ply", s), "n.ply: face 0: negative vertex count -5");
}

TEST(ImportError, PlyConstructsOpenMeshWouldMisread) {
  TempDir dir;
  const std::string v3 = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  Bytes data;
  data.vec({}).vec({1, 0, 0}).vec({0, 1, 0}).u8(3).i32(0).i32(1).i32(2);
  // OpenMesh finds the binary data one byte off after a comment line.
  EXPECT_IMPORT_ERROR(dir.write("c.ply", "ply\nformat binary_little_endian 1.0\n" + v3 +
                                             "element face 1\nproperty list uchar int vertex_indices\n"
                                             "comment last\nend_header\n" + data.str()),
                      "c.ply:10: unsupported by OpenMesh's PLY reader: in a binary PLY the line before end_header");
  EXPECT_IMPORT_ERROR(dir.write("l.ply", "ply\nformat ascii 1.0\n" + v3 +
                                             "property list uchar float extra\nelement face 1\n"
                                             "property list uchar int vertex_indices\nend_header\n"),
                      "l.ply:3: unsupported by OpenMesh's PLY reader: list property 'extra' in element 'vertex'");
  EXPECT_IMPORT_ERROR(dir.write("p.ply", "ply\nformat ascii 1.0\n" + v3 +
                                             "element face 1\nproperty uchar flags\n"
                                             "property list uchar int vertex_indices\nend_header\n"),
                      "p.ply:9: unsupported by OpenMesh's PLY reader: face property 'flags' before vertex_indices");
  EXPECT_IMPORT_ERROR(dir.write("u.ply", "ply\nformat ascii 1.0\n" + v3 +
                                             "element face 1\nproperty list uint int vertex_indices\nend_header\n"),
                      "u.ply:8: list count type 'uint' is not read by OpenMesh's PLY reader");
  // OpenMesh loops for ever on a version it cannot read as a number.
  EXPECT_IMPORT_ERROR(dir.write("v.ply", "ply\nformat ascii one\n" + v3 + "end_header\n"),
                      "v.ply:2: malformed PLY version 'one'");
  EXPECT_IMPORT_ERROR(dir.write("w.ply", "ply\nformat ascii 1e500\n" + v3 + "end_header\n"),
                      "w.ply:2: malformed PLY version '1e500'");
}

TEST(ImportError, OffFaceColoursWithoutAColourHeader) {
  // Without COFF, OpenMesh reads the colour as the next face's vertex count.
  TempDir dir;
  EXPECT_IMPORT_ERROR(dir.write("c.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2 255 0 0\n3 1 3 2 0 255 0\n"),
                      "c.off:7: face 0 has more values than its 3 vertex indices");
  const Mesh m = io::read_mesh(
      dir.write("c2.off", "COFF\n4 2 0\n0 0 0 9 9 9\n1 0 0 9 9 9\n0 1 0 9 9 9\n1 1 0 9 9 9\n3 0 1 2 255 0 0\n3 1 3 2 0 255 0\n"));
  EXPECT_EQ(m.polygon_count(), 2u);
}

TEST(ImportError, OnlyOneLine) {
  // The messages stay on one line, whatever bytes the file holds.
  TempDir dir;
  const std::string msg = import_error(dir.write("z.off", std::string("OFF\n3 1 0\n0 0 0\n1 \x01\n\x7f 0\n0 1 0\n")));
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected a coordinate, got '?'"), std::string::npos) << msg;
}

}  // namespace
}  // namespace quadvis::test
