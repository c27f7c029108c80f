// io::write_mesh: every vertex and every polygon of a Mesh written to .ply/.obj/.off and read
// back by io::read_mesh as they were — including faces OpenMesh's halfedge mesh cannot hold —
// with the value as grey vertex colour, and in PLY as an exact float property.
#include "support/run.hpp"

#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadvis::test {
namespace {

using Indices = std::vector<std::uint32_t>;

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

Indices polygon(const Mesh& m, std::size_t k) {
  return {m.polygon_indices.begin() + m.polygon_offsets[k], m.polygon_indices.begin() + m.polygon_offsets[k + 1]};
}

/// A mesh no halfedge structure holds whole: edge 0–1 is in three triangles, one of them twice
/// (a duplicate face), plus a quad, a pentagon, an unreferenced vertex, and coordinates whose
/// text needs all 9 digits of a float.
Mesh awkward_mesh() {
  Mesh m;
  m.positions = {{0, 0, 0},      {1, 0, 0},       {0.5f, 1, 0},
                 {0.5f, -1, 0},  {0.5f, 0, 1},    {0.1f, 1e-7f, 123456.789f},
                 {-3.25f, 2.5f, 1.0f / 3.0f},     {9, 9, 9}};
  for (const Indices& p : {Indices{0, 1, 2}, Indices{1, 0, 3}, Indices{0, 1, 4}, Indices{0, 1, 2}, Indices{2, 5, 6, 3},
                           Indices{0, 3, 6, 5, 4}})
    m.add_polygon(p.data(), p.size());
  return m;
}

const std::vector<float> kValues{0.0f, 0.25f, 0.5f, 1.0f, 0.123456789f, 0.7f, 0.999f, 0.001f};

void expect_same_mesh(const Mesh& got, const Mesh& want, const std::string& what) {
  EXPECT_EQ(got.positions, want.positions) << what;
  ASSERT_EQ(got.polygon_count(), want.polygon_count()) << what;
  for (std::size_t k = 0; k < want.polygon_count(); ++k) EXPECT_EQ(polygon(got, k), polygon(want, k)) << what << " face " << k;
}

/// An 8-bit channel holding value v: the nearest level, so within half a level of v·255.
void expect_grey_level(int channel, float v, const std::string& what) {
  EXPECT_LE(std::fabs(double(channel) - double(v) * 255.0), 0.5 + 1e-4) << what;
}

class MeshExport : public ::testing::TestWithParam<const char*> {};

TEST_P(MeshExport, EveryVertexAndPolygonReadsBackExactlyEvenWhereAHalfedgeMeshWouldDropThem) {
  TempDir dir;
  const Mesh mesh = awkward_mesh();
  const auto path = dir / (std::string("out.") + GetParam());
  io::write_mesh(path, mesh, kValues);
  const Mesh back = io::read_mesh(path);
  expect_same_mesh(back, mesh, path.string());
  // All three faces on edge 0–1 and the duplicate are there, and OpenMesh could not hold them.
  EXPECT_GE(back.diagnostics.halfedge_rejected_faces, 2u);
  EXPECT_EQ(dir.files(), std::vector<std::string>{path.filename().string()});  // no temporary left behind
}

TEST_P(MeshExport, WithoutValuesTheMeshIsWrittenWithoutColours) {
  TempDir dir;
  const Mesh mesh = awkward_mesh();
  const auto path = dir / (std::string("plain.") + GetParam());
  io::write_mesh(path, mesh);
  expect_same_mesh(io::read_mesh(path), mesh, path.string());
  const std::string text = slurp(path);
  EXPECT_EQ(text.find("red"), std::string::npos);
  EXPECT_EQ(text.find("ambient_occlusion"), std::string::npos);
  EXPECT_NE(text.rfind("COFF", 0), 0u);
}

INSTANTIATE_TEST_SUITE_P(Formats, MeshExport, ::testing::Values("ply", "obj", "off", "PLY"));

TEST(MeshExportPly, ValueIsAnExactFloatPropertyAndTheNearestGreyLevel) {
  TempDir dir;
  const Mesh mesh = awkward_mesh();
  const auto path = dir / "ao.ply";
  io::write_mesh(path, mesh, kValues, "baked_ao");
  const std::string bytes = slurp(path);
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
      "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
      "property float baked_ao\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n";
  ASSERT_EQ(bytes.compare(0, header.size(), header), 0) << bytes.substr(0, header.size());
  // Vertex records: x y z (float), r g b (uchar), value (float): 19 bytes, little endian (this
  // machine's order, as the test runs on x86-64 only).
  const std::size_t record = 19;
  ASSERT_GE(bytes.size(), header.size() + mesh.vertex_count() * record);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const char* r = bytes.data() + header.size() + v * record;
    Vec3f p;
    std::memcpy(&p.x, r, 4);
    std::memcpy(&p.y, r + 4, 4);
    std::memcpy(&p.z, r + 8, 4);
    EXPECT_EQ(p, mesh.positions[v]) << "vertex " << v;
    const auto* rgb = reinterpret_cast<const unsigned char*>(r + 12);
    EXPECT_EQ(rgb[0], rgb[1]);
    EXPECT_EQ(rgb[1], rgb[2]);
    expect_grey_level(rgb[0], kValues[v], "vertex " + std::to_string(v));
    float value = 0;
    std::memcpy(&value, r + 15, 4);
    EXPECT_EQ(value, kValues[v]) << "vertex " << v;  // bit for bit
  }
}

