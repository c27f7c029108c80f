// The saved quad-BVH (.qbvh, bvh_file.hpp): a loaded tree answers every ray exactly as the tree it
// was saved from, on every kernel path; the bytes are deterministic; and every damaged, stale or
// crafted file is refused with its message: truncation at many lengths, a flipped bit in every
// header byte and at many places of every section, files with correct checksums but inconsistent
// content (checksums recomputed here), another mesh (one vertex moved by one ulp), an empty mesh.
#include "bvh/qbvh_impl.hpp"
#include "bvh/wide_node.hpp"
#include "support/meshes.hpp"
#include "support/rays.hpp"
#include "support/real_meshes.hpp"
#include "support/run.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace quadvis {
namespace {

namespace fs = std::filesystem;

constexpr std::size_t kHeader = 128;

// ------------------------------------------------------------------------------ helpers

std::string bytes_of(const fs::path& p) { return test::read_file(p); }

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), std::streamsize(bytes.size()));
  ASSERT_TRUE(out.good()) << p;
}

template <class T>
T field(const std::string& b, std::size_t offset) {
  T v;
  std::memcpy(&v, b.data() + offset, sizeof v);
  return v;
}
template <class T>
void set_field(std::string& b, std::size_t offset, T v) {
  std::memcpy(b.data() + offset, &v, sizeof v);
}

/// Recomputes both checksums, as a forger would: what is refused after this is refused by the
/// structure checks, not by the checksums.
void reseal(std::string& b) {
  set_field<std::uint64_t>(b, 112, bvh::XxHash64::of(b.data() + kHeader, b.size() - kHeader));
  set_field<std::uint64_t>(b, 120, bvh::XxHash64::of(b.data(), 120));
}

/// The InputError message load_qbvh gives for `bytes`, "" when it loads.
std::string load_error(const Mesh& mesh, const fs::path& p) {
  try {
    (void)load_qbvh(mesh, p, Isa::scalar);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
std::string load_error_of(const Mesh& mesh, const test::TempDir& dir, const std::string& bytes) {
  const fs::path p = dir / "crafted.qbvh";
  write_bytes(p, bytes);
  return load_error(mesh, p);
}

/// Expects `message` to be "<file>: ..." and to contain `part`.
#define EXPECT_REFUSED(message, file, part)                                                         \
  do {                                                                                              \
    const std::string m_ = (message);                                                               \
    EXPECT_EQ(m_.rfind((file).string() + ": ", 0), 0u) << "message: '" << m_ << "'";                \
    EXPECT_NE(m_.find(part), std::string::npos) << "expected '" << (part) << "' in '" << m_ << "'"; \
  } while (0)

std::vector<Ray> rays_for(const Mesh& mesh, std::uint64_t seed) {
  std::vector<Ray> rays = test::random_rays(mesh, 3000, seed);
  const std::vector<Ray> aimed = test::rays_at_vertices_and_edges(mesh, true, seed + 1);
  rays.insert(rays.end(), aimed.begin(), aimed.end());
  // Rays leaving vertices (the skip rule reads the mesh's positions), as AO casts them.
  std::uint64_t state = seed * 2654435761u + 1;
  const std::size_t step = std::max<std::size_t>(1, mesh.positions.size() / 2000);
  for (std::uint32_t v = 0; v < mesh.positions.size(); v += std::uint32_t(step)) {
    Ray r;
    r.origin = mesh.positions[v];
    r.dir = test::random_direction(state);
    r.skip_vertex = v;
    rays.push_back(r);
  }
  // ... and leaving face centroids.
  for (std::uint32_t t = 0; t < mesh.triangles.size(); t += std::uint32_t(std::max<std::size_t>(1, mesh.triangles.size() / 1000))) {
    const Triangle& tri = mesh.triangles[t];
    Ray r;
    r.origin = (mesh.positions[tri[0]] + mesh.positions[tri[1]] + mesh.positions[tri[2]]) * (1.0f / 3.0f);
    r.dir = test::random_direction(state);
    r.skip_triangle = t;
    rays.push_back(r);
  }
  return rays;
}

std::uint32_t bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

/// Both queries of `got` and `want` agree bit for bit on every ray.
void expect_same_answers(const Tracer& got, const Tracer& want, const std::vector<Ray>& rays) {
  std::vector<std::uint8_t> occ(rays.size()), occ_want(rays.size());
  std::vector<Hit> hit(rays.size()), hit_want(rays.size());
  got.occluded(rays, occ);
  want.occluded(rays, occ_want);
  got.intersect(rays, hit);
  want.intersect(rays, hit_want);
  std::size_t hits = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(occ[i], occ_want[i]) << got.name() << " ray " << i;
    ASSERT_EQ(hit[i].triangle, hit_want[i].triangle) << got.name() << " ray " << i;
    ASSERT_EQ(bits(hit[i].t), bits(hit_want[i].t)) << got.name() << " ray " << i;
    ASSERT_EQ(bits(hit[i].u), bits(hit_want[i].u)) << got.name() << " ray " << i;
    ASSERT_EQ(bits(hit[i].v), bits(hit_want[i].v)) << got.name() << " ray " << i;
    hits += occ[i];
  }
  EXPECT_GT(hits, 0u) << "a ray set that hits nothing tests little";
}

void expect_same_shape(const BvhStats& a, const BvhStats& b) {
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.inner_nodes, b.inner_nodes);
  EXPECT_EQ(a.leaves, b.leaves);
  EXPECT_EQ(a.max_leaf_depth, b.max_leaf_depth);
  EXPECT_EQ(a.mean_leaf_depth, b.mean_leaf_depth);
  EXPECT_EQ(a.mean_leaf_size, b.mean_leaf_size);
  EXPECT_EQ(a.sah_cost, b.sah_cost);
  EXPECT_EQ(a.node_bytes, b.node_bytes);
  EXPECT_EQ(a.triangle_bytes, b.triangle_bytes);
}

