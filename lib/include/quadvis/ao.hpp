#pragma once
/// \file Ambient occlusion and bent normals (SPEC.md §Definitions), per vertex or per face.

#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <cstdint>
#include <functional>
#include <span>
#include <limits>
#include <vector>

namespace quadvis {

/// Where vertex normals come from: the file's (an error when it has none), the
/// area-weighted or the angle-weighted average of the incident faces' normals, or `automatic`:
/// the file's when it has them, else area-weighted (SPEC.md).
enum class NormalSource { automatic, file, area, angle };

/// Per-vertex normals of the mesh by `source`; unit length, or zero for a vertex no
/// non-degenerate face uses. Throws InputError for `file` when the mesh has none.
std::vector<Vec3f> vertex_normals(const Mesh& mesh, NormalSource source);
/// Unit normal of each triangle (zero for a degenerate one), by its winding.
std::vector<Vec3f> triangle_normals(const Mesh& mesh);

/// Called now and then from worker threads with (rays done, rays total).
using ProgressFn = std::function<void(std::uint64_t done, std::uint64_t total)>;

struct AoOptions {
  unsigned samples = 256;
  float max_distance = std::numeric_limits<float>::infinity();
  std::uint64_t seed = 1;
  bool per_face = false;       ///< per polygon (cell) instead of per vertex, see ambient_occlusion
  bool bent_normals = false;
  NormalSource normals = NormalSource::automatic;
  ProgressFn progress;         ///< optional
};

struct AoResult {
  std::vector<float> ao;             ///< one per vertex (or per polygon with per_face)
  std::vector<Vec3f> bent_normals;   ///< same count, when asked
  std::vector<Vec3f> normals;        ///< the normals the rays were cast around
  std::uint64_t rays = 0;
};

/// The cosine-weighted hemisphere direction `i` of `n` for point `point` (a vertex or face
/// index) around `normal`: a Hammersley set of n points, rotated per point by a
/// Cranley–Patterson shift hashed from (seed, point), mapped by Malley's method.
Vec3f ao_direction(Vec3f normal, unsigned i, unsigned n, std::uint64_t seed, std::uint64_t point);

/// AO estimate at each vertex (or, with per_face, each polygon: from the centroid of its
/// largest triangle, around that triangle's normal, skipping that triangle): the fraction of `samples` cosine-weighted directions
/// whose ray travels max_distance without a hit (the skip rule of ray.hpp applied to the
/// vertex or face it leaves from). Multi-threaded with TBB (the caller's arena); the result
/// is the same for any thread count.
AoResult ambient_occlusion(const Tracer& tracer, const Mesh& mesh, const AoOptions& options);

class AoRayGenerator;
/// The AO of points [first, first + count) alone (a distributed run's share, see tools/quadvis/
/// distributed.hpp): ao, bent_normals and normals hold `count` values, the very values
/// ambient_occlusion gives those points; `rays` counts the share's rays. options.progress of the
/// generator is called with the share's (rays done, rays total).
AoResult ambient_occlusion(const Tracer& tracer, const AoRayGenerator& rays, std::size_t first, std::size_t count);

/// The rays `ambient_occlusion` traces, point by point (vertex, or polygon with per_face):
/// shared by the AO query, the benchmark and `check`, so all trace the very same rays.
class AoRayGenerator {
public:
  AoRayGenerator(const Mesh& mesh, const AoOptions& options);
  /// Vertices (or polygons with per_face).
  std::size_t points() const { return sources_.size(); }
  /// The normals the rays are cast around, one per point.
  const std::vector<Vec3f>& normals() const { return normals_; }
  /// False for a point with nothing to see from (an unreferenced vertex, a degenerate face):
  /// its AO is 1 by convention and it casts no rays.
  bool casts_rays(std::size_t point) const { return !(sources_[point].normal == Vec3f{}); }
  /// Writes the options.samples rays of `point` into out (out.size() == samples).
  void rays(std::size_t point, std::span<Ray> out) const;
  /// Ray `sample` of `point` alone: the same ray rays() writes at index `sample`.
  Ray ray(std::size_t point, unsigned sample) const;
  const AoOptions& options() const { return options_; }

private:
  struct Source {
    Vec3f origin, normal;
    std::uint32_t skip_vertex = kInvalid, skip_triangle = kInvalid;
  };
  std::vector<Source> sources_;
  std::vector<Vec3f> normals_;
  AoOptions options_;
};

}  // namespace quadvis
