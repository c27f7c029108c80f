// The memory estimate of a job and the room this process has (memory.hpp).
//
// Every term below is what a phase of the job keeps alive at once, in bytes, written from the
// code that allocates it (the file and the line it mirrors is named), then checked against peaks
// measured with /usr/bin/time and /proc/PID/status (README, "Memory"). Letters: V vertices,
// F polygons, C polygon corners, T triangles for tracing, S the file's size.
#include "bvh/big_array.hpp"

#include <quadvis/error.hpp>
#include <quadvis/memory.hpp>

#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

namespace quadvis {
namespace {

using u64 = std::uint64_t;

/// A safety allowance on every phase: malloc's own headers and rounding, its free chunks not yet
/// returned, and the small vectors no term names. Without it, measured peaks came within 5% of the
/// terms (ao on 3.3M triangles); with it they stay 10–35% below (README, "Memory").
u64 with_overhead(double bytes) { return u64(bytes * 1.10) + (u64(8) << 20); }

/// The quad-BVH's build (bvh/qbvh_tracer.cpp Qbvh::build), per non-degenerate triangle, with the
/// binary tree's node count at most 0.6 T (leaves hold up to 4 triangles, 3.7–3.8 on average):
///   gather_primitives: the builder's 48-byte records, ids the mesh's triangles (and, while it
///                      runs, a flag per mesh triangle, 1)
///   build_binned_sah:  the records, partitioned in place (freed before flattening), the
///                      subtrees' nodes (0.50-0.54 × 32 B, in arena chunks of 0.625 × 32 = 20 B
///                      reserved; counted as 0.6 × 64 = 38.4, what the BuildNode tree once took),
///                      prim_index 4,
///                      then the flattened nodes 0.6 × 32 = 19.2 (reserved exactly; the virtual
///                      size counts 2 T × 32 = 64, an earlier reservation's, as an upper bound)
///   collapse_to_wide:  the tree kept, ≤ 62 (58.5–60 measured: 128-byte nodes, 160-byte blocks of
///                      4 triangles; reserved: nodes/3 × 128 + T/3 × 160 ≈ 79)
/// The peak is the larger of the two phases (with the records: 48 + 38.4 + 4 = 90.4; after
/// them: 4 + 38.4 + 19.2 + 62 = 123.6). The arena is freed when build_binned_sah returns,
/// before the collapse, so the second sum overcounts by its 38.4 (its freed chunks, up to the
/// mapping cache's 64 MiB, stay resident): a margin kept, as the estimate is an upper bound.
/// Until 2026-12 the primitives were boxes and centroids (40 B/T) gathered first and copied into
/// the records, and kept till the collapse's end with an array of their triangles: 44 more in
/// both phases.
/// On avx2, the tree then gets its 8-wide nodes (bvh/widen_to_8.cpp), made after the primitives
/// and the binary tree are freed, so within that peak: 256-byte nodes, about half as many as the
/// 4-wide ones (16.7–18.4 B/T measured, counted as 20; reserved: one per 4-wide node, 2 × 16.6).
/// A built tree then lets its 4-wide nodes go (16.1–16.6 B/T, counted as 15 here, so that
/// replacing them costs 20 − 15 = 5); a tree loaded from a file keeps them in the mapping.
constexpr double kQbvhTree = 62, kQbvhTreeReserved = 79;
constexpr double kQbvhWide8 = 20, kQbvhWide8Reserved = 34, kQbvhNodes4 = 15;
constexpr double kQbvhRecordsPhase = 48 + 38.4 + 4;
constexpr double kQbvhBuildResident = std::max(kQbvhRecordsPhase, 4 + 38.4 + 19.2 + kQbvhTree);
constexpr double kQbvhBuildVirtual = std::max(kQbvhRecordsPhase, 4 + 38.4 + 64 + kQbvhTreeReserved);
/// The binary BVH (bvh/bvh2_tracer.cpp): the same primitives, leaves of about 2 triangles, so
/// about 1.1 T nodes; the tree kept is 73–78 B/T (32-byte nodes and its triangle copies). The
/// records' phase (48 + 1.1 × 64 + 4) is the smaller one as counted, the arena (1.1 × 64)
/// counted after it too, as for the quad-BVH.
constexpr double kBvh2Tree = 80;
constexpr double kBvh2BuildResident = 4 + 1.1 * 64 + 1.1 * 32 + kBvh2Tree;
constexpr double kBvh2BuildVirtual = 4 + 1.1 * 64 + 2 * 32 + kBvh2Tree;
/// CGAL's AABB_tree over Epick triangles (check/cgal_tracer.cpp), measured by `bench
/// --backends cgal`: the triangles as doubles (72 B) and the tree's nodes and primitives.
constexpr double kCgalTree = 200;
/// An Embree scene (tools/bench): its BVH and triangle data, 67–70 B/T by its memory monitor, and
/// its builder's temporaries; Embree's allocator reserves far more address space than it touches
/// (measured: VmData 330 B/T above the mesh on 832,000 triangles, resident 130).
constexpr double kEmbreeTree = 70, kEmbreeBuild = 160, kEmbreeTreeVirtual = 300, kEmbreeBuildVirtual = 340;
/// A worker thread's stack (TBB's default 4 MiB, with guard pages and its first pages of heap).
constexpr u64 kThreadStack = u64(8) << 20;

double mesh_array_bytes(const MeshCounts& c, double growth) {
  // Mesh (mesh.hpp): positions 12 V (grown by push_back for OBJ/STL/OM: up to `growth` times),
  // triangles 12 T, triangle_polygon 4 T, polygon_offsets 4 F, polygon_indices 4 C, normals 12 V.
  const double V = double(c.vertices), F = double(c.polygons), C = double(c.corners), T = double(c.triangles());
  return 12 * V * growth + 12 * T + 4 * T + 4 * (F + 1) + 4 * C + (c.normals ? 12 * V : 0);
}

}  // namespace

std::uint64_t mesh_bytes(const Mesh& mesh) {
  return mesh.positions.size() * sizeof(Vec3f) + mesh.triangles.size() * sizeof(Triangle) +
         mesh.triangle_polygon.size() * sizeof(std::uint32_t) + mesh.polygon_offsets.size() * sizeof(std::uint32_t) +
         mesh.polygon_indices.size() * sizeof(std::uint32_t) + mesh.normals.size() * sizeof(Vec3f);
}

MemoryEstimate estimate_job_memory(const MeshCounts& c, const JobTrees& trees, unsigned threads) {
  const double V = double(c.vertices), F = double(c.polygons), C = double(c.corners), T = double(c.triangles());
  const double S = double(c.file_bytes);
  // Readers that do not announce their counts (OBJ, STL, OM) grow their arrays by push_back: up to
  // twice the size. OFF and PLY readers call reserve() with the header's counts.
  const bool reserved = c.format == MeshCounts::Format::off || c.format == MeshCounts::Format::ply;
  const double growth = reserved ? 1.0 : 2.0;
  MemoryEstimate e;
  const double mesh = mesh_array_bytes(c, growth);
  e.mesh = u64(mesh_array_bytes(c, 1.0));

  // Reading (io/openmesh_import.cpp read_mesh), at its largest at the end, when all of these are
  // alive at once:
  //   the mapped file S; the Mesh; read_mesh's own offsets 4 F and indices 4 C (grown for OBJ/STL);
  //   the recorder's has_normal V; with the diagnostics (info), OpenMesh's PolyMesh of the halfedge
  //   check (count_halfedge_rejected_faces) reserved for V vertices (halfedge handle 4 + point 12),
  //   V + F edges (two 16-byte halfedges with prev links) and F faces (4);
  //   for OM files also the reader's own TriMesh (openmesh_import_recorder.hpp OmImporter), grown.
  // Before it (OpenMesh's reader filling the recorder: positions, face lists, normals) and after it
  // (building the Mesh's arrays from the recorder's) less is alive.
  const double halfedge = 16 * V + 32 * (V + F) + 4 * F;
  double import = S + mesh + (4 * F + 4 * C) * growth + (c.normals ? V : 0) + (trees.diagnoses_mesh ? halfedge : 0);
  if (c.format == MeshCounts::Format::om) import += growth * (halfedge + (c.normals ? 12 * V : 0));
  e.import_resident = with_overhead(import);

  // Building (after the file is closed): the Mesh, the trees built before the last one, and the
  // last one's build.
  double kept = 0, building = 0, kept_virtual = 0, building_virtual = 0;
  auto add = [&](double tree, double build_resident, double tree_virtual, double build_virtual) {
    kept += tree;  // every tree built stays (bench, info keep them all)
    kept_virtual += tree_virtual;
    building = std::max(building, build_resident - tree);
    building_virtual = std::max(building_virtual, build_virtual - tree_virtual);
  };
  for (unsigned k = 0; k < trees.qbvh_built; ++k)
    add(kQbvhTree * T, kQbvhBuildResident * T, kQbvhTreeReserved * T, kQbvhBuildVirtual * T);
  if (trees.qbvh_mapped) add(kQbvhTree * T, kQbvhTree * T, kQbvhTree * T, kQbvhTree * T);  // the .qbvh file, mapped
  for (unsigned k = 0; k < trees.qbvh_wide8; ++k) {
    const double wide8 = (trees.qbvh_mapped ? kQbvhWide8 : kQbvhWide8 - kQbvhNodes4) * T;
    add(wide8, wide8, kQbvhWide8Reserved * T, kQbvhWide8Reserved * T);
  }
  for (unsigned k = 0; k < trees.bvh2; ++k)
    add(kBvh2Tree * T, kBvh2BuildResident * T, kBvh2Tree * T, kBvh2BuildVirtual * T);
  // Between builds in one process, the builder's freed arrays that stay mapped for the next
  // (bvh/big_array.hpp): at most kMappingCacheMax, and no more than its temporaries (the records,
  // prim_index, flattened nodes: 48 + 4 + 19.2 B/T). The commands that build
  // once release them (release_build_memory); the bench builds one tree per kernel path and keeps them.
  if (trees.qbvh_built > 1) {
    const double cached = std::min(double(bvh::kMappingCacheMax), (48 + 4 + 19.2) * T);
    kept += cached;
    kept_virtual += cached;
  }
  if (trees.cgal) add(kCgalTree * T, kCgalTree * T, kCgalTree * T, kCgalTree * T);
  for (unsigned k = 0; k < trees.embree; ++k)
    add(kEmbreeTree * T, kEmbreeBuild * T, kEmbreeTreeVirtual * T, kEmbreeBuildVirtual * T);
  const double other = double(trees.other_bytes);
  double build = mesh + kept + building + other;
  double build_virtual = mesh + kept_virtual + building_virtual + other;
  bool writing_virtual = false;
  e.peak_phase = writing_virtual ? "writing the results"
                    : trees.qbvh_built ? "building the quad-BVH" : "loading the trees";

  // Writing the results with the mesh (ao, visibility): the computed vertex normals 12 V, our
  // PolyData (io/vtk_writer.cpp to_polydata: points 12 V, polygons 4 F + 4 C, three per-vertex
  // arrays of up to 3 floats: AO, normals, bent normals 28 V), which VTK's arrays view without a
  // copy (but for 64-bit copies of the cells past 2^31 - 1 corners, 8 F + 8 C), VTK's cell map
  // (vtkPolyData::BuildCells, 8 F), and the compressed blocks (about the file's size, 16 B/T):
  // while the mesh and the tree live.
  if (trees.writes_mesh) {
    const double cells64 = C > double(std::numeric_limits<std::int32_t>::max()) ? 8 * F + 8 * C : 0;
    const double write = 12 * V + 12 * V + 4 * F + 4 * C + 28 * V + cells64 + 8 * F + 16 * T;
    const double written = mesh + kept + write + other;
    if (written > build) {
      build = written;
      e.peak_phase = "writing the results";
    }
    if (mesh + kept_virtual + write + other > build_virtual) {
      build_virtual = mesh + kept_virtual + write + other;
      writing_virtual = true;
    }
  }
  e.build_resident = with_overhead(build);
  e.resident = std::max(e.import_resident, e.build_resident);
  if (e.import_resident > e.build_resident) e.peak_phase = "reading the mesh";
  // Address space: the file is already mapped when the estimate is made (its pages are counted in
  // the process's VmSize then), every reserved capacity counts, and each worker thread a stack.
  const double import_virtual = import - S;
  e.virtual_phase = import_virtual > build_virtual ? "reading the mesh" : trees.qbvh_built ? "building the quad-BVH" : "loading the trees";
  e.virtual_bytes = with_overhead(std::max(import_virtual, build_virtual)) + u64(threads > 1 ? threads - 1 : 0) * kThreadStack;
  return e;
}

std::string format_bytes(std::uint64_t b) {
  char buf[32];
  if (b >= 1'000'000'000ull)
    std::snprintf(buf, sizeof buf, "%.2f GB", double(b) / 1e9);
  else if (b >= 1'000'000ull)
    std::snprintf(buf, sizeof buf, "%.0f MB", double(b) / 1e6);
  else
    std::snprintf(buf, sizeof buf, "%.0f kB", double(b) / 1e3);
  return buf;
}

namespace {

/// "VmSize:  1234 kB" of /proc/self/status (or /proc/meminfo), in bytes.
std::optional<u64> proc_kib(const char* file, const std::string& key) {
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line))
    if (line.compare(0, key.size(), key) == 0 && line.size() > key.size() && line[key.size()] == ':') {
      std::istringstream s(line.substr(key.size() + 1));
      u64 kib = 0;
      if (s >> kib) return kib * 1024;
    }
  return std::nullopt;
}

std::optional<u64> read_number(const std::string& file) {
  std::ifstream in(file);
  std::string word;
  if (!(in >> word) || word == "max") return std::nullopt;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(word.c_str(), &end, 10);
  if (end == word.c_str() || *end) return std::nullopt;
  return u64(v);
}

void add_rlimit(std::vector<MemoryRoom>& out, int resource, const char* name, const char* status_key) {
  rlimit lim{};
  if (::getrlimit(resource, &lim) != 0 || lim.rlim_cur == RLIM_INFINITY) return;
  const u64 used = proc_kib("/proc/self/status", status_key).value_or(0);
  const u64 limit = u64(lim.rlim_cur);
  char what[160];
  std::snprintf(what, sizeof what, "%s: %s, %s in use", name, format_bytes(limit).c_str(), format_bytes(used).c_str());
  out.push_back({limit > used ? limit - used : 0, true, what});
}

/// The cgroup this process is in, for each hierarchy: "" for v2 ("0::/path"), "memory" for v1.
std::vector<std::pair<std::string, std::string>> cgroups() {
  std::vector<std::pair<std::string, std::string>> out;
  std::ifstream in("/proc/self/cgroup");
  std::string line;
  while (std::getline(in, line)) {
    const auto a = line.find(':'), b = line.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), path = line.substr(b + 1);
    if (controllers.empty() || controllers == "memory" || controllers.find("memory,") == 0 ||
        controllers.find(",memory") != std::string::npos)
      out.emplace_back(controllers.empty() ? "" : "memory", path);
  }
  return out;
}