/// Saves the tree of `mesh`, loads it on every kernel path and compares with the built tree.
void round_trip(const Mesh& mesh, const BuildOptions& options = {}) {
  const test::TempDir dir;
  const fs::path file = dir / "tree.qbvh";
  const auto built = Qbvh::build(mesh, options, Isa::scalar);
  save_qbvh(*built, file);
  EXPECT_EQ(fs::file_size(file), kHeader + built->stats().node_bytes + built->stats().triangle_bytes);
  const std::vector<Ray> rays = rays_for(mesh, 7);
  for (const Isa isa : available_isas()) {
    SCOPED_TRACE(isa_name(isa));
    const auto loaded = load_qbvh(mesh, file, isa);
    EXPECT_EQ(loaded->isa(), isa);
    EXPECT_EQ(loaded->stats().build_ms, 0.0);
    EXPECT_GT(loaded->stats().load_ms, 0.0);
    expect_same_shape(loaded->stats(), built->stats());
    const auto built_here = Qbvh::build(mesh, options, isa);
    expect_same_answers(*loaded, *built_here, rays);
  }
  const QbvhFileInfo info = read_qbvh_info(file);
  EXPECT_EQ(info.version, kQbvhFormatVersion);
  EXPECT_EQ(info.options.max_leaf_size, options.max_leaf_size);
  EXPECT_EQ(info.options.bins, options.bins);
  EXPECT_EQ(info.mesh_triangles, mesh.triangles.size());
  EXPECT_EQ(info.mesh_vertices, mesh.positions.size());
  EXPECT_EQ(info.mesh_fingerprint, mesh_fingerprint(mesh));
  EXPECT_EQ(info.file_bytes, fs::file_size(file));
  EXPECT_TRUE(info.mapped);
  expect_same_shape(info.stats, built->stats());
  // A loaded tree saves to the same bytes.
  const auto loaded = load_qbvh(mesh, file);
  save_qbvh(*loaded, dir / "again.qbvh");
  EXPECT_EQ(bytes_of(dir / "again.qbvh"), bytes_of(file));
}

/// A small mesh and its saved tree, for the corruption tests.
struct Fixture {
  Mesh mesh = scenes::icosphere(2);  // 320 triangles: a tree with inner nodes and many leaves
  test::TempDir dir;
  fs::path file = dir / "sphere.qbvh";
  std::string bytes;
  Fixture() {
    save_qbvh(*Qbvh::build(mesh), file);
    bytes = bytes_of(file);
  }
  std::uint64_t nodes() const { return field<std::uint64_t>(bytes, 80); }
  std::uint64_t blocks_offset() const { return field<std::uint64_t>(bytes, 88); }
  std::uint64_t blocks() const { return field<std::uint64_t>(bytes, 96); }
  bvh::WideNode4 node(const std::string& b, std::size_t i) const {
    return field<bvh::WideNode4>(b, kHeader + i * sizeof(bvh::WideNode4));
  }
  void set_node(std::string& b, std::size_t i, const bvh::WideNode4& n) const {
    set_field(b, kHeader + i * sizeof(bvh::WideNode4), n);
  }
  bvh::Tri4 block(const std::string& b, std::size_t i) const {
    return field<bvh::Tri4>(b, blocks_offset() + i * sizeof(bvh::Tri4));
  }
  void set_block(std::string& b, std::size_t i, const bvh::Tri4& t) const {
    set_field(b, blocks_offset() + i * sizeof(bvh::Tri4), t);
  }
  /// The first slot of node `n` of kind leaf (true) or inner (false); -1 if none.
  int slot(const bvh::WideNode4& n, bool leaf) const {
    for (int i = 0; i < 4; ++i)
      if (n.child[i] != bvh::kEmptySlot && bool(n.child[i] & bvh::kLeafBit) == leaf) return i;
    return -1;
  }
};

