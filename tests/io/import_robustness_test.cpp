// Damaged files of every format: each read either gives a mesh that keeps the Mesh invariants
// or an InputError, never a crash, a hang or another exception. OpenMesh 9.0 alone crashes
// (assertions in its OM reader), hangs (PLY header, huge list counts) or reads uninitialised
// values on many of these.
#include "io/import_fixtures.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <random>

namespace quadvis::test {
namespace {

struct Seed {
  std::string name;  // with the extension that picks the reader
  std::string bytes;
};

std::string om_seed(const TempDir& dir) {
  using OmMesh = OpenMesh::PolyMesh_ArrayKernelT<>;
  OmMesh om;
  om.request_vertex_normals();
  std::vector<OmMesh::VertexHandle> v;
  for (const Vec3f& p : tetra_positions()) v.push_back(om.add_vertex({p.x, p.y, p.z}));
  for (const Triangle& t : tetra_faces()) om.add_face(v[t[0]], v[t[1]], v[t[2]]);
  for (const auto vh : om.vertices()) om.set_normal(vh, {0, 0, 1});
  const auto p = dir.path() / "seed.om";
  omlog().disable();  // the OM writer logs the bytes it wrote
  EXPECT_TRUE(OpenMesh::IO::write_mesh(om, p.string(), OpenMesh::IO::Options::VertexNormal));
  omlog().enable();
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<Seed> seeds(const TempDir& dir) {
  Bytes ply;
  ply.text("ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
           "property float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 4\n"
           "property list uchar int vertex_indices\nend_header\n");
  for (const Vec3f& p : tetra_positions()) ply.vec(p).vec({0, 0, 1});
  for (const Triangle& t : tetra_faces()) ply.u8(3).i32(static_cast<std::int32_t>(t[0])).i32(static_cast<std::int32_t>(t[1])).i32(static_cast<std::int32_t>(t[2]));
  Bytes off;
  off.text("OFF BINARY\n").i32(4).i32(4).i32(0);
  for (const Vec3f& p : tetra_positions()) off.vec(p);
  for (const Triangle& t : tetra_faces()) off.i32(3).i32(static_cast<std::int32_t>(t[0])).i32(static_cast<std::int32_t>(t[1])).i32(static_cast<std::int32_t>(t[2]));
  return {
      {"a.off", "NOFF\n4 4 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n0 0 1 0 0 1\n3 0 2 1\n3 0 1 3\n4 0 3 2 2\n3 1 2 3\n"},
      {"b.off", off.str()},
      {"a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 1\nvt 0 0\nf 1//1 3//1 2//1\nf 1/1/1 2/1/1 4/1/1\n"
                "f -4 -1 -2 -2\nf 2 3 4\n"},
      {"a.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 4\nproperty list uchar int vertex_indices\nproperty uchar red\nend_header\n"
                "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1 9\n3 0 1 3 9\n3 0 3 2 9\n3 1 2 3 9\n"},
      {"b.ply", ply.str()},
      {"a.stl", ascii_stl(tetra_corners())},
      {"b.stl", binary_stl(tetra_corners())},
      {"c.om", om_seed(dir)},
  };
}

/// Reads `bytes` as file `name`: a valid mesh or an InputError pass; anything else fails.
void read_damaged(const TempDir& dir, const std::string& name, const std::string& bytes, const std::string& what) {
  const auto p = dir.write(name, bytes);
  try {
    const Mesh m = io::read_mesh(p);
    expect_mesh_invariants(m);
    EXPECT_GT(m.polygon_count(), 0u) << what;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(p.string() + ":", 0), 0u) << what << ": message does not name the file: " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << what << ": " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": unexpected exception " << e.what();
  }
}

TEST(ImportRobustness, EveryTruncationIsAnErrorOrAValidMesh) {
  TempDir dir;
  // Every length through the headers and first records, every 5th beyond (file writes are
  // what this test spends its time on).
  for (const Seed& s : seeds(dir))
    for (std::size_t n = 0; n < s.bytes.size(); n += n < 256 ? 1 : 5)
      read_damaged(dir, s.name, s.bytes.substr(0, n), s.name + " cut to " + std::to_string(n) + " bytes");
}

TEST(ImportRobustness, DamagedBytesAreAnErrorOrAValidMesh) {
  TempDir dir;
  std::mt19937 rng(20240607);  // fixed: the same damage every run
  const char* tokens[] = {"nan", "-1", "99999", "1e50", "x", " ", "\n", "0", "4294967295", "-2147483648", "#", "\r"};
  for (const Seed& s : seeds(dir)) {
    for (int trial = 0; trial < 200; ++trial) {
      std::string d = s.bytes;
      switch (trial % 3) {
        case 0:  // overwrite a few bytes
          for (int k = 0; k < 1 + trial % 4; ++k) d[rng() % d.size()] = static_cast<char>(rng());
          break;
        case 1:  // insert a troublesome token
          d.insert(rng() % d.size(), tokens[rng() % std::size(tokens)]);
          break;
        default:  // delete a run of bytes
          d.erase(rng() % d.size(), rng() % 16);
      }
      read_damaged(dir, s.name, d, s.name + " damage trial " + std::to_string(trial));
    }
  }
}

}  // namespace
}  // namespace quadvis::test
