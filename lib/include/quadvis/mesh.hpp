#pragma once
/// \file The mesh as every layer sees it: flat arrays of our own types.

#include <quadvis/ray.hpp>
#include <quadvis/vec3.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace quadvis {

using Triangle = std::array<std::uint32_t, 3>;

/// What an import found that a user should know about. Filled by `diagnose()`
/// (topology on vertex indices as stored) and by the importer (halfedge checks), when the
/// import is asked for them (MeshDiagnosis::full); all zero otherwise.
struct MeshDiagnostics {
  std::size_t halfedge_rejected_faces = 0;  ///< faces kept that a halfedge mesh (OpenMesh) could not hold
  std::size_t non_manifold_edges = 0;       ///< edges used by more than two triangles
  std::size_t non_manifold_vertices = 0;    ///< vertices whose incident faces form more than one fan
  std::size_t duplicate_faces = 0;          ///< faces whose vertex set repeats an earlier face's
  std::size_t repeated_index_faces = 0;     ///< polygons naming the same vertex twice (kept, as the file has them)
  std::size_t degenerate_triangles = 0;     ///< zero-area triangles (never hit by any tracer)
  std::size_t unreferenced_vertices = 0;    ///< vertices no face uses
  std::size_t boundary_edges = 0;           ///< edges used by exactly one triangle (0: closed)
  std::size_t components = 0;               ///< connected components over shared vertices (faces only)
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0; }
};

/// A triangle mesh with its original polygons kept for writing back.
///
/// Invariants (checked by the importer, assumed by every layer):
/// every index < positions.size(); every position finite;
/// triangle_polygon.size() == triangles.size();
/// polygon_offsets.size() == polygon count + 1, polygon_offsets.front() == 0.
struct Mesh {
  std::vector<Vec3f> positions;
  std::vector<Triangle> triangles;               ///< what the tracers see (polygons fan-triangulated)
  std::vector<std::uint32_t> triangle_polygon;   ///< triangle → index of the polygon it came from
  std::vector<std::uint32_t> polygon_offsets{0}; ///< polygon k is polygon_indices[offsets[k] .. offsets[k+1])
  std::vector<std::uint32_t> polygon_indices;
  std::vector<Vec3f> normals;                    ///< per vertex, from the file; empty when it has none
  MeshDiagnostics diagnostics;

  std::size_t vertex_count() const { return positions.size(); }
  std::size_t triangle_count() const { return triangles.size(); }
  std::size_t polygon_count() const { return polygon_offsets.size() - 1; }

  /// Appends one polygon (3 or more vertex indices), fan-triangulated for tracing.
  void add_polygon(const std::uint32_t* indices, std::size_t count);
};

/// Bounding box of the positions (of all vertices, referenced or not).
Aabb bounds(const Mesh& mesh);
/// Sum of triangle areas, in double.
double surface_area(const Mesh& mesh);
/// True when triangle t has zero area (its cross product is exactly zero in double).
bool is_degenerate(const Mesh& mesh, std::size_t t);

/// The self-intersection rule of ray.hpp for one triangle of this mesh: true when `triangle`
/// is the ray's skip_triangle or has a corner exactly at the position of its skip_vertex.
bool skips(const Mesh& mesh, const Ray& ray, std::uint32_t triangle);
/// Fills every field of mesh.diagnostics except halfedge_rejected_faces (the importer's).
void diagnose(Mesh& mesh);

/// Whether io::read_mesh fills Mesh::diagnostics: `full` runs diagnose() and counts the faces
/// OpenMesh's halfedge mesh could not hold by building one — on large meshes most of the
/// import's time and its largest allocation (a 3.3M-triangle PLY: 3.3 s with them, 1.2 s
/// without); `none` leaves them zero, for whoever does not report them (every command but `info`).
enum class MeshDiagnosis { full, none };

}  // namespace quadvis