// ------------------------------------------------------------------------------ the hash

TEST(XxHash64, KnownAnswers) {
  // The reference values of xxHash's XXH64 (seed 0).
  EXPECT_EQ(bvh::XxHash64::of("", 0), 0xEF46DB3751D8E999ull);
  EXPECT_EQ(bvh::XxHash64::of("abc", 3), 0x44BC2CF5AD770999ull);
  const char* s = "Nobody inspects the spammish repetition";  // 39 bytes: the 32-byte stripe path
  EXPECT_EQ(bvh::XxHash64::of(s, std::strlen(s)), 0xFBCEA83C8A378BF1ull);
}

TEST(XxHash64, StreamingEqualsOneShot) {
  std::vector<unsigned char> data(1000);
  std::mt19937 rng(3);
  for (auto& c : data) c = static_cast<unsigned char>(rng());
  for (const std::size_t n : {0u, 1u, 31u, 32u, 33u, 64u, 100u, 999u, 1000u}) {
    const std::uint64_t want = bvh::XxHash64::of(data.data(), n, 42);
    for (std::size_t cut = 0; cut <= n; cut += 7) {
      bvh::XxHash64 h(42);
      h.update(data.data(), cut);
      for (std::size_t i = cut; i < n; i += 13) h.update(data.data() + i, std::min<std::size_t>(13, n - i));
      ASSERT_EQ(h.digest(), want) << n << " split at " << cut;
    }
  }
}

// ------------------------------------------------------------------------------ round trips

TEST(QbvhFile, RoundTripRealMesh) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  round_trip(io::read_mesh(path));
}

TEST(QbvhFile, RoundTripGeneratedScenes) {
  {
    SCOPED_TRACE("icosphere");
    round_trip(scenes::icosphere(3));
  }
  {
    SCOPED_TRACE("city block");
    round_trip(scenes::city_block(4));
  }
  {
    SCOPED_TRACE("floor with wall (non-manifold)");
    round_trip(scenes::floor_with_wall(8));
  }
  {
    SCOPED_TRACE("random soup");
    round_trip(test::random_soup(3000, 11));
  }
  {
    SCOPED_TRACE("seam scene (coincident layers)");
    round_trip(test::seam_scene(8).mesh);
  }
  {
    SCOPED_TRACE("one triangle (a root with one leaf slot)");
    round_trip(test::make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}));
  }
}

TEST(QbvhFile, RoundTripBuilderOptions) {
  const Mesh mesh = scenes::torus(2.0f, 0.5f, 48, 24);
  round_trip(mesh, {1, 2});
  round_trip(mesh, {16, 64});
  round_trip(mesh, {7, 9});
}

TEST(QbvhFile, RoundTripZeroAreaTriangles) {
  // Zero-area triangles are not in the tree; the file must still know they are in the mesh.
  Mesh mesh = scenes::icosphere(1);
  const auto v = std::uint32_t(mesh.positions.size());
  mesh.positions.push_back({5, 5, 5});
  const std::uint32_t degenerate[] = {0, v, v};
  mesh.add_polygon(degenerate, 3);
  diagnose(mesh);
  round_trip(mesh);
}

