#pragma once
/// \file How much memory a job over a mesh will take, and how much this process may use: so that a
/// mesh too large for the machine is refused with a message before it is read, instead of the run
/// being killed by the system (the OOM killer, or a failed allocation under `ulimit -v`) midway.
///
/// The estimate is built from the counts a mesh file's pre-check finds before OpenMesh reads it
/// (io::read_mesh with a `before_reading` check, below) and from what each phase of a job keeps
/// alive at once — the import (the mapped file, OpenMesh's arrays, for `info` the halfedge mesh
/// of the manifoldness check), the Mesh, the builder's temporaries and the trees. It is meant to be an
/// upper bound of the measured peak within a stated margin (README, "Memory").

#include <quadvis/mesh.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace quadvis {

/// What a mesh file holds, as its pre-check counted it (before any of it is read into memory).
struct MeshCounts {
  enum class Format { obj, off, ply, stl, om };
  Format format = Format::off;
  std::uint64_t file_bytes = 0;
  std::uint64_t vertices = 0;
  std::uint64_t polygons = 0;
  std::uint64_t corners = 0;   ///< polygon corners in all (3 per triangle)
  bool normals = true;         ///< the file may have vertex normals (true when the pre-check cannot tell)
  /// Triangles for tracing: corners - 2 per polygon.
  std::uint64_t triangles() const { return corners > 2 * polygons ? corners - 2 * polygons : 0; }
};

/// The tracers a job builds over one mesh and keeps at once.
struct JobTrees {
  unsigned qbvh_built = 1;     ///< quad-BVHs built (bench: one per kernel path)
  bool qbvh_mapped = false;    ///< a quad-BVH loaded from a .qbvh file (memory-mapped) instead
  /// Of the quad-BVHs above, those that trace on avx2 (Isa): they hold 8-wide nodes (a built one
  /// instead of its 4-wide nodes, a mapped one beside them).
  unsigned qbvh_wide8 = 0;
  unsigned bvh2 = 0;           ///< binary BVHs built (info, bench)
  bool cgal = false;           ///< CGAL's AABB_tree (bench)
  unsigned embree = 0;         ///< Embree scenes (bench: its HIGH and its MEDIUM build)
  /// The results are written with the whole mesh (ao, visibility: a .vtp through VTK, which holds
  /// its own copy); not for los, check, build, render, info and bench.
  bool writes_mesh = true;
  /// The import fills mesh.diagnostics (info; MeshDiagnosis::full), so its halfedge check's
  /// PolyMesh is alive at the import's peak.
  bool diagnoses_mesh = false;
  std::uint64_t other_bytes = 0;  ///< anything else the command holds at its peak (rays, results)
};

/// Bytes at the peak of each phase, resident (what MemAvailable and a cgroup limit see) and
/// virtual (address space: what RLIMIT_AS and RLIMIT_DATA see; it includes reserved capacity
/// that is never touched, and each worker thread's malloc arena and stack).
struct MemoryEstimate {
  std::uint64_t mesh = 0;            ///< the Mesh alone (mesh_bytes)
  std::uint64_t import_resident = 0; ///< peak while reading the file (the Mesh included)
  std::uint64_t build_resident = 0;  ///< peak while building the trees (the Mesh included)
  std::uint64_t resident = 0;        ///< the larger of the two
  std::uint64_t virtual_bytes = 0;   ///< the address space the job adds, at its largest
  std::string peak_phase;            ///< where `resident` peaks: "reading the mesh", "building the quad-BVH", …
  std::string virtual_phase;         ///< where `virtual_bytes` peaks
};

/// The estimate for a job over a mesh with these counts, run by `threads` worker threads.
/// Monotonic in every count; about 200 bytes per triangle resident for `quadvis ao`.
MemoryEstimate estimate_job_memory(const MeshCounts& counts, const JobTrees& trees = {}, unsigned threads = 1);

/// The bytes a Mesh's arrays hold (their sizes, not capacities): positions, triangles,
/// triangle → polygon, polygon offsets and indices, normals.
std::uint64_t mesh_bytes(const Mesh& mesh);

/// One bound on what this process may still take, in bytes, and what imposes it.
struct MemoryRoom {
  std::uint64_t bytes = 0;
  bool address_space = false;  ///< compared with the virtual estimate (RLIMIT_AS, RLIMIT_DATA)
  std::string source;          ///< "MemAvailable in /proc/meminfo", "RLIMIT_AS (ulimit -v)", …
};
/// Every bound that applies now: MemAvailable (+ SwapFree), RLIMIT_AS minus the current VmSize,
/// RLIMIT_DATA minus the current VmData, and a cgroup's memory.max (v2) or memory.limit_in_bytes
/// (v1) minus its current usage, walking up to the root. A bound that cannot be read is left out.
std::vector<MemoryRoom> memory_room();

/// Throws InputError "<file>: needs about … at its peak (…), more than the … this process may
/// still use (…)" when the estimate exceeds one of `room`. Does nothing when the environment
/// variable QUADVIS_NO_MEMORY_CHECK is set to a non-empty value other than 0.
void check_memory(const std::string& file, const MeshCounts& counts, const MemoryEstimate& estimate,
                  const std::vector<MemoryRoom>& room);

/// "1.23 GB", "456 MB", "789 kB" (powers of 1000).
std::string format_bytes(std::uint64_t bytes);

namespace io {
/// Called by read_mesh with the counts of the file's pre-check, before OpenMesh reads it.
using BeforeReading = std::function<void(const MeshCounts&)>;
/// io::read_mesh (io.hpp), calling `before_reading` (which may throw, e.g. check_memory's
/// InputError) once the file has passed its pre-check and before it is read. Implemented in
/// quadvis_io (lib/src/io/openmesh_import.cpp).
Mesh read_mesh(const std::filesystem::path& path, const BeforeReading& before_reading,
               MeshDiagnosis diagnosis = MeshDiagnosis::full);
}  // namespace io

}  // namespace quadvis
