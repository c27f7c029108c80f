#pragma once
/// \file The acceleration structures: the quad-BVH (Qbvh, 4 children tested at once in
/// SSE lanes) and the binary BVH (Bvh2, the baseline), both from one binned-SAH builder.

#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace quadvis {

/// Which traversal kernels run. `scalar` is the reference (plain loops over 4 lanes; its
/// occluded_from_origin runs the packet loop over plain 16-lane arrays); `sse41` the SSE4.1
/// kernels; `avx2` (only where the CPU has AVX2) kernels over 8-wide nodes made from the quad-BVH,
/// eight child boxes in one AVX test, for single rays and for 16-ray packets in
/// occluded_from_origin (the quad-BVH's Tri4 blocks and triangle test in SSE lanes). The default is the best this CPU runs,
/// overridden by the environment variable QUADVIS_ISA=scalar|sse41|avx2 so tests and users can
/// force a path.
enum class Isa { scalar, sse41, avx2 };
const char* isa_name(Isa isa);
/// Every path this build has and this CPU can run, reference first.
std::vector<Isa> available_isas();
/// Whether `isa` is one of available_isas().
bool isa_available(Isa isa);
/// Whether Qbvh::occluded_from_origin traces packets on `isa` (avx2, and the scalar reference);
/// elsewhere it is the single-ray loop (the same answers either way).
bool traces_packets(Isa isa);
/// QUADVIS_ISA if set (throws InputError on an unknown or unavailable value), else the best.
Isa default_isa();

struct BuildOptions {
  unsigned max_leaf_size = 4;  ///< triangles per leaf at most (1..16)
  /// SAH bins per axis for ranges of 17–64 primitives; larger ranges use twice as many (at most
  /// 64), ranges of up to 16 an exact sweep over their sorted centroids (build_binned_sah.cpp).
  unsigned bins = 16;
};

/// The shape of a built tree, for `info` and the benchmark.
struct BvhStats {
  double build_ms = 0;            ///< 0 for a tree read from a .qbvh file (bvh_file.hpp) ...
  double load_ms = 0;             ///< ... which took this long to read and verify instead
  std::size_t triangles = 0;      ///< triangles in the tree (zero-area ones excluded)
  std::size_t inner_nodes = 0;
  std::size_t leaves = 0;
  std::size_t max_leaf_depth = 0; ///< root = depth 0
  double mean_leaf_depth = 0;
  double mean_leaf_size = 0;      ///< triangles per leaf
  double sah_cost = 0;            ///< SAH with traversal cost 1 per node visit, 1 per triangle test
  std::size_t node_bytes = 0;       ///< the tree's nodes (Qbvh: its 4-wide nodes, what a .qbvh holds)
  std::size_t triangle_bytes = 0;
  /// Qbvh on avx2: the 8-wide nodes its kernels walk, made from the 4-wide ones at build or load
  /// (0 on the other paths, and for Bvh2).
  std::size_t wide8_node_bytes = 0;
  /// Whether the tracer keeps the node_bytes: false for a Qbvh built on avx2, which lets its 4-wide
  /// nodes go once the 8-wide ones are made (and makes them back from those to save).
  bool holds_nodes = true;
  /// What the tracer holds to trace: the nodes it keeps and the triangle blocks.
  std::size_t tracer_bytes() const { return (holds_nodes ? node_bytes : 0) + wide8_node_bytes + triangle_bytes; }
  /// tracer_bytes per triangle in the tree.
  double bytes_per_triangle() const { return triangles ? double(tracer_bytes()) / double(triangles) : 0.0; }
};

