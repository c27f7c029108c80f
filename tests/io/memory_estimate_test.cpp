// The memory estimate (memory.hpp): the counts read_mesh hands to its before-reading check in every
// format, the estimate's monotonicity and order of magnitude (its agreement with measured peaks is
// in the README's "Memory" table, measured by CliMemory.DISABLED_EstimateVersusMeasuredPeak: a test
// of it against peaks would be as flaky as the machine), and the refusal.
#include "io/import_fixtures.hpp"

#include <quadvis/error.hpp>
#include <quadvis/memory.hpp>

#include "support/sanitizer.hpp"

#include <gtest/gtest.h>

#include <sys/resource.h>

#include <cstdlib>
#include <optional>
#include <string>

namespace quadvis::test {
namespace {

/// Reads `path` with a before-reading check that records the counts and compares them with the mesh.
MeshCounts counts_of(const std::filesystem::path& path, Mesh* out = nullptr) {
  std::optional<MeshCounts> seen;
  Mesh mesh = io::read_mesh(path, [&](const MeshCounts& c) { seen = c; });
  EXPECT_TRUE(seen.has_value());
  if (!seen) return {};
  EXPECT_EQ(seen->file_bytes, std::filesystem::file_size(path)) << path;
  EXPECT_EQ(seen->vertices, mesh.vertex_count()) << path;
  EXPECT_EQ(seen->polygons, mesh.polygon_count()) << path;
  EXPECT_EQ(seen->corners, mesh.polygon_indices.size()) << path;
  EXPECT_EQ(seen->triangles(), mesh.triangle_count()) << path;
  if (!mesh.normals.empty()) {
    EXPECT_TRUE(seen->normals) << path << ": has normals the counts deny";
  }
  if (out) *out = std::move(mesh);
  return *seen;
}

constexpr const char* kQuadAndTriangleOff = "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n4 0 1 2 3\n3 1 4 2\n";

TEST(MemoryCounts, ReadMeshHandsTheFilesCountsToItsCheckBeforeReadingInEveryFormat) {
  TempDir dir;
  const MeshCounts off = counts_of(dir.write("q.off", kQuadAndTriangleOff));
  EXPECT_EQ(off.format, MeshCounts::Format::off);
  EXPECT_EQ(off.corners, 7u);
  EXPECT_EQ(off.triangles(), 3u);
  EXPECT_FALSE(off.normals);
  const MeshCounts noff = counts_of(dir.write("n.off", "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n"));
  EXPECT_TRUE(noff.normals);

  const std::string ply_header = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                                 "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n";
  const MeshCounts ply = counts_of(dir.write("q.ply", ply_header + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n4 0 1 2 3\n3 1 4 2\n"));
  EXPECT_EQ(ply.format, MeshCounts::Format::ply);
  EXPECT_EQ(ply.corners, 7u);
  EXPECT_FALSE(ply.normals);

  Bytes bin;
  bin.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
           "property float nx\nproperty float ny\nproperty float nz\n"
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n");
  for (const Vec3f p : {Vec3f{0, 0, 0}, Vec3f{1, 0, 0}, Vec3f{0, 1, 0}}) bin.vec(p).vec({0, 0, 1});
  bin.u8(3).i32(0).i32(1).i32(2);
  const MeshCounts bply = counts_of(dir.write("b.ply", bin));
  EXPECT_EQ(bply.corners, 3u);
  EXPECT_TRUE(bply.normals);

  const MeshCounts obj = counts_of(dir.write("q.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n"));
  EXPECT_EQ(obj.format, MeshCounts::Format::obj);
  EXPECT_EQ(obj.corners, 7u);

  const MeshCounts astl = counts_of(dir.write("a.stl", ascii_stl(tetra_corners())));
  EXPECT_EQ(astl.format, MeshCounts::Format::stl);
  EXPECT_EQ(astl.vertices, 4u);
  EXPECT_EQ(astl.corners, 12u);
  const MeshCounts bstl = counts_of(dir.write("b.stl", binary_stl(tetra_corners())));
  EXPECT_EQ(bstl.triangles(), 4u);
}

TEST(MemoryCounts, ACheckThatThrowsStopsTheReadWithItsError) {
  TempDir dir;
  const auto path = dir.write("q.off", kQuadAndTriangleOff);
  EXPECT_THROW(io::read_mesh(path, [](const MeshCounts&) { throw InputError("q.off: refused"); }), InputError);
  // A damaged file is refused by the pre-check before the counts are handed on.
  bool called = false;
  EXPECT_THROW(io::read_mesh(dir.write("t.off", "OFF\n5 2 0\n0 0 0\n"), [&](const MeshCounts&) { called = true; }),
               InputError);
  EXPECT_FALSE(called);
}

TEST(MemoryCounts, MeshBytesCountsEveryArrayOfTheMesh) {
  TempDir dir;
  Mesh mesh;
  counts_of(dir.write("q.off", kQuadAndTriangleOff), &mesh);
  // 5 positions, 3 triangles, 3 triangle → polygon, 3 offsets, 7 indices, no normals.
  EXPECT_EQ(mesh_bytes(mesh), 5u * 12 + 3 * 12 + 3 * 4 + 3 * 4 + 7 * 4);
  mesh.normals.assign(5, Vec3f{0, 0, 1});
  EXPECT_EQ(mesh_bytes(mesh), 5u * 12 + 3 * 12 + 3 * 4 + 3 * 4 + 7 * 4 + 5 * 12);
}

/// A closed triangle mesh of t triangles (V = T/2 + 2, E = 1.5 T) in a binary PLY of its size.
MeshCounts closed_triangles(std::uint64_t t) {
  MeshCounts c;
  c.format = MeshCounts::Format::ply;
  c.vertices = t / 2 + 2;
  c.polygons = t;
  c.corners = 3 * t;
  c.normals = false;
  c.file_bytes = 12 * c.vertices + 13 * t + 300;
  return c;
}

TEST(MemoryEstimate, GrowsWithEveryCountAndEveryTree) {
  const MeshCounts base = closed_triangles(1'000'000);
  const MemoryEstimate e = estimate_job_memory(base);
  auto more = [&](MeshCounts c) {
    const MemoryEstimate m = estimate_job_memory(c);
    EXPECT_GE(m.resident, e.resident);
    EXPECT_GE(m.virtual_bytes, e.virtual_bytes);
    // Strictly in some phase (the file's size, say, only while it is read).
    EXPECT_GT(m.import_resident + m.build_resident + m.virtual_bytes,
              e.import_resident + e.build_resident + e.virtual_bytes);
  };
  MeshCounts c = base;
  c.vertices *= 2;
  more(c);
  c = base;
  c.polygons += 1000, c.corners += 3000;
  more(c);
  c = base;
  c.corners += 100'000;  // polygons with more corners: more triangles
  more(c);
  c = base;
  c.file_bytes *= 3;
  more(c);
  c = base;
  c.normals = true;
  more(c);
  c = base;
  c.format = MeshCounts::Format::obj;  // arrays grown by push_back
  more(c);
  for (std::uint64_t t = 1000; t < 1'000'000'000; t *= 3) {
    EXPECT_LT(estimate_job_memory(closed_triangles(t)).resident, estimate_job_memory(closed_triangles(3 * t)).resident);
    EXPECT_LT(estimate_job_memory(closed_triangles(t)).virtual_bytes,
              estimate_job_memory(closed_triangles(3 * t)).virtual_bytes);
  }
  JobTrees two;
  two.qbvh_built = 2;
  JobTrees with_bvh2;
  with_bvh2.bvh2 = 1;
  JobTrees everything = two;
  everything.bvh2 = 1, everything.cgal = true, everything.embree = 2, everything.other_bytes = 1'000'000;
  EXPECT_GT(estimate_job_memory(base, two).resident, e.resident);
  EXPECT_GT(estimate_job_memory(base, with_bvh2).resident, e.resident);
  EXPECT_GT(estimate_job_memory(base, everything).resident, estimate_job_memory(base, two).resident);
  JobTrees one_embree, two_embree;  // the bench keeps Embree's HIGH and MEDIUM scenes: each counts
  one_embree.embree = 1, two_embree.embree = 2;
  EXPECT_GT(estimate_job_memory(base, two_embree).resident, estimate_job_memory(base, one_embree).resident);
  EXPECT_GT(estimate_job_memory(base, two_embree).virtual_bytes, estimate_job_memory(base, one_embree).virtual_bytes);
  EXPECT_GT(estimate_job_memory(base, {}, 8).virtual_bytes, e.virtual_bytes);  // worker stacks
  JobTrees built, mapped;
  built.writes_mesh = mapped.writes_mesh = false;
  mapped.qbvh_built = 0, mapped.qbvh_mapped = true;
  EXPECT_LT(estimate_job_memory(base, mapped).build_resident, estimate_job_memory(base, built).build_resident);  // no build temporaries
  // The results written with the mesh: more than a loaded tree alone, and (since the builder's
  // primitives are its records alone, 2026-12-22) more than a build's temporaries too: ao with a
  // built tree peaks while writing, a job that writes no mesh while building.
  JobTrees mapped_writing = mapped;
  mapped_writing.writes_mesh = true;
  EXPECT_GT(estimate_job_memory(base, mapped_writing).build_resident, estimate_job_memory(base, mapped).build_resident);
  EXPECT_EQ(estimate_job_memory(base, mapped_writing).peak_phase, "writing the results");
  EXPECT_EQ(e.peak_phase, "writing the results");
  EXPECT_EQ(estimate_job_memory(base, built).peak_phase, "building the quad-BVH");
  // The import's halfedge PolyMesh exists only when it fills the diagnostics (info): 16 B a vertex,
  // 32 B an edge for V + F edges, 4 B a face (before the allowance for malloc's overhead).
  JobTrees diagnosing;
  diagnosing.diagnoses_mesh = true;
  const double halfedge = 16.0 * double(base.vertices) + 32.0 * double(base.vertices + base.polygons) + 4.0 * double(base.polygons);
  const double grown = double(estimate_job_memory(base, diagnosing).import_resident) - double(e.import_resident);
  EXPECT_GE(grown, halfedge);
  EXPECT_LE(grown, 1.2 * halfedge);
}

TEST(MemoryEstimate, IsAFewHundredBytesPerTriangleAboveTheMeshAndTheTree) {
  // Measured peaks (README, "Memory"): 143-155 B per triangle resident for `ao` on closed triangle
  // meshes of 0.8-13.3M triangles (above what the process held before), 149-178 B of address space
  // (VmData). (Below a million triangles the estimate's constant allowance, 8 MiB, weighs more.)
  // The estimate must be above them, and not absurdly.
  for (const std::uint64_t t : {1'000'000ull, 3'328'000ull, 13'312'000ull}) {
    const MeshCounts c = closed_triangles(t);
    const MemoryEstimate e = estimate_job_memory(c);
    const double resident = double(e.resident) / double(t), address = double(e.virtual_bytes) / double(t);
    EXPECT_GT(resident, 165) << t;
    EXPECT_LT(resident, 300) << t;
    EXPECT_GT(address, 185) << t;
    EXPECT_LT(address, 400) << t;
    // The Mesh of a closed triangle mesh: 12 V + 12 T + 4 T + 4 F + 4 C = 38 B per triangle.
    EXPECT_NEAR(double(e.mesh) / double(t), 38.0, 0.1);
    EXPECT_GE(e.resident, e.import_resident);
    EXPECT_GE(e.resident, e.build_resident);
    EXPECT_FALSE(e.peak_phase.empty());
    // `build` (no mesh written, the 8-wide nodes of avx2, as load_scene counts it) added 157, 140
    // and 125 B per triangle at 0.8, 3.3 and 13.3M triangles; its estimate peaks while building.
    JobTrees build;
    build.qbvh_wide8 = 1, build.writes_mesh = false;
    const MemoryEstimate b = estimate_job_memory(c, build);
    EXPECT_GT(double(b.resident) / double(t), 165) << t;
    EXPECT_EQ(b.peak_phase, "building the quad-BVH") << t;
  }
}

TEST(MemoryCheck, RefusesAJobLargerThanTheRoomNamingTheNeedTheRoomAndItsSource) {
  const MeshCounts c = closed_triangles(1'000'000);
  const MemoryEstimate e = estimate_job_memory(c);
  const std::vector<MemoryRoom> room{{e.virtual_bytes - 1, true, "RLIMIT_AS (ulimit -v): 300 MB, 80 MB in use"}};
  try {
    check_memory("big.ply", c, e, room);
    FAIL() << "not refused";
  } catch (const InputError& err) {
    const std::string m = err.what();
    EXPECT_EQ(m.rfind("big.ply: needs about " + format_bytes(e.virtual_bytes) + " of address space at its peak (", 0), 0u) << m;
    EXPECT_NE(m.find("1000000 triangles"), std::string::npos) << m;
    EXPECT_NE(m.find("more than the " + format_bytes(e.virtual_bytes - 1) + " this process may still use (RLIMIT_AS"),
              std::string::npos)
        << m;
  }
  EXPECT_THROW(check_memory("big.ply", c, e, {{e.resident - 1, false, "MemAvailable in /proc/meminfo"}}), InputError);
  EXPECT_NO_THROW(check_memory("big.ply", c, e, {{e.resident, false, "MemAvailable"}, {e.virtual_bytes, true, "AS"}}));
  EXPECT_NO_THROW(check_memory("big.ply", c, e, {}));
  ::setenv("QUADVIS_NO_MEMORY_CHECK", "1", 1);
  EXPECT_NO_THROW(check_memory("big.ply", c, e, room));
  ::setenv("QUADVIS_NO_MEMORY_CHECK", "0", 1);
  EXPECT_THROW(check_memory("big.ply", c, e, room), InputError);
  ::unsetenv("QUADVIS_NO_MEMORY_CHECK");
}

TEST(MemoryCheck, TheRoomHasMemAvailableAndEveryAddressSpaceLimitSet) {
  QUADVIS_SKIP_UNDER_ASAN();
  const std::vector<MemoryRoom> free_run = memory_room();
  ASSERT_FALSE(free_run.empty());  // /proc/meminfo is always there on Linux
  bool meminfo = false;
  for (const MemoryRoom& r : free_run) meminfo = meminfo || r.source.rfind("MemAvailable", 0) == 0;
  EXPECT_TRUE(meminfo);
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_DATA, &old), 0);
  rlimit low = old;
  low.rlim_cur = rlim_t(64) << 30;  // 64 GB: far above what this test uses, below no limit
  if (old.rlim_max != RLIM_INFINITY && old.rlim_max < low.rlim_cur) GTEST_SKIP() << "RLIMIT_DATA hard limit too low";
  ASSERT_EQ(::setrlimit(RLIMIT_DATA, &low), 0);
  const std::vector<MemoryRoom> limited = memory_room();
  ASSERT_EQ(::setrlimit(RLIMIT_DATA, &old), 0);
  bool data = false;
  for (const MemoryRoom& r : limited)
    if (r.source.rfind("RLIMIT_DATA", 0) == 0) {
      data = true;
      EXPECT_TRUE(r.address_space);
      EXPECT_LT(r.bytes, std::uint64_t(64) << 30);  // minus what is in use
      EXPECT_GT(r.bytes, std::uint64_t(63) << 30);
    }
  EXPECT_TRUE(data);
}

}  // namespace
}  // namespace quadvis::test