TEST(QbvhFile, EmptyMeshAndAllDegenerate) {
  const test::TempDir dir;
  Ray r;
  r.dir = {0, 0, 1};
  {
    const Mesh empty;
    save_qbvh(*Qbvh::build(empty), dir / "empty.qbvh");
    EXPECT_EQ(fs::file_size(dir / "empty.qbvh"), kHeader);
    const auto loaded = load_qbvh(empty, dir / "empty.qbvh");
    EXPECT_FALSE(loaded->occluded(r));
    EXPECT_FALSE(loaded->intersect(r).hit());
    EXPECT_EQ(loaded->stats().triangles, 0u);
    // ... and refused for a mesh with triangles, and a real tree refused for the empty mesh.
    EXPECT_REFUSED(load_error(scenes::icosphere(1), dir / "empty.qbvh"), dir / "empty.qbvh",
                   "stale: built for another mesh (triangle count differs: the file's mesh had 0, this one has 80");
    save_qbvh(*Qbvh::build(scenes::icosphere(1)), dir / "sphere.qbvh");
    EXPECT_REFUSED(load_error(empty, dir / "sphere.qbvh"), dir / "sphere.qbvh",
                   "stale: built for another mesh (triangle count differs: the file's mesh had 80, this one has 0");
  }
  {
    const Mesh flat = test::make_mesh({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 1, 2}});
    save_qbvh(*Qbvh::build(flat), dir / "flat.qbvh");
    const auto loaded = load_qbvh(flat, dir / "flat.qbvh");
    r.origin = {1, -1, 0};
    r.dir = {0, 1, 0};
    EXPECT_FALSE(loaded->occluded(r));
  }
}

TEST(QbvhFile, SameBytesForAnyThreadCount) {
  const Mesh mesh = test::random_soup(20000, 5);
  const test::TempDir dir;
  {
    const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    save_qbvh(*Qbvh::build(mesh), dir / "one.qbvh");
  }
  save_qbvh(*Qbvh::build(mesh), dir / "all.qbvh");
  EXPECT_EQ(bytes_of(dir / "one.qbvh"), bytes_of(dir / "all.qbvh"));
}

TEST(QbvhFile, TracesAfterTheFileIsReplacedOrRemoved) {
  // The mapping keeps the bytes alive: save renames a new file over the old, and an unlinked file
  // stays readable to whoever mapped it.
  const Mesh mesh = scenes::icosphere(3);
  const test::TempDir dir;
  const fs::path file = dir / "tree.qbvh";
  save_qbvh(*Qbvh::build(mesh), file);
  const auto loaded = load_qbvh(mesh, file);
  save_qbvh(*Qbvh::build(test::random_soup(100, 1)), file);
  fs::remove(file);
  expect_same_answers(*loaded, *Qbvh::build(mesh), rays_for(mesh, 3));
}

TEST(QbvhFile, SaveRefusesMissingFolderAndLeavesNothing) {
  const test::TempDir dir;
  const Mesh mesh = scenes::icosphere(1);
  const auto bvh = Qbvh::build(mesh);
  EXPECT_THROW(save_qbvh(*bvh, dir / "missing" / "t.qbvh"), InputError);
  EXPECT_THROW(save_qbvh(*bvh, dir.path()), InputError);
  EXPECT_TRUE(dir.files().empty());
  save_qbvh(*bvh, dir / "t.qbvh");
  EXPECT_EQ(dir.files(), std::vector<std::string>{"t.qbvh"});  // no temporary left
}

// ------------------------------------------------------------------------------ refused files

