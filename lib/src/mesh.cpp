// Mesh basics and import diagnostics. Core layer: plain arrays only, no OpenMesh/VTK/CGAL.
//
// diagnose() is built on counting sorts by vertex (linear time and memory) followed by work
// local to each vertex, run in parallel; no std::map per edge, no global comparison sort.
// Every count is a sum over vertices, so it is the same whatever the number of threads.
#include <quadvis/mesh.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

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
  // Fan from the first corner: a valid triangulation of convex polygons (the usual case for
  // quads), and it adds no vertex, so per-vertex results need no remapping.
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
  void reset(std::size_t n) {
    parent_.resize(n);
    size_.assign(n, 1);
    std::iota(parent_.begin(), parent_.end(), std::uint32_t{0});
  }
  std::uint32_t find(std::uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  /// True when a and b were in different sets.
  bool unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
    return true;
  }

private:
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> size_;
};

/// Counts summed over vertices; combined across threads by addition, so the totals do not
/// depend on how TBB splits the work.
struct VertexCounts {
  std::size_t boundary_edges = 0, non_manifold_edges = 0, non_manifold_vertices = 0;
  VertexCounts& operator+=(const VertexCounts& o) {
    boundary_edges += o.boundary_edges;
    non_manifold_edges += o.non_manifold_edges;
    non_manifold_vertices += o.non_manifold_vertices;
    return *this;
  }
};

/// Edge statistics and fans per vertex, from each vertex's "link": for every triangle at v, the
/// pair of its other two corners. An edge (v, w) with v < w is used by as many triangles as w
/// appears in v's link; the fans around v are the connected components of the link graph
/// (triangles sharing an edge at v share a link vertex). Building the link lists is one counting
/// sort by vertex; everything after is local to a vertex, so it runs in parallel without a
/// global sort or a map per edge.
///
/// Decision: edges are counted over the tracing triangles, on vertex indices as stored,
/// skipping triangles that name a vertex twice. Those are zero-area and their "edges" (one of
/// zero length, one doubled) are no adjacency; counting them would turn a face like (a, b, b)
/// into a false non-manifold or boundary edge. Zero-area triangles with three distinct vertices
/// (slivers) are counted: they still join their neighbours, and leaving them out would open fake
/// holes in an otherwise closed mesh. Polygon diagonals introduced by the fan appear in two
/// triangles, so they count as ordinary interior edges.
void diagnose_edges(const Mesh& mesh, MeshDiagnostics& d) {
  const std::size_t nv = mesh.positions.size();
  std::vector<std::size_t> start(nv + 1, 0);
  for (const Triangle& t : mesh.triangles) {
    if (has_repeated_index(t)) continue;
    for (const std::uint32_t v : t) ++start[v + 1];
  }
  std::partial_sum(start.begin(), start.end(), start.begin());
  struct Link {
    std::uint32_t a, b;
  };
  std::vector<Link> links(start[nv]);
  for (const Triangle& t : mesh.triangles) {  // start[v] runs to the end of v's list ...
    if (has_repeated_index(t)) continue;
    links[start[t[0]]++] = {t[1], t[2]};
    links[start[t[1]]++] = {t[2], t[0]};
    links[start[t[2]]++] = {t[0], t[1]};
  }
  std::copy_backward(start.begin(), start.end() - 1, start.end());  // ... and is moved back
  start[0] = 0;
  const VertexCounts total = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, nv, 4096), VertexCounts{},
      [&](const tbb::blocked_range<std::size_t>& range, VertexCounts counts) {
        std::vector<std::uint32_t> around;  // link vertices, with repeats
        std::vector<std::uint32_t> ids;     // distinct link vertices
        DisjointSets fans(0);
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
          if (start[v] == start[v + 1]) continue;
          around.clear();
          for (std::size_t i = start[v]; i < start[v + 1]; ++i) around.insert(around.end(), {links[i].a, links[i].b});
          std::sort(around.begin(), around.end());
          ids.clear();
          for (std::size_t i = 0; i < around.size();) {
            std::size_t j = i + 1;
            while (j < around.size() && around[j] == around[i]) ++j;
            if (around[i] > v) {  // each edge counted once, at its smaller vertex
              if (j - i == 1) ++counts.boundary_edges;
              if (j - i > 2) ++counts.non_manifold_edges;
            }
            ids.push_back(around[i]);
            i = j;
          }
          auto local = [&](std::uint32_t w) {
            return static_cast<std::uint32_t>(std::lower_bound(ids.begin(), ids.end(), w) - ids.begin());
          };
          fans.reset(ids.size());
          std::size_t components = ids.size();
          for (std::size_t i = start[v]; i < start[v + 1]; ++i)
            if (fans.unite(local(links[i].a), local(links[i].b))) --components;
          if (components > 1) ++counts.non_manifold_vertices;
        }
        return counts;
      },
      [](VertexCounts x, const VertexCounts& y) { return x += y; });
  d.boundary_edges = total.boundary_edges;
  d.non_manifold_edges = total.non_manifold_edges;
  d.non_manifold_vertices = total.non_manifold_vertices;
}

