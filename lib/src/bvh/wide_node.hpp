#pragma once
// Node and leaf layouts of the quad-BVH. Plain aligned arrays, no intrinsics, so tests and
// (later) serialisation need no ISA; the kernels load the arrays aligned.

#include <quadvis/ray.hpp>

#include <cstddef>
#include <cstdint>
#include <iterator>
#include <limits>

namespace quadvis::bvh {

/// A 4-wide inner node: the boxes of its four children as SoA lanes, so one SIMD slab
/// test covers all four. Unused slots hold an empty box (lo = +inf, hi = -inf), which the
/// sign-selected slab test never hits, so the kernels need no slot count.
/// Near-to-far order for closest hit comes from the per-lane entry distances that the slab
/// test computes anyway, so the node stores no ordering data.
struct alignas(64) WideNode4 {
  float lo_x[4], hi_x[4];  //  32 B
  float lo_y[4], hi_y[4];  //  32 B
  float lo_z[4], hi_z[4];  //  32 B
  std::uint32_t child[4];  //  16 B  inner: node index; leaf: kLeafBit | first Tri4 block
  std::uint8_t blocks[4];  //   4 B  leaf: number of Tri4 blocks (0 for inner or empty slots)
  std::uint8_t pad[12];    //  12 B  total 128 B = two cache lines
};
static_assert(sizeof(WideNode4) == 128);

/// An 8-wide inner node, for the AVX2 kernels only: the same SoA layout with eight lanes, one
/// __m256 slab test for all eight children. Made from the quad-BVH by widen_to_8
/// (widen_to_8.hpp): the same leaves (child = kLeafBit | first Tri4 block of the quad-BVH's
/// blocks, which both share), empty slots as in WideNode4.
/// It also records which 4-wide nodes it was made of, so that narrow_to_4 can give the 4-wide
/// nodes back: a treelet of them, numbered in the order they were opened — 0 the 4-wide node it
/// started from, k ≥ 1 the k-th inner child opened, a child of 4-wide node treelet_parent[k] —
/// and owner[i], the one of them whose child slot i was.
struct alignas(64) WideNode8 {
  float lo_x[8], hi_x[8];           //  64 B
  float lo_y[8], hi_y[8];           //  64 B
  float lo_z[8], hi_z[8];           //  64 B
  std::uint32_t child[8];           //  32 B
  std::uint8_t blocks[8];           //   8 B
  std::uint8_t owner[8];            //   8 B
  std::uint8_t treelet_parent[8];   //   8 B  (entry 0 unused)
  std::uint8_t pad[8];              //   8 B  total 256 B = four cache lines
};
static_assert(sizeof(WideNode8) == 256);

inline constexpr std::uint32_t kLeafBit = 0x80000000u;
inline constexpr std::uint32_t kEmptySlot = 0xFFFFFFFFu;

/// A WideNode4 or WideNode8 whose every slot is empty (lo = +inf, hi = -inf, kEmptySlot, no
/// blocks), every other byte zero: what the builders fill.
template <class Node>
Node empty_node() {
  Node n{};
  for (std::size_t i = 0; i < std::size(n.child); ++i) {
    n.lo_x[i] = n.lo_y[i] = n.lo_z[i] = std::numeric_limits<float>::infinity();
    n.hi_x[i] = n.hi_y[i] = n.hi_z[i] = -std::numeric_limits<float>::infinity();
    n.child[i] = kEmptySlot;
  }
  return n;
}

/// Four triangles packed for the 4-wide watertight test: vertex coordinates as SoA lanes,
/// a[axis][lane]. The vertices are stored, not edges, because the watertight test needs
/// the very same transformed vertex for every triangle sharing it. A leaf whose triangle
/// count is not a multiple of 4 repeats its block's first triangle (same id) in the unused
/// lanes: a duplicate hit of the same triangle changes no answer, and no lane mask is needed.
struct alignas(16) Tri4 {
  float a[3][4];          //  48 B
  float b[3][4];          //  48 B
  float c[3][4];          //  48 B
  std::uint32_t id[4];    //  16 B  triangle index in the mesh; total 160 B
};
static_assert(sizeof(Tri4) == 160);

/// What the kernels trace: plain pointers, so kernel translation units see no std containers.
struct QbvhView {
  const WideNode4* nodes = nullptr;   ///< nodes[0] is the root; null for an empty tree
  const Tri4* blocks = nullptr;
  const WideNode8* nodes8 = nullptr;  ///< the AVX2 kernels' 8-wide nodes over the same blocks (else null)
  const Vec3f* mesh_positions = nullptr;  ///< the mesh's vertices: where a ray's skip_vertex is
  std::size_t mesh_vertices = 0;
};

/// Traversal stack depth bound: the builder caps the binary depth (see build_binned_sah.hpp),
/// each wide node pops one entry and pushes at most four.
inline constexpr int kMaxBinaryDepth = 72;
inline constexpr int kWideStackSize = 3 * kMaxBinaryDepth + 8;
/// The same for 8-wide nodes (at most seven pushes a node, no more levels than the quad-BVH).
inline constexpr int kWide8StackSize = 7 * kMaxBinaryDepth + 8;

/// One ISA's kernels, exported by kernels_<isa>.cpp as a plain table of function pointers.
/// occluded_from_origin: Tracer::occluded_from_origin's answers (occluded()'s, bit for bit), as
/// packets of rays sharing an origin where the ISA has a packet kernel (traverse_packet.hpp).
struct KernelTable {
  void (*occluded)(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n);
  void (*intersect)(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n);
  void (*occluded_from_origin)(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n);
};
extern const KernelTable kKernelsScalar;
extern const KernelTable kKernelsSse41;
extern const KernelTable kKernelsAvx2;

/// The Counters policy of traverse.hpp's loops that counts their work (see NoCounters there).
struct KernelCounts {
  static constexpr bool enabled = true;
  std::uint64_t nodes = 0, blocks = 0, candidates = 0;
};

/// The counting kernels, for the untimed Qbvh::count_occluded / count_intersect: the single-ray
/// loops compiled with KernelCounts, giving the same answers in `out` and adding their work to
/// `counts`. kernels_sse41.cpp's walk the 4-wide nodes (QbvhView::nodes), kernels_avx2.cpp's the
/// 8-wide ones (QbvhView::nodes8), each the loop of its timed single-ray kernels.
struct CountingKernels {
  void (*occluded)(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n, KernelCounts& counts);
  void (*intersect)(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n, KernelCounts& counts);
};
extern const CountingKernels kCountingSse41;
extern const CountingKernels kCountingAvx2;

}  // namespace quadvis::bvh