TEST(MeshExportPly, PolygonsOfMoreThan255VerticesAreWrittenAsAsciiAndReadBack) {
  // Binary PLY, as OpenMesh writes it, counts a face's vertices in one byte.
  TempDir dir;
  Mesh mesh;
  Indices ring;
  for (std::uint32_t i = 0; i < 300; ++i) {
    const double a = 2 * M_PI * i / 300;
    mesh.positions.push_back({float(std::cos(a)), float(std::sin(a)), 0.0f});
    ring.push_back(i);
  }
  mesh.add_polygon(ring.data(), ring.size());
  const std::vector<float> values(300, 0.75f);
  io::write_mesh(dir / "ring.ply", mesh, values);
  EXPECT_EQ(slurp(dir / "ring.ply").rfind("ply\nformat ascii 1.0\n", 0), 0u);
  expect_same_mesh(io::read_mesh(dir / "ring.ply"), mesh, "ring.ply");
}

TEST(MeshExportObj, ValueIsTheExactFloatColourAfterThePosition) {
  TempDir dir;
  const Mesh mesh = awkward_mesh();
  io::write_mesh(dir / "ao.obj", mesh, kValues);
  std::istringstream in(slurp(dir / "ao.obj"));
  std::size_t v = 0, faces = 0;
  for (std::string line; std::getline(in, line);) {
    std::istringstream tokens(line);
    std::string key;
    tokens >> key;
    if (key == "f") ++faces;
    if (key != "v") continue;
    ASSERT_LT(v, kValues.size());
    std::vector<float> numbers;
    for (std::string t; tokens >> t;) numbers.push_back(std::strtof(t.c_str(), nullptr));
    ASSERT_EQ(numbers.size(), 6u) << line;
    EXPECT_EQ((Vec3f{numbers[0], numbers[1], numbers[2]}), mesh.positions[v]) << line;
    for (int c = 3; c < 6; ++c) EXPECT_EQ(numbers[c], kValues[v]) << line;
    ++v;
  }
  EXPECT_EQ(v, mesh.vertex_count());
  EXPECT_EQ(faces, mesh.polygon_count());
}

TEST(MeshExportOff, ValueIsTheNearestGreyLevelOfACoffFile) {
  TempDir dir;
  const Mesh mesh = awkward_mesh();
  io::write_mesh(dir / "ao.off", mesh, kValues);
  std::istringstream in(slurp(dir / "ao.off"));
  std::string magic;
  std::size_t nv = 0, nf = 0, ne = 0;
  in >> magic >> nv >> nf >> ne;
  EXPECT_EQ(magic, "COFF");
  ASSERT_EQ(nv, mesh.vertex_count());
  EXPECT_EQ(nf, mesh.polygon_count());
  for (std::size_t v = 0; v < nv; ++v) {
    Vec3f p;
    int r = -1, g = -1, b = -1;
    in >> p.x >> p.y >> p.z >> r >> g >> b;
    EXPECT_EQ(p, mesh.positions[v]) << "vertex " << v;
    EXPECT_TRUE(r == g && g == b) << "vertex " << v;
    expect_grey_level(r, kValues[v], "vertex " + std::to_string(v));
  }
}

TEST(MeshExportErrors, UnknownExtensionAndMissingFolderAreInputErrorsAndWriteNothing) {
  TempDir dir;
  const Mesh mesh = awkward_mesh();
  try {
    io::write_mesh(dir / "out.stl", mesh, kValues);
    ADD_FAILURE() << "no error for .stl";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown mesh output extension '.stl'"), std::string::npos) << e.what();
  }
  try {
    io::write_mesh(dir / "missing" / "out.ply", mesh, kValues);
    ADD_FAILURE() << "no error for a missing folder";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(dir.files().empty());
}

TEST(MeshExportErrors, AValueCountOtherThanTheVertexCountIsAProgrammingError) {
  TempDir dir;
  const std::vector<float> too_few(3, 0.5f);
  EXPECT_THROW(io::write_mesh(dir / "out.off", awkward_mesh(), too_few), std::invalid_argument);
  EXPECT_THROW(io::write_mesh(dir / "out.ply", awkward_mesh(), kValues, "two words"), std::invalid_argument);
  EXPECT_THROW(io::write_mesh(dir / "out.ply", awkward_mesh(), kValues, "red"), std::invalid_argument);
  EXPECT_TRUE(dir.files().empty());
}

TEST(MeshExportErrors, AnExistingFileIsReplacedWhole) {
  TempDir dir;
  const auto path = dir.write("out.off", "not a mesh, and longer than the mesh we are going to write there......");
  io::write_mesh(path, awkward_mesh(), kValues);
  expect_same_mesh(io::read_mesh(path), awkward_mesh(), "out.off");
  EXPECT_EQ(dir.files(), std::vector<std::string>{"out.off"});
}

}  // namespace
}  // namespace quadvis::test