TEST(QbvhFile, UnreadableFiles) {
  const Mesh mesh = scenes::icosphere(1);
  const test::TempDir dir;
  EXPECT_REFUSED(load_error(mesh, dir / "none.qbvh"), dir / "none.qbvh", "no such file");
  EXPECT_REFUSED(load_error(mesh, dir.path()), dir.path(), "is a directory");
  write_bytes(dir / "mesh.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_REFUSED(load_error(mesh, dir / "mesh.off"), dir / "mesh.off", "not a quadvis BVH file");
  EXPECT_REFUSED(load_error(mesh, "/dev/null"), fs::path("/dev/null"), "not a regular file");
  write_bytes(dir / "empty.qbvh", "");
  EXPECT_REFUSED(load_error(mesh, dir / "empty.qbvh"), dir / "empty.qbvh", "empty file");
  EXPECT_THROW(read_qbvh_info(dir / "none.qbvh"), InputError);
}

TEST(QbvhFile, TruncatedAtManyLengths) {
  const Fixture f;
  const std::size_t size = f.bytes.size();
  std::vector<std::size_t> lengths;
  for (std::size_t n = 1; n <= 130; ++n) lengths.push_back(n);
  for (std::size_t n = 131; n < size; n += 97) lengths.push_back(n);
  lengths.push_back(f.blocks_offset());
  lengths.push_back(size - 1);
  for (const std::size_t n : lengths) {
    SCOPED_TRACE(n);
    const std::string m = load_error_of(f.mesh, f.dir, f.bytes.substr(0, n));
    const fs::path p = f.dir / "crafted.qbvh";
    if (n < 128)
      EXPECT_REFUSED(m, p, "truncated (expected at least 128 bytes of header, file has " + std::to_string(n) + ")");
    else
      EXPECT_REFUSED(m, p, "truncated (expected " + std::to_string(size) + " bytes, file has " + std::to_string(n) + ")");
  }
  EXPECT_REFUSED(load_error_of(f.mesh, f.dir, f.bytes + std::string(5, '\0')), f.dir / "crafted.qbvh",
                 "5 bytes after the end of the BVH (expected " + std::to_string(size) + " bytes, file has " +
                     std::to_string(size + 5) + ")");
}

TEST(QbvhFile, EveryHeaderBitFlipped) {
  const Fixture f;
  const fs::path p = f.dir / "crafted.qbvh";
  for (std::size_t byte = 0; byte < kHeader; ++byte)
    for (int bit = 0; bit < 8; ++bit) {
      SCOPED_TRACE("byte " + std::to_string(byte) + " bit " + std::to_string(bit));
      std::string b = f.bytes;
      b[byte] = char(b[byte] ^ (1 << bit));
      const std::string m = load_error_of(f.mesh, f.dir, b);
      if (byte < 8)
        EXPECT_REFUSED(m, p, "not a quadvis BVH file");
      else if (byte < 12 || (byte >= 20 && byte < 26))
        EXPECT_REFUSED(m, p, "built on a different ABI");
      else if (byte < 16)
        EXPECT_REFUSED(m, p, "unsupported .qbvh format version " + std::to_string(field<std::uint32_t>(b, 12)) +
                                 " (this quadvis reads version 1)");
      else
        EXPECT_REFUSED(m, p, "checksum mismatch in the header (the file is corrupted)");
    }
}

TEST(QbvhFile, BitsFlippedInEverySection) {
  const Fixture f;
  const fs::path p = f.dir / "crafted.qbvh";
  std::mt19937_64 rng(9);
  const std::size_t nodes_end = kHeader + f.nodes() * sizeof(bvh::WideNode4);
  ASSERT_GT(f.nodes(), 1u);
  ASSERT_GT(f.blocks(), 1u);
  std::vector<std::size_t> positions;
  for (std::size_t i = kHeader; i < nodes_end; i += 13) positions.push_back(i);  // every field of several nodes
  for (std::size_t i = f.blocks_offset(); i < f.bytes.size(); i += 29) positions.push_back(i);
  positions.push_back(f.bytes.size() - 1);
  for (const std::size_t i : positions) {
    SCOPED_TRACE(i);
    std::string b = f.bytes;
    b[i] = char(b[i] ^ (1 << (rng() % 8)));
    EXPECT_REFUSED(load_error_of(f.mesh, f.dir, b), p, "checksum mismatch in the nodes and triangle blocks");
  }
}

TEST(QbvhFile, CraftedHeaderWithCorrectChecksums) {
  const Fixture f;
  const fs::path p = f.dir / "crafted.qbvh";
  const auto crafted = [&](std::size_t offset, auto value) {
    std::string b = f.bytes;
    set_field(b, offset, value);
    reseal(b);
    return load_error_of(f.mesh, f.dir, b);
  };
  EXPECT_REFUSED(crafted(12, std::uint32_t(2)), p, "unsupported .qbvh format version 2 (this quadvis reads version 1)");
  EXPECT_REFUSED(crafted(8, std::uint32_t(0x04030201)), p, "built on a different ABI (the other byte order)");
  EXPECT_REFUSED(crafted(20, std::uint16_t(256)), p, "built on a different ABI (node size 256 there, 128 here)");
  EXPECT_REFUSED(crafted(22, std::uint16_t(176)), p, "built on a different ABI (triangle block size 176 there, 160 here)");
  EXPECT_REFUSED(crafted(16, std::uint32_t(256)), p, "inconsistent header (header size 256)");
  EXPECT_REFUSED(crafted(28, std::uint32_t(0)), p, "inconsistent header (max_leaf_size 0)");
  EXPECT_REFUSED(crafted(32, std::uint32_t(65)), p, "inconsistent header (bins 65)");
  EXPECT_REFUSED(crafted(36, std::uint32_t(1)), p, "inconsistent header (reserved fields not zero)");
  EXPECT_REFUSED(crafted(72, std::uint64_t(192)), p, "inconsistent header (nodes at offset 192)");
  EXPECT_REFUSED(crafted(80, f.nodes() + 1), p, "inconsistent header (blocks at offset");
  EXPECT_REFUSED(crafted(80, ~std::uint64_t(0)), p, "inconsistent header (a count beyond 2^40)");
  EXPECT_REFUSED(crafted(96, f.blocks() - 1), p, "inconsistent header (file size");
  EXPECT_REFUSED(crafted(104, std::uint64_t(f.bytes.size() + 160)), p, "inconsistent header (file size");
  // Header counts the mesh cannot check: the structure does.
  EXPECT_REFUSED(crafted(64, field<std::uint64_t>(f.bytes, 64) - 1), p,
                 "inconsistent structure (the blocks hold 320 triangles, the header says 319)");
  // The mesh's counts and fingerprint: stale.
  EXPECT_REFUSED(crafted(40, std::uint64_t(321)), p, "stale: built for another mesh (triangle count differs");
  EXPECT_REFUSED(crafted(48, std::uint64_t(1)), p, "stale: built for another mesh (vertex count differs");
  EXPECT_REFUSED(crafted(56, std::uint64_t(12345)), p, "stale: built for another mesh (same counts, but");
  // A consistent header for a file one block shorter: a leaf now names a block beyond the end.
  {
    std::string b = f.bytes.substr(0, f.bytes.size() - sizeof(bvh::Tri4));
    set_field(b, 96, f.blocks() - 1);
    set_field<std::uint64_t>(b, 104, b.size());
    reseal(b);
    EXPECT_REFUSED(load_error_of(f.mesh, f.dir, b), p, "inconsistent structure");
  }
}

TEST(QbvhFile, CraftedStructureWithCorrectChecksums) {
  const Fixture f;
  const fs::path p = f.dir / "crafted.qbvh";
  const bvh::WideNode4 root = f.node(f.bytes, 0);
  const int inner = f.slot(root, false);
  ASSERT_GE(inner, 0) << "the root of a 320-triangle tree has inner children";
  const auto with_root = [&](const std::function<void(bvh::WideNode4&)>& change) {
    std::string b = f.bytes;
    bvh::WideNode4 n = root;
    change(n);
    f.set_node(b, 0, n);
    reseal(b);
    return load_error_of(f.mesh, f.dir, b);
  };
  const std::string n = std::to_string(f.nodes());
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.child[inner] = std::uint32_t(f.nodes()); }), p,
                 "inconsistent structure (node 0 slot " + std::to_string(inner) + ": child " + n + " out of range (" + n +
                     " nodes))");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.child[inner] = 0x7FFFFFFFu; }), p, "out of range");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.child[inner] = 0; }), p, "is not after its parent");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) {
                   for (int i = 0; i < 4; ++i)
                     if (i != inner && r.child[i] != bvh::kEmptySlot && !(r.child[i] & bvh::kLeafBit)) {
                       r.child[i] = r.child[inner];  // a DAG: one subtree twice (and another unreached)
                       return;
                     }
                   r.child[3] = r.child[inner];
                   r.lo_x[3] = r.lo_x[inner], r.lo_y[3] = r.lo_y[inner], r.lo_z[3] = r.lo_z[inner];
                   r.hi_x[3] = r.hi_x[inner], r.hi_y[3] = r.hi_y[inner], r.hi_z[3] = r.hi_z[inner];
                 }),
                 p, "has two parents");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.blocks[inner] = 1; }), p, "an inner child with blocks");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.hi_x[inner] = r.lo_x[inner] - 1; }), p,
                 "a box that is not finite and ordered");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.lo_y[inner] = NAN; }), p, "a box that is not finite and ordered");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.hi_z[inner] = r.lo_z[inner]; }), p, "outside");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) { r.pad[5] = 1; }), p, "padding not zero");
  EXPECT_REFUSED(with_root([&](bvh::WideNode4& r) {
                   for (int i = 0; i < 4; ++i) r.child[i] = bvh::kEmptySlot, r.blocks[i] = 0;
                   for (int i = 0; i < 4; ++i) r.lo_x[i] = r.lo_y[i] = r.lo_z[i] = INFINITY;
                   for (int i = 0; i < 4; ++i) r.hi_x[i] = r.hi_y[i] = r.hi_z[i] = -INFINITY;
                 }),
                 p, "node 0 has no children");

  // A leaf: find a node with a leaf slot.
  std::size_t leaf_node = 0;
  int leaf = -1;
  for (; leaf_node < f.nodes() && leaf < 0; ++leaf_node) leaf = f.slot(f.node(f.bytes, leaf_node), true);
  --leaf_node;
  ASSERT_GE(leaf, 0);
  const auto with_leaf_node = [&](const std::function<void(bvh::WideNode4&)>& change) {
    std::string b = f.bytes;
    bvh::WideNode4 x = f.node(b, leaf_node);
    change(x);
    f.set_node(b, leaf_node, x);
    reseal(b);
    return load_error_of(f.mesh, f.dir, b);
  };
  EXPECT_REFUSED(with_leaf_node([&](bvh::WideNode4& x) { x.child[leaf] = bvh::kLeafBit | std::uint32_t(f.blocks()); }),
                 p, "leaf blocks");
  EXPECT_REFUSED(with_leaf_node([&](bvh::WideNode4& x) { x.child[leaf] = bvh::kLeafBit | 0x7FFFFFF0u; }), p, "leaf blocks");
  EXPECT_REFUSED(with_leaf_node([&](bvh::WideNode4& x) { x.blocks[leaf] = 0; }), p, "a leaf of 0 blocks");
  EXPECT_REFUSED(with_leaf_node([&](bvh::WideNode4& x) { x.blocks[leaf] = 200; }), p, "a leaf of 200 blocks");
  EXPECT_REFUSED(with_leaf_node([&](bvh::WideNode4& x) {
                   x.child[leaf] = bvh::kEmptySlot;  // an "empty" slot still holding its box and blocks
                 }),
                 p, "an empty slot with");
  EXPECT_REFUSED(with_leaf_node([&](bvh::WideNode4& x) { x.lo_x[leaf] = x.hi_x[leaf]; }), p, "outside");

  // Blocks: ids, coordinates, duplicates.
  const auto with_block = [&](std::size_t i, const std::function<void(bvh::Tri4&)>& change) {
    std::string b = f.bytes;
    bvh::Tri4 t = f.block(b, i);
    change(t);
    f.set_block(b, i, t);
    reseal(b);
    return load_error_of(f.mesh, f.dir, b);
  };
  EXPECT_REFUSED(with_block(0, [](bvh::Tri4& t) { t.id[1] = 320; }), p, "block 0 lane 1: triangle 320 of a mesh of 320");
  EXPECT_REFUSED(with_block(0, [](bvh::Tri4& t) { t.id[2] = 0xFFFFFFFFu; }), p, "of a mesh of 320");
  // A block whose first three lanes hold three different triangles.
  std::size_t full = 0;
  for (; full < f.blocks(); ++full) {
    const bvh::Tri4 t = f.block(f.bytes, full);
    if (t.id[0] != t.id[1] && t.id[1] != t.id[2] && t.id[0] != t.id[2]) break;
  }
  ASSERT_LT(full, f.blocks());
  const std::string in_full = "block " + std::to_string(full);
  // A corner moved within its leaf's box (halfway to another corner): not the mesh's vertex.
  EXPECT_REFUSED(with_block(full,
                            [](bvh::Tri4& t) {
                              for (int k = 0; k < 3; ++k)
                                if (t.a[k][2] != t.b[k][2]) {
                                  t.a[k][2] = 0.5f * (t.a[k][2] + t.b[k][2]);
                                  return;
                                }
                            }),
                 p, in_full + " lane 2: not the vertices of triangle");
  EXPECT_REFUSED(with_block(full, [](bvh::Tri4& t) { std::swap(t.id[1], t.id[2]); }), p,
                 in_full + " lane 1: not the vertices of triangle");
  // Lane 1 made to name lane 2's triangle (with its vertices): one triangle twice, another missing.
  EXPECT_REFUSED(with_block(full,
                            [](bvh::Tri4& t) {
                              t.id[1] = t.id[2];
                              for (int k = 0; k < 3; ++k) t.a[k][1] = t.a[k][2], t.b[k][1] = t.b[k][2], t.c[k][1] = t.c[k][2];
                            }),
                 p, "stored twice");
}