/// The work of the quad-BVH's single-ray loop over a batch of rays (Qbvh::count_occluded,
/// count_intersect): totals over `rays`, and the per-ray means. A diagnostic, what README's
/// "Where the time goes" reports: the loop is the timed kernels' own, compiled a second time
/// with counters, so the answers, traversal order and nodes are theirs.
struct TraversalCounts {
  std::size_t rays = 0;
  std::size_t hits = 0;            ///< rays occluded (count_occluded) or hit (count_intersect)
  unsigned node_width = 4;         ///< the nodes walked: 4 (the quad-BVH's) or 8 (the avx2 path's)
  std::uint64_t nodes = 0;         ///< inner nodes visited: slab tests of node_width boxes, the root's included
  std::uint64_t blocks = 0;        ///< Tri4 blocks tested: 4-wide triangle tests
  /// Triangle lanes past the float sign test and the skip rule: the lanes whose edge functions,
  /// t (and for closest hit u, v) the test computes in double, a leaf's padding lanes (its
  /// first triangle repeated) included. Any hit returns at a block's first hit, so for it these
  /// are an upper bound of the lanes actually computed.
  std::uint64_t candidates = 0;
  double hit_fraction() const { return rays ? double(hits) / double(rays) : 0.0; }
  double nodes_per_ray() const { return rays ? double(nodes) / double(rays) : 0.0; }
  double blocks_per_ray() const { return rays ? double(blocks) / double(rays) : 0.0; }
  double candidates_per_ray() const { return rays ? double(candidates) / double(rays) : 0.0; }
};

/// Qbvh::build and Bvh2::build keep the large arrays they free (up to 64 MiB of them) mapped, for
/// the next build in the process to reuse instead of faulting fresh pages (an application that
/// rebuilds its scene; the bench): this returns them to the system. For a process that builds once.
void release_build_memory();

/// Binary BVH: 32-byte nodes, scalar traversal. The baseline the quad-BVH is measured against.
/// The mesh must outlive the tracer (the skip rule reads its vertices).
class Bvh2 final : public Tracer {
public:
  static std::unique_ptr<Bvh2> build(const Mesh& mesh, const BuildOptions& options = {});
  ~Bvh2() override;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override;
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override;
  using Tracer::intersect;
  using Tracer::occluded;
  std::string name() const override { return "bvh2"; }
  const BvhStats& stats() const;

  struct Impl;
private:
  explicit Bvh2(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Quad-BVH: 128-byte nodes holding 4 child boxes as SIMD lanes, leaves of up to 4
/// triangles pre-packed for the 4-wide watertight test. On avx2 it traces 8-wide nodes made from
/// the 4-wide ones (a tree built on avx2 keeps only those; see BvhStats). The mesh must outlive
/// the tracer.
class Qbvh final : public Tracer {
public:
  /// Throws std::invalid_argument for an `isa` this CPU cannot run (not in available_isas()).
  static std::unique_ptr<Qbvh> build(const Mesh& mesh, const BuildOptions& options = {},
                                     Isa isa = default_isa());
  ~Qbvh() override;
  using Tracer::intersect;
  using Tracer::occluded;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override;
  /// occluded()'s answers; with `avx2` (and the `scalar` reference), runs of rays sharing an
  /// origin and skip rule are traced as packets of 16.
  void occluded_from_origin(std::span<const Ray> rays, std::span<std::uint8_t> out) const override;
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override;
  /// Diagnostics, untimed: occluded() and intersect() through a counting copy of the single-ray
  /// loop isa() traces with: on avx2 the AVX2 loop over the 8-wide nodes, else the SSE4.1 loop
  /// over the 4-wide ones (the scalar path's visiting order is the same; TraversalCounts::node_width
  /// says which), writing the same answers to `out` and returning the work it did. Single-threaded.
  TraversalCounts count_occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const;
  TraversalCounts count_intersect(std::span<const Ray> rays, std::span<Hit> out) const;
  std::string name() const override;
  const BvhStats& stats() const;
  Isa isa() const;

  struct Impl;
private:
  friend struct QbvhAccess;  // lib/src/bvh: the .qbvh file code (bvh_file.hpp) reads and makes trees
  explicit Qbvh(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace quadvis
