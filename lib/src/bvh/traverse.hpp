#pragma once
// The quad-BVH traversal loops, written once over an ISA tag (simd/vfloat4.hpp) and a node width
// (Wide4: the quad-BVH's 4-wide nodes; Wide8: the 8-wide nodes of the AVX2 kernels, widen_to_8.hpp)
// and instantiated by kernels_<isa>.cpp. Three parts, as in Embree: the slab test of a node's
// children (box_test, four or eight lanes), the 4-wide watertight test of a leaf block
// (triangle_test), and the loop (trace) with an explicit stack; any-hit vs closest-hit is a
// compile-time flag.
// A second compile-time policy, Counters, counts the loop's work (Qbvh::count_occluded): the
// timed kernels use NoCounters, whose increments are discarded by `if constexpr`.

#include "bvh/wide_node.hpp"
#include "geometry/triangle_watertight.hpp"
#include "simd/vfloat4.hpp"
#include "simd/vfloat8.hpp"

#include <emmintrin.h>

#include <bit>
#include <cstddef>
#include <cmath>
#include <cstdint>
#include <limits>

namespace quadvis::bvh {

// Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013: with correctly rounded reciprocals,
// scaling the exit distance by 1 + 2·gamma(3) (gamma(n) = n·u/(1 - n·u), u = 2^-24) makes
// the slab test conservative: a box the exact ray touches is never culled by rounding.
inline constexpr float kUnitRoundoff = 0x1p-24f;
inline constexpr float kRobustFarScale = 1.0f + 2.0f * (3.0f * kUnitRoundoff / (1.0f - 3.0f * kUnitRoundoff));

/// The Counters policy of trace_from and triangle_test_relative: NoCounters (the default, what
/// every timed kernel instantiates) counts nothing, and the loops only touch a counter under
/// `if constexpr (Counters::enabled)`, so the code they compile to is that of the loop without
/// counters. KernelCounts (wide_node.hpp; the counting kernels of kernels_sse41.cpp and
/// kernels_avx2.cpp only) adds up, over the rays traced: inner nodes visited (box_test calls, the
/// root included), Tri4 blocks tested (triangle_test calls) and candidate lanes: lanes past the
/// float sign test and the skip rule, the ones the double path takes (a leaf's padding lanes,
/// Tri4, included). Closest hit computes every one; any hit stops at a block's first hit, so for
/// it they bound the double work from above (on armadillo's AO rays 0.181 a ray against 0.172
/// computed).
struct NoCounters {
  static constexpr bool enabled = false;
};

/// What box_test needs of a ray, for nodes of type Node (WideNode4 or WideNode8) tested in VF lanes.
template <class VF, class Node>
struct BoxRay {
  VF ox, oy, oz;   // origin, broadcast
  VF ix, iy, iz;   // 1/dir, exactly (±inf for a zero component; see box_test)
  VF fx, fy, fz;   // 1/dir * kRobustFarScale, for the far planes (box_test)
  VF tnear;
  // Byte offsets into a Node of the near and far planes of each axis, picked once by the
  // direction's sign (lo_a and hi_a are adjacent arrays), so box_test does no selects.
  std::uint32_t near_x, near_y, near_z, far_x, far_y, far_z;