TEST(QbvhFile, RandomCraftedFilesAreRefusedOrAnswerCorrectly) {
  // Any single-byte change with both checksums recomputed is refused, or else (it changed nothing
  // a ray could notice, such as a child box grown within its parent's) answers as the built tree.
  const Fixture f;
  const auto built = Qbvh::build(f.mesh, {}, Isa::scalar);
  const std::vector<Ray> rays = rays_for(f.mesh, 5);
  std::mt19937_64 rng(21);
  std::size_t accepted = 0;
  for (int trial = 0; trial < 600; ++trial) {
    std::string b = f.bytes;
    const std::size_t i = rng() % b.size();
    b[i] = char(rng());
    reseal(b);
    const fs::path p = f.dir / "crafted.qbvh";
    write_bytes(p, b);
    std::unique_ptr<Qbvh> loaded;
    try {
      loaded = load_qbvh(f.mesh, p, Isa::scalar);
    } catch (const InputError&) {
      continue;
    }
    ++accepted;
    SCOPED_TRACE("byte " + std::to_string(i));
    expect_same_answers(*loaded, *built, rays);
  }
  EXPECT_LT(accepted, 600u);
}

TEST(QbvhFile, StaleForAnotherMesh) {
  const Fixture f;
  {
    Mesh moved = f.mesh;  // one vertex moved by one ulp
    moved.positions[17].y = std::nextafter(moved.positions[17].y, INFINITY);
    EXPECT_REFUSED(load_error(moved, f.file), f.file,
                   "stale: built for another mesh (same counts, but vertex positions or triangle indices differ");
  }
  {
    Mesh reordered = f.mesh;  // the same triangle with its corners rotated
    Triangle& t = reordered.triangles[5];
    t = {t[1], t[2], t[0]};
    EXPECT_REFUSED(load_error(reordered, f.file), f.file, "fingerprints do not match");
  }
  {
    Mesh more = f.mesh;  // an unreferenced vertex more
    more.positions.push_back({9, 9, 9});
    EXPECT_REFUSED(load_error(more, f.file), f.file,
                   "stale: built for another mesh (vertex count differs: the file's mesh had 162, this one has 163)");
  }
  EXPECT_REFUSED(load_error(scenes::icosphere(3), f.file), f.file,
                 "stale: built for another mesh (triangle count differs: the file's mesh had 320, this one has 1280)");
  EXPECT_EQ(load_error(f.mesh, f.file), "");
}

}  // namespace
}  // namespace quadvis

