#pragma once
/// \file Visibility from viewpoints (SPEC.md §Definitions): which vertices each viewpoint
/// (camera, sensor, observer) sees.

#include <quadvis/ao.hpp>  // NormalSource, ProgressFn, vertex_normals
#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <vector>

namespace quadvis {

/// Up to this many viewpoints, visibility() returns one 0/1 array per viewpoint (`Visible_<k>`
/// in files); beyond it only the counts, and the bits through the block callback.
inline constexpr std::size_t kMaxVisibleArrays = 64;

struct VisibilityOptions {
  std::optional<float> epsilon;  ///< as in LosOptions; default: default_epsilon(mesh)
  /// With `facing`, v is seen from c only when dot(normal(v), c − v) > 0 (strictly: a viewpoint
  /// in v's tangent plane does not see it). Pairs that fail it are not traced.
  bool facing = true;
  NormalSource normals = NormalSource::automatic;
  ProgressFn progress;  ///< optional; (pairs done, pairs total)
  /// Only vertices [first_vertex, first_vertex + vertex_count) (clamped to the mesh), a share of
  /// a distributed run: the per-vertex arrays of the result then hold those vertices only (index
  /// v − first_vertex), the per-viewpoint counts and the totals count their pairs only.
  std::size_t first_vertex = 0;
  std::size_t vertex_count = std::numeric_limits<std::size_t>::max();
};

/// The visibility bits of `count` consecutive vertices from `first`: viewpoint k sees vertex
/// first + i when bit k % 64 of bits[i · words_per_vertex + k / 64] is set.
struct VisibilityBlock {
  std::size_t first = 0;
  std::size_t count = 0;
  std::size_t words_per_vertex = 0;
  std::span<const std::uint64_t> bits;

  bool sees(std::size_t i, std::size_t k) const { return (bits[i * words_per_vertex + k / 64] >> (k % 64)) & 1u; }
};

/// Called with consecutive blocks of vertices, in vertex order, on the calling thread; the
/// bits are valid only during the call.
using VisibilityBlockFn = std::function<void(const VisibilityBlock& block)>;

struct VisibilityResult {
  std::vector<std::int32_t> view_count;            ///< per vertex (of the options' range): viewpoints that see it
  std::vector<std::vector<std::uint8_t>> visible;  ///< [k][v] = 1 when viewpoint k sees vertex v; only for ≤ kMaxVisibleArrays viewpoints, else empty
  std::vector<std::int32_t> seen_vertices;         ///< per viewpoint: vertices it sees
  std::vector<Vec3f> normals;                      ///< the vertex normals used for the facing test
  std::uint64_t pairs = 0;                         ///< vertices × viewpoints
  std::uint64_t traced = 0;                        ///< pairs traced (pairs failing the facing test, and pairs closer than 2ε, need none)
  std::uint64_t rays = 0;                          ///< rays traced: 1 a pair blocked in the half at the vertex, else 2
  std::uint64_t seen = 0;                          ///< pairs where the viewpoint sees the vertex
  float epsilon = 0;
};

/// Vertex v is seen from viewpoint c when segment c→v is visible (line_of_sight's ε window at
/// both ends, traced as segment_rays) and, with options.facing, v's normal faces c. The
/// triangles with a corner at v's position never block c→v (the skip rule of ray.hpp; see
/// visibility.cpp for why that is exact, not a loss). Vertices are handled in blocks, so with
/// on_block the bits of any number of viewpoints stream out in bounded memory.
/// So a viewpoint inside a closed mesh with outward normals sees none of its vertices (each faces
/// away); without facing it sees those of the inner side that no other part of the surface hides
/// (all of them for a convex mesh).
/// Multi-threaded with TBB; the same results for any thread count.
/// Precondition: every segment from a viewpoint to a vertex is traceable (segment_is_traceable).
VisibilityResult visibility(const Tracer& tracer, const Mesh& mesh, std::span<const Vec3f> viewpoints,
                            const VisibilityOptions& options, const VisibilityBlockFn& on_block = {});

}  // namespace quadvis
