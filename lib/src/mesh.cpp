// Mesh basics and import diagnostics. Core layer: plain arrays only, no OpenMesh/VTK/CGAL.
//
// Everything in diagnose() is sort- or union-find-based and linear in memory, so that a
// 10M-triangle mesh is diagnosed in seconds: no std::map per edge, no per-vertex vectors.
#include <quadvis/mesh.hpp>

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <vector>

namespace quadvis {

void Mesh::add_polygon(const std::uint32_t* indices, std::size_t count) {
  // Precondition (the importer's job): count >= 3. A shorter polygon is still recorded,
  // so that polygon numbering stays as the caller sees it, but it yields no triangle.
  const auto polygon = static_cast<std::uint32_t>(polygon_count());
  polygon_indices.insert(polygon_indices.end(), indices, indices + count);
  polygon_offsets.push_back(static_cast<std::uint32_t>(polygon_indices.size()));
  // Fan from the first corner: exact for convex polygons, and it keeps every original
  // corner a triangle corner (so per-vertex results need no remapping).
  for (std::size_t k = 1; k + 1 < count; ++k) {
    triangles.push_back({indices[0], indices[k], indices[k + 1]});
    triangle_polygon.push_back(polygon);
  }
}

Aabb bounds(const Mesh& mesh) {
  Aabb box;
  for (const Vec3f& p : mesh.positions) box.extend(p);
  return box;
}

namespace {

Vec3d triangle_cross(const Mesh& mesh, const Triangle& t) {
  const Vec3d a = to_double(mesh.positions[t[0]]);
  const Vec3d b = to_double(mesh.positions[t[1]]);
  const Vec3d c = to_double(mesh.positions[t[2]]);
  return cross(b - a, c - a);
}

bool has_repeated_index(const Triangle& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

/// Union-find with path halving and union by size; indices are 32-bit to halve the memory.
class DisjointSets {
public:
  explicit DisjointSets(std::size_t n) : parent_(n), size_(n, 1) {
    std::iota(parent_.begin(), parent_.end(), std::uint32_t{0});
  }
  std::uint32_t find(std::uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

private:
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> size_;
};

/// One side of an undirected edge of a triangle: the edge (lo, hi) and the triangle using it.
struct EdgeUse {
  std::uint32_t lo, hi, triangle;
  std::uint64_t key() const { return (std::uint64_t{lo} << 32) | hi; }
};

/// Corner slot of vertex v in triangle t (v must be one of its corners).
std::uint32_t corner_of(const Mesh& mesh, std::uint32_t t, std::uint32_t v) {
  const Triangle& tri = mesh.triangles[t];
  const std::uint32_t k = tri[0] == v ? 0u : (tri[1] == v ? 1u : 2u);
  return 3 * t + k;
}

/// Edge statistics, and fan count per vertex, in one pass over the sorted edge uses.
///
/// Decision: edges are counted over the tracing triangles, on vertex indices as stored,
/// skipping triangles that name a vertex twice. Those are zero-area and their "edges"
/// (one of zero length, one doubled) are no adjacency; counting them would turn a face
/// like (a, b, b) into a false non-manifold or boundary edge. Zero-area triangles with
/// three distinct vertices (slivers) are counted: they still join their neighbours, and
/// leaving them out would open fake holes in an otherwise closed mesh.
/// Polygon diagonals introduced by the fan appear in two triangles, so they count as
/// ordinary interior edges and do not disturb boundary or non-manifold counts.
void diagnose_edges(const Mesh& mesh, MeshDiagnostics& d) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    if (has_repeated_index(tri)) continue;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tri[k], b = tri[(k + 1) % 3];
      uses.push_back({std::min(a, b), std::max(a, b), static_cast<std::uint32_t>(t)});
    }
  }
  // Sorting by (edge, triangle) is a total order, so the result (and every count derived
  // from it) is the same whatever the thread count.
  tbb::parallel_sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.key() != y.key() ? x.key() < y.key() : x.triangle < y.triangle;
  });

  // Corners around a vertex belong to one fan when their triangles are linked through edges
  // at that vertex; union the corners of the triangles sharing each edge, at both ends.
  DisjointSets corners(3 * mesh.triangles.size());
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i + 1;
    while (j < uses.size() && uses[j].key() == uses[i].key()) ++j;
    const std::size_t n = j - i;
    if (n == 1) ++d.boundary_edges;
    if (n > 2) ++d.non_manifold_edges;
    for (std::size_t k = i + 1; k < j; ++k) {
      for (const std::uint32_t v : {uses[i].lo, uses[i].hi})
        corners.unite(corner_of(mesh, uses[i].triangle, v), corner_of(mesh, uses[k].triangle, v));
    }
    i = j;
  }

  // A vertex whose corners fall into two or more sets has two or more fans. The first set
  // seen per vertex is remembered; any corner in another set marks the vertex.
  constexpr std::uint32_t kNone = UINT32_MAX;
  std::vector<std::uint32_t> first_fan(mesh.positions.size(), kNone);
  std::vector<std::uint8_t> several_fans(mesh.positions.size(), 0);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    if (has_repeated_index(tri)) continue;
    for (std::uint32_t k = 0; k < 3; ++k) {
      const std::uint32_t fan = corners.find(static_cast<std::uint32_t>(3 * t + k));
      std::uint32_t& first = first_fan[tri[k]];
      if (first == kNone)
        first = fan;
      else if (first != fan)
        several_fans[tri[k]] = 1;
    }
  }
  d.non_manifold_vertices = static_cast<std::size_t>(std::count(several_fans.begin(), several_fans.end(), 1));
}