void add_cgroup(std::vector<MemoryRoom>& out, const std::string& dir, const char* max_file, const char* current_file,
                const char* what) {
  const auto limit = read_number(dir + "/" + max_file);
  // v1 reports "no limit" as a huge number (PAGE_COUNTER_MAX pages).
  if (!limit || *limit >= (u64(1) << 60)) return;
  const u64 used = read_number(dir + "/" + current_file).value_or(0);
  out.push_back({*limit > used ? *limit - used : 0, false,
                 std::string(what) + " " + dir + ": " + format_bytes(*limit) + ", " + format_bytes(used) + " in use"});
}

}  // namespace

std::vector<MemoryRoom> memory_room() {
  std::vector<MemoryRoom> out;
  if (const auto available = proc_kib("/proc/meminfo", "MemAvailable")) {
    const u64 swap = proc_kib("/proc/meminfo", "SwapFree").value_or(0);
    out.push_back({*available + swap, false,
                   "MemAvailable" + std::string(swap ? " + SwapFree" : "") + " in /proc/meminfo"});
  }
  add_rlimit(out, RLIMIT_AS, "RLIMIT_AS (ulimit -v)", "VmSize");
  add_rlimit(out, RLIMIT_DATA, "RLIMIT_DATA (ulimit -d)", "VmData");
  for (const auto& [kind, path] : cgroups()) {
    // Walk up from the process's cgroup: a limit on any ancestor applies too. Inside a container
    // the path may not exist under the mount (its root is the container's cgroup): then the root.
    std::string p = path;
    for (;;) {
      if (kind.empty()) {
        for (const char* mount : {"/sys/fs/cgroup", "/sys/fs/cgroup/unified"})
          add_cgroup(out, mount + (p == "/" ? std::string() : p), "memory.max", "memory.current", "cgroup v2");
      } else {
        add_cgroup(out, "/sys/fs/cgroup/memory" + (p == "/" ? std::string() : p), "memory.limit_in_bytes",
                   "memory.usage_in_bytes", "cgroup v1");
      }
      if (p.empty() || p == "/") break;
      const auto slash = p.find_last_of('/');
      p = slash == 0 || slash == std::string::npos ? "/" : p.substr(0, slash);
    }
  }
  // Tightest first: check_memory names the first one the job exceeds.
  std::sort(out.begin(), out.end(), [](const MemoryRoom& a, const MemoryRoom& b) { return a.bytes < b.bytes; });
  return out;
}

void check_memory(const std::string& file, const MeshCounts& counts, const MemoryEstimate& e,
                  const std::vector<MemoryRoom>& room) {
  if (const char* off = std::getenv("QUADVIS_NO_MEMORY_CHECK"); off && *off && std::string(off) != "0") return;
  for (const MemoryRoom& r : room) {
    const u64 need = r.address_space ? e.virtual_bytes : e.resident;
    if (need <= r.bytes) continue;
    throw InputError(file + ": needs about " + format_bytes(need) + (r.address_space ? " of address space" : "") +
                     " at its peak (" + (r.address_space ? e.virtual_phase : e.peak_phase) + " for " + std::to_string(counts.triangles()) +
                     " triangles), more than the " + format_bytes(r.bytes) + " this process may still use (" +
                     r.source + "); refused before reading it (QUADVIS_NO_MEMORY_CHECK=1 tries anyway)");
  }
}

}  // namespace quadvis