namespace quadvis {
namespace {

// Not a check: the figures of the README ("load vs build"), best of 7 runs, printed. Run with
//   bvh_file_test --gtest_also_run_disabled_tests --gtest_filter='*LoadVersusBuild*'
// and QUADVIS_BVHFILE_MESHES="a.off:b.ply" (default: armadillo from the real meshes).
TEST(QbvhFile, DISABLED_LoadVersusBuildTimes) {
  std::vector<fs::path> meshes;
  if (const char* list = std::getenv("QUADVIS_BVHFILE_MESHES")) {
    std::string s = list;
    for (std::size_t start = 0; start <= s.size();) {
      const std::size_t end = std::min(s.find(':', start), s.size());
      if (end > start) meshes.emplace_back(s.substr(start, end - start));
      start = end + 1;
    }
  } else if (const auto p = test::real_mesh("armadillo.off")) {
    meshes.push_back(*p);
  }
  const test::TempDir dir;
  const auto best = [](const std::function<void()>& f) {
    double ms = 1e300;
    for (int i = 0; i < 7; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      f();
      ms = std::min(ms, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    return ms;
  };
  for (const fs::path& path : meshes) {
    const double read = best([&] { (void)io::read_mesh(path); });
    const Mesh mesh = io::read_mesh(path);
    const fs::path file = dir / "t.qbvh";
    double build = 1e300, build1 = 1e300;
    for (int i = 0; i < 7; ++i) build = std::min(build, Qbvh::build(mesh)->stats().build_ms);
    {
      const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      for (int i = 0; i < 7; ++i) build1 = std::min(build1, Qbvh::build(mesh)->stats().build_ms);
    }
    save_qbvh(*Qbvh::build(mesh), file);
    const std::string bytes = bytes_of(file);
    const double load = best([&] { (void)load_qbvh(mesh, file); });
    const double info = best([&] { (void)read_qbvh_info(file); });
    const double hash = best([&] { (void)bvh::XxHash64::of(bytes.data(), bytes.size()); });
    const double fingerprint = best([&] { (void)mesh_fingerprint(mesh); });
    std::printf("%s: %zu triangles, file %zu bytes (%.1f per triangle): mesh read %.1f ms; build %.1f ms (%u threads), "
                "%.1f ms (1 thread); load %.1f ms (without the mesh checks %.1f ms; checksum alone %.1f ms = %.1f GB/s, "
                "fingerprint %.2f ms)\n",
                path.filename().c_str(), mesh.triangles.size(), bytes.size(), double(bytes.size()) / double(mesh.triangles.size()),
                read, build, unsigned(tbb::info::default_concurrency()), build1, load, info, hash,
                double(bytes.size()) / hash * 1e-6, fingerprint);
  }
}

}  // namespace
}  // namespace quadvis