/// Polygons whose sorted vertex list equals an earlier polygon's, and polygons naming a vertex
/// twice. Equal polygons have the same smallest vertex, so polygons are bucketed by it (a
/// counting sort) and compared exactly within each bucket, which holds a handful of polygons.
void diagnose_polygons(const Mesh& mesh, MeshDiagnostics& d) {
  const std::size_t n = mesh.polygon_count();
  const std::size_t nv = mesh.positions.size();
  auto smallest = [&](std::size_t k) {
    const auto begin = mesh.polygon_indices.begin() + mesh.polygon_offsets[k];
    const auto end = mesh.polygon_indices.begin() + mesh.polygon_offsets[k + 1];
    return begin == end ? 0u : *std::min_element(begin, end);
  };
  std::vector<std::size_t> start(nv + 1, 0);
  for (std::size_t k = 0; k < n; ++k) ++start[smallest(k) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<std::uint32_t> bucketed(n);
  for (std::size_t k = 0; k < n; ++k) bucketed[start[smallest(k)]++] = static_cast<std::uint32_t>(k);
  std::copy_backward(start.begin(), start.end() - 1, start.end());  // as in diagnose_edges
  start[0] = 0;
  struct PolygonCounts {
    std::size_t duplicates = 0, repeated = 0;
  };
  const PolygonCounts total = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, nv, 4096), PolygonCounts{},
      [&](const tbb::blocked_range<std::size_t>& range, PolygonCounts counts) {
        std::vector<std::vector<std::uint32_t>> sorted;  // the bucket's polygons, each sorted
        std::size_t used = 0;
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
          used = 0;
          for (std::size_t i = start[v]; i < start[v + 1]; ++i) {
            const std::uint32_t k = bucketed[i];
            if (used == sorted.size()) sorted.emplace_back();
            std::vector<std::uint32_t>& s = sorted[used++];
            s.assign(mesh.polygon_indices.begin() + mesh.polygon_offsets[k],
                     mesh.polygon_indices.begin() + mesh.polygon_offsets[k + 1]);
            std::sort(s.begin(), s.end());
            if (std::adjacent_find(s.begin(), s.end()) != s.end()) ++counts.repeated;
          }
          // Every polygon equal to another one of the bucket, but the first of its kind.
          std::sort(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(used));
          for (std::size_t i = 1; i < used; ++i)
            if (sorted[i] == sorted[i - 1]) ++counts.duplicates;
        }
        return counts;
      },
      [](PolygonCounts x, const PolygonCounts& y) {
        x.duplicates += y.duplicates;
        x.repeated += y.repeated;
        return x;
      });
  d.duplicate_faces = total.duplicates;
  d.repeated_index_faces = total.repeated;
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

bool skips(const Mesh& mesh, const Ray& ray, std::uint32_t triangle) {
  if (triangle == ray.skip_triangle) return true;
  if (ray.skip_vertex >= mesh.positions.size()) return false;
  const Triangle& t = mesh.triangles[triangle];
  return has_corner_at(mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]],
                       mesh.positions[ray.skip_vertex]);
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