/// Polygon k's indices, sorted, written into `out` (reused buffer).
void sorted_polygon(const Mesh& mesh, std::size_t k, std::vector<std::uint32_t>& out) {
  out.assign(mesh.polygon_indices.begin() + mesh.polygon_offsets[k],
             mesh.polygon_indices.begin() + mesh.polygon_offsets[k + 1]);
  std::sort(out.begin(), out.end());
}

/// Polygons whose sorted vertex list equals an earlier polygon's, and polygons naming a
/// vertex twice. Duplicates are found by sorting polygon ids on a hash of the sorted list,
/// then comparing exactly within runs of equal hash (so a hash collision costs time, never
/// a wrong count).
void diagnose_polygons(const Mesh& mesh, MeshDiagnostics& d) {
  const std::size_t n = mesh.polygon_count();
  struct Keyed {
    std::uint64_t hash;
    std::uint32_t polygon;
  };
  std::vector<Keyed> keys(n);
  std::vector<std::uint32_t> sorted;
  for (std::size_t k = 0; k < n; ++k) {
    sorted_polygon(mesh, k, sorted);
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) ++d.repeated_index_faces;
    std::uint64_t h = 0xcbf29ce484222325ull ^ sorted.size();  // FNV-1a over the 32-bit words
    for (const std::uint32_t v : sorted) h = (h ^ v) * 0x100000001b3ull;
    keys[k] = {h, static_cast<std::uint32_t>(k)};
  }
  tbb::parallel_sort(keys.begin(), keys.end(), [](const Keyed& x, const Keyed& y) {
    return x.hash != y.hash ? x.hash < y.hash : x.polygon < y.polygon;
  });
  std::vector<std::uint32_t> other;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i + 1;
    while (j < n && keys[j].hash == keys[i].hash) ++j;
    // Within a run, polygons are in file order: one is a duplicate when any earlier member
    // of the run has the same sorted list. Runs are tiny unless the file repeats a face often.
    for (std::size_t a = i + 1; a < j; ++a) {
      sorted_polygon(mesh, keys[a].polygon, sorted);
      for (std::size_t b = i; b < a; ++b) {
        sorted_polygon(mesh, keys[b].polygon, other);
        if (other == sorted) {
          ++d.duplicate_faces;
          break;
        }
      }
    }
    i = j;
  }
}

/// Unreferenced vertices and connected components (faces linked by shared vertices).
void diagnose_components(const Mesh& mesh, MeshDiagnostics& d) {
  const std::size_t nv = mesh.positions.size();
  DisjointSets sets(nv);
  std::vector<std::uint8_t> referenced(nv, 0);
  for (std::size_t k = 0; k < mesh.polygon_count(); ++k) {
    const std::uint32_t begin = mesh.polygon_offsets[k], end = mesh.polygon_offsets[k + 1];
    for (std::uint32_t i = begin; i < end; ++i) {
      referenced[mesh.polygon_indices[i]] = 1;
      if (i > begin) sets.unite(mesh.polygon_indices[begin], mesh.polygon_indices[i]);
    }
  }
  for (std::size_t v = 0; v < nv; ++v) {
    if (!referenced[v])
      ++d.unreferenced_vertices;
    else if (sets.find(static_cast<std::uint32_t>(v)) == v)
      ++d.components;  // one root per component; unreferenced vertices are not components
  }
}

}  // namespace

double surface_area(const Mesh& mesh) {
  double area = 0;
  for (const Triangle& t : mesh.triangles) area += 0.5 * length(triangle_cross(mesh, t));
  return area;
}

bool is_degenerate(const Mesh& mesh, std::size_t t) {
  const Vec3d c = triangle_cross(mesh, mesh.triangles[t]);
  return c.x == 0 && c.y == 0 && c.z == 0;
}

void diagnose(Mesh& mesh) {
  MeshDiagnostics d;
  d.halfedge_rejected_faces = mesh.diagnostics.halfedge_rejected_faces;  // the importer's
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    if (is_degenerate(mesh, t)) ++d.degenerate_triangles;
  diagnose_edges(mesh, d);
  diagnose_polygons(mesh, d);
  diagnose_components(mesh, d);
  mesh.diagnostics = d;
}

}  // namespace quadvis