  explicit BoxRay(const Ray& r) {
    tnear = VF::broadcast(r.tnear);
    ox = VF::broadcast(r.origin.x);
    oy = VF::broadcast(r.origin.y);
    oz = VF::broadcast(r.origin.z);
    // 1/dir in one division (each lane rounded as the scalar one; lane 3 is 1/tfar, unused).
    static_assert(offsetof(Ray, dir) + 16 == offsetof(Ray, tfar) + 4, "dir and tfar: one 16-byte load");
    alignas(16) float inv[4];
    _mm_store_ps(inv, _mm_div_ps(_mm_set1_ps(1.0f), _mm_loadu_ps(&r.dir.x)));
    const float inv_x = inv[0], inv_y = inv[1], inv_z = inv[2];
    ix = VF::broadcast(inv_x);
    iy = VF::broadcast(inv_y);
    iz = VF::broadcast(inv_z);
    fx = VF::broadcast(inv_x * kRobustFarScale);
    fy = VF::broadcast(inv_y * kRobustFarScale);
    fz = VF::broadcast(inv_z * kRobustFarScale);
    constexpr std::uint32_t row = sizeof(Node::lo_x);
    const auto planes = [](bool neg, std::uint32_t lo, std::uint32_t& near, std::uint32_t& far) {
      near = neg ? lo + row : lo;
      far = neg ? lo : lo + row;
    };
    planes(std::signbit(inv_x), offsetof(Node, lo_x), near_x, far_x);
    planes(std::signbit(inv_y), offsetof(Node, lo_y), near_y, far_y);
    planes(std::signbit(inv_z), offsetof(Node, lo_z), near_z, far_z);
  }
};

/// A ray prepared for the leaves of the quad-BVH's loop: the watertight triangle test on Tri4
/// blocks and the skip rule (the box test on nodes is a BoxRay beside it, of the width walked).
template <class Isa>
struct TraversalRay {
  using VF = simd::VFloat4<Isa>;
  geometry::WatertightRay w;
  // Byte offsets of the permuted axes' rows in Tri4::a. 64-bit, so that a row's address, block +
  // off + 48 (b) or + 96 (c), folds into one addressing mode; with 32-bit offsets the sums had to
  // be formed (and zero-extended) at every leaf: 23.1M → 21.3M instructions for the dining room's
  // first 20,032 AO rays on the avx2 single-ray loop (callgrind).
  std::size_t off_kx, off_ky, off_kz;
  VF wo_x, wo_y, wo_z;  // origin in the permuted axes of the watertight test
  VF sx, sy, sz;        // its shear constants
  bool has_skip;           // the ray has a skip rule (ray.hpp)
  bool skip_by_position;   // ... that names a vertex, at skip_position
  Vec3f skip_position;
  VF skip_px, skip_py, skip_pz;  // skip_position, broadcast
  std::uint32_t skip_triangle;

  TraversalRay(const Ray& r, const Vec3f* positions, std::size_t vertices)
      : w(geometry::prepare_watertight(r)) {
    off_kx = std::size_t(w.kx) * 16;
    off_ky = std::size_t(w.ky) * 16;
    off_kz = std::size_t(w.kz) * 16;
    const float o[3] = {w.origin.x, w.origin.y, w.origin.z};
    wo_x = VF::broadcast(o[w.kx]);
    wo_y = VF::broadcast(o[w.ky]);
    wo_z = VF::broadcast(o[w.kz]);
    sx = VF::broadcast(w.sx);
    sy = VF::broadcast(w.sy);
    sz = VF::broadcast(w.sz);
    skip_by_position = r.skip_vertex < vertices;
    skip_position = skip_by_position ? positions[r.skip_vertex] : Vec3f{};
    skip_px = VF::broadcast(skip_position.x);
    skip_py = VF::broadcast(skip_position.y);
    skip_pz = VF::broadcast(skip_position.z);
    skip_triangle = r.skip_triangle;
    has_skip = skip_by_position || skip_triangle != kInvalid;
  }
};
static_assert(offsetof(Tri4, b) == offsetof(Tri4, a) + 48 && offsetof(Tri4, c) == offsetof(Tri4, a) + 96 &&
              offsetof(Tri4, a) == 0);
static_assert(offsetof(WideNode4, hi_x) == offsetof(WideNode4, lo_x) + 16 &&
              offsetof(WideNode4, hi_y) == offsetof(WideNode4, lo_y) + 16 &&
              offsetof(WideNode4, hi_z) == offsetof(WideNode4, lo_z) + 16);
static_assert(offsetof(WideNode8, hi_x) == offsetof(WideNode8, lo_x) + 32 &&
              offsetof(WideNode8, hi_y) == offsetof(WideNode8, lo_y) + 32 &&
              offsetof(WideNode8, hi_z) == offsetof(WideNode8, lo_z) + 32);

/// The node width trace_from walks: Wide4 the quad-BVH's nodes (QbvhView::nodes) in VFloat4
/// lanes, Wide8 the AVX2 kernels' 8-wide nodes (QbvhView::nodes8) in VFloat8 lanes.
template <class Isa>
struct Wide4 {
  using Node = WideNode4;
  using VF = simd::VFloat4<Isa>;
  static constexpr int width = 4;
  static constexpr int stack_size = kWideStackSize;
  static const Node* nodes(const QbvhView& bvh) { return bvh.nodes; }
};
template <class Isa>
struct Wide8 {
  using Node = WideNode8;
  using VF = simd::VFloat8<Isa>;
  static constexpr int width = 8;
  static constexpr int stack_size = kWide8StackSize;
  static const Node* nodes(const QbvhView& bvh) { return bvh.nodes8; }
};

/// Bit i set when child i's box overlaps the ray on [tnear, tfar]; entry[i] its entry distance.
/// The exit distance, including the ray's own tfar, is scaled by kRobustFarScale: the box of
/// a triangle hit exactly at tfar (an inclusive bound, or the best hit so far) is never culled,
/// so every triangle tied at the closest distance is tested and the lowest id wins. The scale
/// is folded into the far planes' reciprocals (BoxRay::fx = fl(1/dir · scale)) and into
/// the caller's tfar, which takes the multiply off each node's dependency chain and keeps the
/// bound: fl((plane − o) · fl(fl(1/d) · s)) carries the same four roundings as
/// fl(fl((plane − o) · fl(1/d)) · s), and fl(min(a, b) · s) = min(fl(a · s), fl(b · s)) as
/// rounding is monotonic.
/// Near and far planes are picked by the direction's sign, so an empty slot (lo = +inf,
/// hi = -inf) gives entry +inf > exit -inf and is never hit. A zero direction component gives
/// ±inf distances, or NaN when the origin lies exactly on that slab's plane; SSE min/max return
/// their second operand when either is NaN, so the per-axis distances go first and the ray's
/// own (finite) tnear/tfar last: a NaN axis then constrains nothing, which is conservative.
/// `tnear` and `tfar_scaled` are the broadcast tnear and fl(tfar · kRobustFarScale).
template <class VF, class Node>
[[gnu::always_inline]] inline unsigned box_test(const BoxRay<VF, Node>& r, const Node& n, VF tnear, VF tfar_scaled,
                                                VF& entry) {
  const char* base = reinterpret_cast<const char*>(&n);
  const auto plane = [base](std::uint32_t offset) { return VF::load(reinterpret_cast<const float*>(base + offset)); };
  const VF near_x = (plane(r.near_x) - r.ox) * r.ix;
  const VF near_y = (plane(r.near_y) - r.oy) * r.iy;
  const VF near_z = (plane(r.near_z) - r.oz) * r.iz;
  const VF far_x = (plane(r.far_x) - r.ox) * r.fx;
  const VF far_y = (plane(r.far_y) - r.oy) * r.fy;
  const VF far_z = (plane(r.far_z) - r.oz) * r.fz;
  entry = vmax(near_x, vmax(near_y, vmax(near_z, tnear)));
  const VF exit = vmin(far_x, vmin(far_y, vmin(far_z, tfar_scaled)));
  return cmp_le(entry, exit);
}

/// Lanes of `tri` whose triangle the ray's skip rule (ray.hpp) excludes: its source triangle,
/// and triangles with a corner at its source vertex's position (compared on the block's own
/// copies of the vertices, which are the mesh's floats; the same == as has_corner_at, four
/// lanes at once).
template <class Isa>
inline unsigned skipped_lanes(const TraversalRay<Isa>& r, const Tri4& tri) {
  using VF = simd::VFloat4<Isa>;
  unsigned out = 0;
  if (r.skip_by_position) {
    const auto at = [&](const float (&v)[3][4]) {
      return mask_eq(VF::load(v[0]), r.skip_px) & mask_eq(VF::load(v[1]), r.skip_py) & mask_eq(VF::load(v[2]), r.skip_pz);
    };
    out = (at(tri.a) | at(tri.b) | at(tri.c)).movemask();
  }
  if (r.skip_triangle != kInvalid)
    for (int i = 0; i < 4; ++i) out |= unsigned(tri.id[i] == r.skip_triangle) << i;
  return out;
}

/// t of a lane that passed the sign test, with the very operations of geometry::hit_from_edges_double,
/// without the barycentrics: what any hit needs. (Calling that function and ignoring u, v costs 1.3%
/// more instructions on armadillo's AO rays: GCC keeps the divisions, which could trap.)
[[gnu::always_inline]] inline bool hit_t_double(double U, double V, double W, float Az, float Bz, float Cz, float tnear, float tfar) {
  const double det = U + V + W;
  if (det == 0.0) return false;
  const double T = U * Az + V * Bz + W * Cz;
  const float t = float(T / det);
  return t >= tnear && t <= tfar;
}

/// The watertight test (geometry/triangle_watertight.hpp) on the four lanes of a block, with the
/// same operations in the same order: the sign test in float on all four lanes at once, then t
/// and the barycentrics in double for the lanes inside (rarely more than one). Returns the mask
/// of lanes hit with t in [tnear, tfar] and not excluded by the ray's skip rule; t, u, v per
/// lane (AnyHit: returns at the first lane hit, and fills nothing). Lanes with an edge function
/// exactly zero go through the double fallback — after the skip rule, because a ray leaving a
/// vertex meets every triangle around it with two edge functions exactly zero.
///
/// triangle_test_relative is the test from the block's vertices minus the origin, in the ray's
/// permuted axes (A_k = tri.a[k] - origin[k], …), so that a packet of rays sharing an origin
/// subtracts once per block (traverse_packet.hpp); `skipped` () gives skipped_lanes, called
/// only when some lane is still a candidate.
template <class Isa, bool AnyHit, class Skipped, class Counters = NoCounters>
[[gnu::always_inline]] inline unsigned triangle_test_relative(
    const TraversalRay<Isa>& r, simd::VFloat4<Isa> Akx, simd::VFloat4<Isa> Aky, simd::VFloat4<Isa> Akz,
    simd::VFloat4<Isa> Bkx, simd::VFloat4<Isa> Bky, simd::VFloat4<Isa> Bkz, simd::VFloat4<Isa> Ckx,
    simd::VFloat4<Isa> Cky, simd::VFloat4<Isa> Ckz, const Skipped& skipped, float tfar, float* t_out, float* u_out,
    float* v_out, Counters* counters = nullptr) {
  using VF = simd::VFloat4<Isa>;
  const geometry::WatertightRay& w = r.w;
  const VF sx = r.sx, sy = r.sy;
  const VF Ax = Akx - sx * Akz, Ay = Aky - sy * Akz;
  const VF Bx = Bkx - sx * Bkz, By = Bky - sy * Bkz;
  const VF Cx = Ckx - sx * Ckz, Cy = Cky - sy * Ckz;
  const VF U = Cx * By - Cy * Bx;
  const VF V = Ax * Cy - Ay * Cx;
  const VF W = Bx * Ay - By * Ax;
  const VF zero = VF::broadcast(0.0f);
  const VF nonneg = mask_ge(U, zero) & mask_ge(V, zero) & mask_ge(W, zero);
  const VF nonpos = mask_le(U, zero) & mask_le(V, zero) & mask_le(W, zero);
  const VF zero_edge_v = mask_eq(U, zero) | mask_eq(V, zero) | mask_eq(W, zero);
  // Inside (no zero edge) or on an edge (double fallback); a lane with no zero edge whose
  // signs differ is out.
  unsigned candidates = (nonneg | nonpos | zero_edge_v).movemask();
  if (!candidates) return 0;
  if (r.has_skip) {
    candidates &= ~skipped();
    if (!candidates) return 0;
  }
  if constexpr (Counters::enabled) counters->candidates += unsigned(std::popcount(candidates));
  const unsigned zero_edge = zero_edge_v.movemask();
  const VF sz = r.sz;
  const VF Az = sz * Akz, Bz = sz * Bkz, Cz = sz * Ckz;
  alignas(16) float ax[4], ay[4], bx[4], by[4], cx[4], cy[4], az[4], bz[4], cz[4];
  Ax.store(ax), Ay.store(ay), Bx.store(bx), By.store(by), Cx.store(cx), Cy.store(cy);
  Az.store(az), Bz.store(bz), Cz.store(cz);
  unsigned hits = 0;
  for (; candidates; candidates &= candidates - 1) {
    const int i = std::countr_zero(candidates);
    const double Ue = geometry::edge_function_double(bx[i], by[i], cx[i], cy[i]);
    const double Ve = geometry::edge_function_double(cx[i], cy[i], ax[i], ay[i]);
    const double We = geometry::edge_function_double(ax[i], ay[i], bx[i], by[i]);
    // An edge-zero lane redoes the sign test in double (watertight_double_fallback); a lane
    // with no zero edge passed it in float, and its double signs are the float ones.
    if ((zero_edge >> i) & 1u)
      if ((Ue < 0 || Ve < 0 || We < 0) && (Ue > 0 || Ve > 0 || We > 0)) continue;
    if constexpr (AnyHit) {
      if (hit_t_double(Ue, Ve, We, az[i], bz[i], cz[i], w.tnear, tfar)) return 1u << i;
    } else {
      geometry::TriangleHit h;
      if (geometry::hit_from_edges_double(Ue, Ve, We, az[i], bz[i], cz[i], w.tnear, tfar, h)) {
        t_out[i] = h.t;
        u_out[i] = h.u;
        v_out[i] = h.v;
        hits |= 1u << i;
      }
    }
  }
  return hits;
}

template <class Isa, bool AnyHit, class Counters = NoCounters>
[[gnu::always_inline]] inline unsigned triangle_test(const TraversalRay<Isa>& r, const Tri4& tri, float tfar, float* t_out,
                                                     float* u_out, float* v_out, Counters* counters = nullptr) {
  using VF = simd::VFloat4<Isa>;
  const VF o_x = r.wo_x, o_y = r.wo_y, o_z = r.wo_z;
  // Rows tri.a[k], tri.b[k], tri.c[k] by byte offset (a, b, c are adjacent 48-byte arrays).
  const char* base = reinterpret_cast<const char*>(&tri);
  const auto row = [base](std::size_t offset) { return VF::load(reinterpret_cast<const float*>(base + offset)); };
  return triangle_test_relative<Isa, AnyHit>(
      r, row(r.off_kx) - o_x, row(r.off_ky) - o_y, row(r.off_kz) - o_z, row(r.off_kx + 48) - o_x,
      row(r.off_ky + 48) - o_y, row(r.off_kz + 48) - o_z, row(r.off_kx + 96) - o_x, row(r.off_ky + 96) - o_y,
      row(r.off_kz + 96) - o_z, [&r, &tri] { return skipped_lanes(r, tri); }, tfar, t_out, u_out, v_out, counters);
}

/// Every cache line of a node: a WideNode4's two, a WideNode8's four.
[[gnu::always_inline]] inline void prefetch_node(const WideNode4* n) { simd::prefetch(n); }
[[gnu::always_inline]] inline void prefetch_node(const WideNode8* n) {
  simd::prefetch(n);
  simd::prefetch(reinterpret_cast<const char*>(n) + 128);
}

/// An entry of trace_from's stack: ref an inner node's index or kLeafBit | a leaf's first block,
/// blocks the leaf's block count, dist (closest hit only) the entry distance. Any hit's is one
/// 64-bit word, written in one store: GCC 12 split the loop pushing a node's children as 12-byte
/// {ref, blocks, dist} entries into one loop per field (loop distribution), 21.3M → 20.2M
/// instructions on the rays above.
template <bool WithDist>
struct StackEntry {
  std::uint32_t ref_, blocks_;
  float dist;
  static StackEntry make(std::uint32_t ref, std::uint32_t blocks, float dist) { return {ref, blocks, dist}; }
  std::uint32_t ref() const { return ref_; }
  std::uint32_t blocks() const { return blocks_; }
};
template <>
struct StackEntry<false> {
  std::uint64_t bits;  // ref | blocks << 32
  static constexpr float dist = 0.0f;
  static StackEntry make(std::uint32_t ref, std::uint32_t blocks, float) { return {ref | std::uint64_t(blocks) << 32}; }
  std::uint32_t ref() const { return std::uint32_t(bits); }
  std::uint32_t blocks() const { return std::uint32_t(bits >> 32); }
};

/// Any hit (AnyHit = true: returns at the first hit) or closest hit (children visited near to
/// far, pruned by the best t so far; ties between triangles broken by the lower id so the
/// answer does not depend on traversal order).
///
/// The current node stays in a register and the loop descends into one hit child without a
/// stack round trip; only the others are pushed. Any hit: first the children the ray enters
/// from outside (entry > tnear), then those holding the ray's start; in each group the leaves
/// as soon as their box is hit, in lane order, then the inner children in reverse lane order
/// (the last descended into, the others pushed). An AO ray leaves the surface the boxes around
/// its origin hold, and what occludes it mostly lies ahead: on the
/// bench's AO rays (500k, 8-wide loop) this order cut the work (nodes + 1.3 blocks a ray) by
/// 32% on Sponza, 18% on the living room, 10% on the classroom, 2–7% on the scanned meshes,
/// 2% on the dining room and the staircase, against visiting by lane alone; line-of-sight by
/// −2…+3%. Sorting by entry distance does the opposite (the boxes around the origin all tie at
/// entry 0 and go first): more work on every mesh; farthest entry first saved less on most
/// meshes and sent a vertex's rays to different top subtrees (the dining room: more work, 46%
/// more L1 misses). Closest hit:
/// leaves and inner children alike go in entry-distance order, the nearest descended into, so a
/// near leaf shrinks tfar before farther boxes are opened; popped entries farther than the best
/// hit are dropped.
///
/// trace_from is the loop from the subtree `start` (a node index, or kLeafBit | first block with
/// `start_blocks` blocks) of a valid ray: the packets (traverse_packet.hpp) finish a ray left
/// alone in a subtree with it. `counters`: see NoCounters (null, and unused, without counters).
/// Wide: the nodes walked (Wide4, or the AVX2 kernels' Wide8), `br` the ray's box test on them;
/// the leaves and their triangle test are the same for both.
template <class Isa, bool AnyHit, class Counters = NoCounters, class Wide = Wide4<Isa>>
[[gnu::always_inline]] inline bool trace_from(const QbvhView& bvh, const TraversalRay<Isa>& r,
                                              const BoxRay<typename Wide::VF, typename Wide::Node>& br, float tfar,
                                              Hit* best, std::uint32_t start, std::uint32_t start_blocks,
                                              Counters* counters = nullptr) {
  using VF = typename Wide::VF;
  using Node = typename Wide::Node;
  const Node* const nodes = Wide::nodes(bvh);
  VF tfar_v = VF::broadcast(tfar * kRobustFarScale);
  bool found = false;

  // ref: inner node index, or kLeafBit | first block; blocks: the leaf's block count; dist
  // (closest hit only) the entry distance.
  using Entry = StackEntry<!AnyHit>;
  Entry stack[Wide::stack_size];
  int top = 0;
  alignas(16) float t[4], u[4], v[4];
  alignas(32) float entry_dist[Wide::width];

  std::uint32_t cur = start;
  std::uint32_t cur_blocks = start_blocks;
  for (;;) {
    if (!(cur & kLeafBit)) {
      const Node& node = nodes[cur];
      if constexpr (Counters::enabled) ++counters->nodes;
      VF entry;
      unsigned mask = box_test(br, node, br.tnear, tfar_v, entry);
      if constexpr (AnyHit) {
        // The children the ray enters from outside (entry > tnear) before those holding its
        // start; in each group the leaves first, in lane order, then the inner children, in
        // reverse lane order. When both groups are hit, push the inner children and then the
        // leaves holding the start, and go on with the others: push their inner children, then
        // their leaves but the first, and go on with the first leaf (without leaves, with the
        // last inner child).
        const unsigned leaf_lanes = VF::sign_mask(node.child);
        if (mask & (mask - 1)) {
          const unsigned ahead = mask & cmp_gt(entry, br.tnear);
          if (ahead && ahead != mask) {
            // The push loops below, written out again: as lambdas shared by the three cases
            // they cost 0.4–3.4% more instructions (callgrind, dining room and Sponza).
            for (unsigned m = mask & ~ahead & ~leaf_lanes; m; m &= m - 1) {
              const std::uint32_t child = node.child[std::countr_zero(m)];
              prefetch_node(nodes + child);
              stack[top++] = Entry::make(child, 0, 0.0f);
            }
            for (unsigned m = mask & ~ahead & leaf_lanes; m; m &= ~(1u << (31 - std::countl_zero(m)))) {
              const int i = 31 - std::countl_zero(m);
              stack[top++] = Entry::make(node.child[i], node.blocks[i], 0.0f);
            }
            mask = ahead;
          }
        }
        const unsigned leaves = mask & leaf_lanes;
        unsigned inner = mask & ~leaves;
        if (!leaves && inner) {
          for (; inner & (inner - 1); inner &= inner - 1) {
            const std::uint32_t child = node.child[std::countr_zero(inner)];
            prefetch_node(nodes + child);
            stack[top++] = Entry::make(child, 0, 0.0f);
          }
          cur = node.child[std::countr_zero(inner)];
          continue;
        }
        if (leaves) {
          for (; inner; inner &= inner - 1) {
            const std::uint32_t child = node.child[std::countr_zero(inner)];
            prefetch_node(nodes + child);
            stack[top++] = Entry::make(child, 0, 0.0f);
          }
          for (unsigned m = leaves & (leaves - 1); m; m &= ~(1u << (31 - std::countl_zero(m)))) {
            const int i = 31 - std::countl_zero(m);
            stack[top++] = Entry::make(node.child[i], node.blocks[i], 0.0f);
          }
          const int i = std::countr_zero(leaves);
          cur = node.child[i];
          cur_blocks = node.blocks[i];
          continue;
        }
      } else {
        if (mask) {
          const int i0 = std::countr_zero(mask);
          mask &= mask - 1;
          if (!mask) {  // one child: descend, no stack
            cur = node.child[i0];
            cur_blocks = node.blocks[i0];
            continue;
          }
          entry.store(entry_dist);
          // Two or more: push them all, sort the pushed ones by entry distance (descending, so
          // the nearest is on top), pop the nearest.
          const int first = top;
          stack[top++] = Entry::make(node.child[i0], node.blocks[i0], entry_dist[i0]);
          for (; mask; mask &= mask - 1) {
            const int i = std::countr_zero(mask);
            const Entry x = Entry::make(node.child[i], node.blocks[i], entry_dist[i]);
            if (!(x.ref() & kLeafBit)) prefetch_node(nodes + x.ref());
            int b = top++;
            for (; b > first && stack[b - 1].dist < x.dist; --b) stack[b] = stack[b - 1];
            stack[b] = x;
          }
          const Entry e = stack[--top];
          cur = e.ref();
          cur_blocks = e.blocks();
          continue;
        }
      }
    } else if constexpr (AnyHit) {
      const Tri4* block = bvh.blocks + (cur & ~kLeafBit);
      for (unsigned b = 0; b < cur_blocks; ++b) {
        if constexpr (Counters::enabled) ++counters->blocks;
        if (triangle_test<Isa, true>(r, block[b], tfar, t, u, v, counters)) return true;
      }
    } else {
      const Tri4* block = bvh.blocks + (cur & ~kLeafBit);
      for (unsigned b = 0; b < cur_blocks; ++b, ++block) {
        if constexpr (Counters::enabled) ++counters->blocks;
        unsigned hits = triangle_test<Isa, false>(r, *block, tfar, t, u, v, counters);
        for (; hits; hits &= hits - 1) {
          const int k = std::countr_zero(hits);
          const std::uint32_t id = block->id[k];
          if (!found || t[k] < best->t || (t[k] == best->t && id < best->triangle)) {
            *best = {t[k], id, u[k], v[k]};
            found = true;
            tfar = t[k];
          }
        }
      }
      tfar_v = VF::broadcast(tfar * kRobustFarScale);
    }
    // Pop the next entry (closest hit: skipping those now farther than the best hit).
    for (;;) {
      if (top == 0) return found;
      const Entry e = stack[--top];
      if (!AnyHit && e.dist > tfar * kRobustFarScale) continue;
      cur = e.ref();
      cur_blocks = e.blocks();
      break;
    }
  }
}

/// One ray from the root of Wide's nodes; `counters` as in trace_from (NoCounters: the null
/// default is a compile-time constant, nothing is passed per ray). occluded_batch inlines it;
/// trace is the out-of-line call of intersect_batch and of the packets' lone rays.
template <class Isa, bool AnyHit, class Wide = Wide4<Isa>, class Counters = NoCounters>
[[gnu::always_inline]] inline bool trace_from_root(const QbvhView& bvh, const Ray& ray, Hit* best,
                                                   Counters* counters = nullptr) {
  if (!Wide::nodes(bvh)) return false;
  const TraversalRay<Isa> r(ray, bvh.mesh_positions, bvh.mesh_vertices);
  if (!r.w.valid) return false;
  const BoxRay<typename Wide::VF, typename Wide::Node> br(ray);
  return trace_from<Isa, AnyHit, Counters, Wide>(bvh, r, br, ray.tfar, best, 0, 0, counters);  // from the root
}

template <class Isa, bool AnyHit, class Wide = Wide4<Isa>>
inline bool trace(const QbvhView& bvh, const Ray& ray, Hit* best) {
  return trace_from_root<Isa, AnyHit, Wide>(bvh, ray, best);
}

template <class Isa, class Wide = Wide4<Isa>>
void occluded_batch(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n) {
  // trace_from_root inlined into this loop: 1–2% fewer instructions per any-hit ray (callgrind,
  // the bench's AO rays and segments). Inlining trace everywhere cost closest hit 2–3% more, so
  // intersect_batch calls trace; so do the packets' lone rays (not measured inlined).
  for (std::size_t i = 0; i < n; ++i) out[i] = trace_from_root<Isa, true, Wide>(bvh, rays[i], nullptr) ? 1 : 0;
}

template <class Isa, class Wide = Wide4<Isa>>
void intersect_batch(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    Hit h;
    if (!trace<Isa, false, Wide>(bvh, rays[i], &h)) h = Hit{};
    out[i] = h;
  }
}

/// occluded_batch and intersect_batch with counters (KernelCounts): the same answers, and the work
/// of the loop added to `counts`. Instantiated by kernels_sse41.cpp (4-wide) and kernels_avx2.cpp
/// (8-wide) only, for the untimed diagnostic Qbvh::count_occluded / count_intersect.
template <class Isa, class Wide>
void occluded_batch_counted(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n,
                            KernelCounts& counts) {
  for (std::size_t i = 0; i < n; ++i) out[i] = trace_from_root<Isa, true, Wide>(bvh, rays[i], nullptr, &counts) ? 1 : 0;
}

template <class Isa, class Wide>
void intersect_batch_counted(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n, KernelCounts& counts) {
  for (std::size_t i = 0; i < n; ++i) {
    Hit h;
    if (!trace_from_root<Isa, false, Wide>(bvh, rays[i], &h, &counts)) h = Hit{};
    out[i] = h;
  }
}

}  // namespace quadvis::bvh
