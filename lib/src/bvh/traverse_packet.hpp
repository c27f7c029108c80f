#pragma once
// Any-hit traversal of ray packets: up to sixteen rays that share their origin (bit for bit) and
// their skip rule — one vertex's AO rays, one observer's sight lines — walk the quad-BVH
// together, lane k of a VFloat16 being ray k. Written over two tags: Isa for the 4-wide pieces
// (the node's plane differences, the single-ray triangle test of traverse.hpp) and PIsa for the
// 16-ray lanes (AVX2: two __m256), and over a node width (traverse.hpp's Wide4 or Wide8); kernels_scalar.cpp
// instantiates it with the Scalar reference on the 4-wide nodes, kernels_avx2.cpp with AVX2 on the
// 8-wide ones.
//
// Every answer is the single-ray kernel's: the slab test performs box_test's float operations in
// box_test's order, lane by lane, only with the plane minus the origin computed once per node
// for the packet (the same subtraction the single ray does). In the leaves, the block's
// vertices minus the origin are computed once per block, and a screen on them (kScreenBound)
// settles each ray that is clearly outside an edge of every triangle, or clearly hits one;
// the rest run triangle_test_relative, the single ray's watertight test. So each ray's answer is
// occluded()'s, bit for bit; only the visiting order differs, which does not change an any-hit
// answer.

#include "bvh/traverse.hpp"
#include "simd/vfloat8.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <new>

namespace quadvis::bvh {

/// Rays that may share a packet: the same origin bits and the same skip rule.
template <class RayT>
[[gnu::always_inline]] inline bool shares_origin_and_skip(const RayT& a, const RayT& b) {
  return std::bit_cast<std::uint32_t>(a.origin.x) == std::bit_cast<std::uint32_t>(b.origin.x) &&
         std::bit_cast<std::uint32_t>(a.origin.y) == std::bit_cast<std::uint32_t>(b.origin.y) &&
         std::bit_cast<std::uint32_t>(a.origin.z) == std::bit_cast<std::uint32_t>(b.origin.z) &&
         a.skip_vertex == b.skip_vertex && a.skip_triangle == b.skip_triangle;
}

/// A subtree reached by at most this many rays of a packet is traced ray by ray (trace_from):
/// deep in the tree a packet's rays part, and sixteen lanes for one or two rays cost more than
/// the single-ray loop. Callgrind on armadillo's AO rays (8-ray packets, with the octant order
/// below): 1 → 2 saves 2% of the instructions, 3 another 1% (not visible in timings); added to
/// the octant order at 1, it took the packets from 1.17x to about 1.35x the single-ray speed.
/// With 16-ray packets, on the dining room's: 1 costs 2.6% more than 2, 3 and 4 are within 0.4%.
inline constexpr int kAloneRays = 2;

/// The packets' leaf screen. The rays share their origin o, so with the block's vertices
/// relative to it (A = a - o, B = b - o, C = c - o: the watertight test's own first roundings)
/// the edge normals C x B, A x C, B x A are the packet's, and a ray's three edge values are dot
/// products with its direction d: U = det(C, B, d), V = det(A, C, d), W = det(B, A, d) — exactly
/// |d[kz]| times the watertight test's sheared 2-D edge functions (its shear subtracts multiples
/// of d, which leaves the determinants alone, and its kx/ky swap for d[kz] < 0 keeps the factor
/// positive). The line o + t d meets the triangle's plane at t = T / (U + V + W), T = det(A, C, B).
/// - A ray with one edge value clearly positive and another clearly negative misses the
///   triangle, and the watertight test (triangle_test_relative) finds so too.
/// - A ray with all three clearly of one sign and T clearly of that sign hits it at t > 0; with
///   tnear <= 0 and tfar infinite (AO rays) the watertight test counts that hit too.
/// "Clearly": beyond kScreenBound * |B|max |C|max |d|max for U (V, W alike; |d|max the
/// packet's largest component), beyond kScreenVolumeBound * |A|max |B|max |C|max for T. The
/// watertight test's float sign of an edge function is its exact sign on the rounded sheared
/// coordinates (two products, rounding is monotonic; an exact 0 goes to the double fallback),
/// and those coordinates (its shear constants, |shear| <= 1, and their products) move the edge
/// functions by less than 32 unit roundoffs of that scale, its T (in double from them) by less
/// than 144; the float error of our products is below 30 for both. The bounds are 256 and 512 (a
/// search for the worst case found below 18). A ray neither clearly out nor clearly in takes the
/// watertight test itself, so every answer is still occluded()'s, bit for bit. A ray much shorter
/// than the packet's longest only gets a wider band: to be decided its edge values must exceed
/// a bound set by the longest, which needs |d|max above about 2^-19 of the packet's. The error
/// bounds hold while nothing underflows or overflows: a vertex whose largest coordinate relative
/// to o lies outside [kScreenVertexMin, kScreenVertexMax] (the origin's own vertex gives 0)
/// sends its block to the watertight test, and so does a packet whose |d|max lies outside
/// [kScreenDirMin, kScreenDirMax] (below, the watertight test's 1/d[kz] times a coordinate can
/// overflow).
inline constexpr float kScreenBound = 256.0f * kUnitRoundoff;
inline constexpr float kScreenVolumeBound = 512.0f * kUnitRoundoff;
inline constexpr float kScreenVertexMin = 0x1p-32f, kScreenVertexMax = 0x1p32f;
inline constexpr float kScreenDirMin = 0x1p-20f, kScreenDirMax = 0x1p20f;

/// Traces rays[lane_ray[k]] for k < m (1 <= m <= 16; all sharing origin and skip rule) and
/// writes their 0/1 answers to out[lane_ray[k]]. Wide: the nodes walked (traverse.hpp), their
/// children tested one at a time against the packet's lanes.
template <class Isa, class PIsa, class Wide = Wide4<Isa>>
inline void occluded_packet(const QbvhView& bvh, const Ray* rays, const std::uint32_t* lane_ray, unsigned m,
                            std::uint8_t* out) {
  using VF = simd::VFloat4<Isa>;
  using PF = simd::VFloat16<PIsa>;
  using TR = TraversalRay<Isa>;
  using Node = typename Wide::Node;
  constexpr unsigned W = PF::width;
  constexpr int kChildren = Wide::width;
  static_assert(W <= 16, "ray masks are the low W bits of an unsigned");

  // Per ray: the slab test's 1/dir, tnear and tfar as packet lanes, and the direction for the
  // leaves' screen. The single-ray constants (watertight setup, skip rule) are made only for a
  // ray that needs the watertight test or goes on alone (prepare). Idle lanes (k >= m) get
  // harmless finite values and are never in a mask.
  alignas(TR) unsigned char storage[W * sizeof(TR)];
  TR* tr = reinterpret_cast<TR*>(storage);
  alignas(32) float ix[W], iy[W], iz[W], fx[W], fy[W], fz[W], tn[W], tf[W];
  unsigned active = 0, prepared = 0, hit_screened = 0;
  float dir_max = 0.0f;  // the packet's largest direction component (the screen's bound)
  for (unsigned k = 0; k < m; ++k) {
    const Ray& ray = rays[lane_ray[k]];
    out[lane_ray[k]] = 0;
    ix[k] = 1.0f / ray.dir.x;  // BoxRay's reciprocals, the same division
    iy[k] = 1.0f / ray.dir.y;
    iz[k] = 1.0f / ray.dir.z;
    fx[k] = ix[k] * kRobustFarScale;  // box_test's far-plane reciprocals and scaled tfar
    fy[k] = iy[k] * kRobustFarScale;
    fz[k] = iz[k] * kRobustFarScale;
    tn[k] = ray.tnear;
    tf[k] = ray.tfar * kRobustFarScale;
    if (!geometry::traceable(ray)) continue;  // an invalid ray answers 0, as trace() does
    active |= 1u << k;
    dir_max = std::max(dir_max, std::max(std::fabs(ray.dir.x), std::max(std::fabs(ray.dir.y), std::fabs(ray.dir.z))));
    if (ray.tnear <= 0.0f && ray.tfar == std::numeric_limits<float>::infinity()) hit_screened |= 1u << k;
  }
  for (unsigned k = m; k < W; ++k) ix[k] = iy[k] = iz[k] = fx[k] = fy[k] = fz[k] = tn[k] = tf[k] = 1.0f;
  const Node* const nodes = Wide::nodes(bvh);
  if (!active || !nodes) return;
  const auto prepare = [&](int k) -> const TR& {
    if (!((prepared >> k) & 1u)) {
      new (&tr[k]) TR(rays[lane_ray[k]], bvh.mesh_positions, bvh.mesh_vertices);
      prepared |= 1u << k;
    }
    return tr[k];
  };
  // The skip rule is the packet's; its lanes are worked out on the first ray's constants.
  const TR& skip_rule = prepare(std::countr_zero(active));
  const bool screened = dir_max >= kScreenDirMin && dir_max <= kScreenDirMax;

  const Vec3f o = rays[lane_ray[0]].origin;
  const VF o_x = VF::broadcast(o.x), o_y = VF::broadcast(o.y), o_z = VF::broadcast(o.z);
  const PF inv_x = PF::load(ix), inv_y = PF::load(iy), inv_z = PF::load(iz);
  const PF far_inv_x = PF::load(fx), far_inv_y = PF::load(fy), far_inv_z = PF::load(fz);
  const PF tnear = PF::load(tn), tfar_scaled = PF::load(tf);

  struct Entry {
    std::uint32_t ref;     // inner node index, or kLeafBit | first block
    std::uint32_t blocks;  // the leaf's block count
    unsigned mask;         // the rays whose slab test hit it
  };
  Entry stack[Wide::stack_size];
  int top = 0;
  unsigned done = 0;  // rays found occluded: they leave the packet
  std::uint32_t cur = 0, cur_blocks = 0;
  unsigned cur_mask = active;
  for (;;) {
    if (!(cur & kLeafBit)) {
      const Node& node = nodes[cur];
      // The planes minus the origin, four children at a time; box_test's (plane - o) per ray.
      alignas(16) float rel[6][kChildren];
      for (int h = 0; h < kChildren; h += 4) {
        (VF::load(node.lo_x + h) - o_x).store(rel[0] + h);
        (VF::load(node.hi_x + h) - o_x).store(rel[1] + h);
        (VF::load(node.lo_y + h) - o_y).store(rel[2] + h);
        (VF::load(node.hi_y + h) - o_y).store(rel[3] + h);
        (VF::load(node.lo_z + h) - o_z).store(rel[4] + h);
        (VF::load(node.hi_z + h) - o_z).store(rel[5] + h);
      }
      unsigned leaves = 0, inner = 0, ahead = 0, hit[kChildren] = {};
      for (int c = 0; c < kChildren; ++c) {
        if (node.child[c] == kEmptySlot) continue;  // its empty box is never hit anyway
        // box_test lane by lane: the near plane is hi where 1/dir is negative (its sign bit,
        // -0's -inf included), lo otherwise; then (plane - o) * (1/dir), and the same
        // min/max operand order, so a NaN axis constrains nothing here either.
        const PF lx = PF::broadcast(rel[0][c]), hx = PF::broadcast(rel[1][c]);
        const PF ly = PF::broadcast(rel[2][c]), hy = PF::broadcast(rel[3][c]);
        const PF lz = PF::broadcast(rel[4][c]), hz = PF::broadcast(rel[5][c]);
        const PF near_x = select_by_sign(lx, hx, inv_x) * inv_x;
        const PF near_y = select_by_sign(ly, hy, inv_y) * inv_y;
        const PF near_z = select_by_sign(lz, hz, inv_z) * inv_z;
        const PF far_x = select_by_sign(hx, lx, inv_x) * far_inv_x;
        const PF far_y = select_by_sign(hy, ly, inv_y) * far_inv_y;
        const PF far_z = select_by_sign(hz, lz, inv_z) * far_inv_z;
        const PF entry = vmax(near_x, vmax(near_y, vmax(near_z, tnear)));
        const PF exit = vmin(far_x, vmin(far_y, vmin(far_z, tfar_scaled)));
        hit[c] = cmp_le(entry, exit) & cur_mask;
        if (!hit[c]) continue;
        if (node.child[c] & kLeafBit) {
          leaves |= 1u << c;
        } else {
          inner |= 1u << c;
          if ((cmp_gt(entry, tnear) & hit[c]) == hit[c]) ahead |= 1u << c;
        }
      }
      // Inner children holding the packet's start (a child is "ahead" when all its rays enter
      // it after their tnear) at the bottom, the other inner children above them, all leaves on
      // top in lane order: leaves first, then what lies ahead, as in the single-ray any-hit
      // loop (which defers the leaves holding the start too: that cost the dining room's
      // packets 3%). The order changes no answer, only the work.
      for (unsigned m = inner & ~ahead; m; m &= m - 1) {
        const int c = std::countr_zero(m);
        prefetch_node(nodes + node.child[c]);
        stack[top++] = {node.child[c], 0, hit[c]};
      }
      for (inner &= ahead; inner; inner &= inner - 1) {
        const int c = std::countr_zero(inner);
        prefetch_node(nodes + node.child[c]);
        stack[top++] = {node.child[c], 0, hit[c]};
      }
      for (; leaves; leaves &= ~(1u << (31 - std::countl_zero(leaves)))) {
        const int c = 31 - std::countl_zero(leaves);
        stack[top++] = {node.child[c], node.blocks[c], hit[c]};
      }
    } else {
      const Tri4* block = bvh.blocks + (cur & ~kLeafBit);
      for (unsigned b = 0; b < cur_blocks && cur_mask; ++b) {
        const Tri4& tri = block[b];
        // The lanes to test: not skipped by the packet's skip rule, and not padding (a padding
        // lane repeats lane 0's triangle).
        const unsigned skipped = skip_rule.has_skip ? skipped_lanes(skip_rule, tri) : 0u;
        unsigned lanes = 0xFu & ~skipped;
        for (int i = 1; i < 4; ++i)
          if (tri.id[i] == tri.id[0]) lanes &= ~(1u << i);
        if (!lanes) continue;
        // The block's vertices minus the origin: triangle_test's A = a - o, B = b - o, C = c - o.
        const VF Ax = VF::load(tri.a[0]) - o_x, Ay = VF::load(tri.a[1]) - o_y, Az = VF::load(tri.a[2]) - o_z;
        const VF Bx = VF::load(tri.b[0]) - o_x, By = VF::load(tri.b[1]) - o_y, Bz = VF::load(tri.b[2]) - o_z;
        const VF Cx = VF::load(tri.c[0]) - o_x, Cy = VF::load(tri.c[1]) - o_y, Cz = VF::load(tri.c[2]) - o_z;
        // The screen (kScreenBound): per lane the edge normals and their bounds, the signed
        // volume T = A . (C x B) and its bound, and which sign of T makes t positive.
        const VF zero = VF::broadcast(0.0f);
        const auto norm = [zero](VF x, VF y, VF z) {
          return vmax(vmax(x, zero - x), vmax(vmax(y, zero - y), vmax(z, zero - z)));
        };
        const VF MA = norm(Ax, Ay, Az), MB = norm(Bx, By, Bz), MC = norm(Cx, Cy, Cz);
        const bool screen = screened && !(lanes & ~(cmp_ge(vmin(MA, vmin(MB, MC)), VF::broadcast(kScreenVertexMin)) &
                                                     cmp_le(vmax(MA, vmax(MB, MC)), VF::broadcast(kScreenVertexMax))));
        const VF NUx = Cy * Bz - Cz * By, NUy = Cz * Bx - Cx * Bz, NUz = Cx * By - Cy * Bx;
        const VF NVx = Ay * Cz - Az * Cy, NVy = Az * Cx - Ax * Cz, NVz = Ax * Cy - Ay * Cx;
        const VF NWx = By * Az - Bz * Ay, NWy = Bz * Ax - Bx * Az, NWz = Bx * Ay - By * Ax;
        const VF edge_scale = VF::broadcast(kScreenBound * dir_max);
        const VF bU = MB * MC * edge_scale, bV = MC * MA * edge_scale, bW = MA * MB * edge_scale;
        const VF T = Ax * NUx + Ay * NUy + Az * NUz;
        const VF bT = MA * MB * MC * VF::broadcast(kScreenVolumeBound);
        const unsigned t_pos_if_pos = cmp_lt(bT, T) & lanes, t_pos_if_neg = cmp_lt(T, zero - bT) & lanes;
        alignas(16) float rel[3][3][4];  // for the watertight test, laid out as Tri4's a, b, c
        Ax.store(rel[0][0]), Ay.store(rel[0][1]), Az.store(rel[0][2]);
        Bx.store(rel[1][0]), By.store(rel[1][1]), Bz.store(rel[1][2]);
        Cx.store(rel[2][0]), Cy.store(rel[2][1]), Cz.store(rel[2][2]);
        const char* base = reinterpret_cast<const char*>(rel);
        const auto row = [base](std::size_t offset) { return VF::load(reinterpret_cast<const float*>(base + offset)); };
        for (unsigned rays_left = cur_mask; rays_left; rays_left &= rays_left - 1) {
          const int k = std::countr_zero(rays_left);
          if (screen) {
            const Vec3f d = rays[lane_ray[k]].dir;
            const VF dx = VF::broadcast(d.x), dy = VF::broadcast(d.y), dz = VF::broadcast(d.z);
            const VF U = NUx * dx + NUy * dy + NUz * dz;
            const VF V = NVx * dx + NVy * dy + NVz * dz;
            const VF Wd = NWx * dx + NWy * dy + NWz * dz;
            // Each edge value lies in [value - bound, value + bound].
            const VF Ulo = U - bU, Vlo = V - bV, Wlo = Wd - bW, Uhi = U + bU, Vhi = V + bV, Whi = Wd + bW;
            const unsigned all_pos = cmp_gt(vmin(Ulo, vmin(Vlo, Wlo)), zero);
            const unsigned all_neg = cmp_lt(vmax(Uhi, vmax(Vhi, Whi)), zero);
            if ((((all_pos & t_pos_if_pos) | (all_neg & t_pos_if_neg)) != 0) && ((hit_screened >> k) & 1u)) {
              done |= 1u << k;  // inside every edge, t > 0 >= tnear, tfar infinite: a hit
              cur_mask &= ~(1u << k);
              out[lane_ray[k]] = 1;
              continue;
            }
            const unsigned some_pos = cmp_gt(vmax(Ulo, vmax(Vlo, Wlo)), zero);
            const unsigned some_neg = cmp_lt(vmin(Uhi, vmin(Vhi, Whi)), zero);
            if (!(lanes & ~(some_pos & some_neg))) continue;  // outside some edge of every triangle
          }
          const TR& r = prepare(k);
          float unused[4];
          if (triangle_test_relative<Isa, true>(r, row(r.off_kx), row(r.off_ky), row(r.off_kz), row(r.off_kx + 48),
                                                row(r.off_ky + 48), row(r.off_kz + 48), row(r.off_kx + 96),
                                                row(r.off_ky + 96), row(r.off_kz + 96), [skipped] { return skipped; },
                                                r.w.tfar, unused, unused, unused)) {
            done |= 1u << k;
            cur_mask &= ~(1u << k);
            out[lane_ray[k]] = 1;
          }
        }
      }
      if (done == active) return;
    }
    // Pop the next entry that still has a ray not found occluded. A ray alone in its subtree
    // finishes it with the single-ray loop: a packet of one would pay sixteen lanes for one.
    for (;;) {
      if (top == 0) return;
      const Entry e = stack[--top];
      cur_mask = e.mask & ~done;
      if (!cur_mask) continue;
      if (std::popcount(cur_mask) <= kAloneRays) {
        for (unsigned lanes = cur_mask; lanes; lanes &= lanes - 1) {
          const int k = std::countr_zero(lanes);
          const BoxRay<typename Wide::VF, Node> br(rays[lane_ray[k]]);
          const TR& r = prepare(k);
          if (trace_from<Isa, true, NoCounters, Wide>(bvh, r, br, r.w.tfar, nullptr, e.ref, e.blocks)) {
            done |= 1u << k;
            out[lane_ray[k]] = 1;
          }
        }
        if (done == active) return;
        continue;
      }
      cur = e.ref;
      cur_blocks = e.blocks;
      break;
    }
  }
}

/// Tracer::occluded_from_origin: runs of consecutive rays sharing origin and skip rule, taken
/// in chunks of at most 64, each chunk's rays ordered by direction octant (a stable counting
/// sort on the three sign bits) and cut into packets of sixteen, the last partial: rays of one
/// octant take the same side of every box, so they stay together longer down the tree (timed on
/// armadillo's AO rays, whose consecutive samples spread around the normal, with packets of
/// eight: in sample order they ran at 1.0x the single-ray speed, in octant order 1.17x; packets
/// cut at octant borders instead of mixing two octants: 6% more instructions). Sixteen rays a
/// packet rather than eight: 1.04-1.16x the speed on ten meshes (scanned and interior; one
/// core, best of five interleaved runs), the upper nodes' tests shared by twice the rays. A
/// packet of one ray goes through the single-ray kernel.
template <class Isa, class PIsa, class Wide = Wide4<Isa>>
void occluded_from_origin_batch(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n) {
  constexpr std::size_t W = simd::VFloat16<PIsa>::width;
  constexpr std::size_t kChunk = 64;
  std::uint32_t order[kChunk];
  std::uint8_t octant[kChunk];
  for (std::size_t i = 0; i < n;) {
    std::size_t end = i + 1;
    while (end < n && end - i < kChunk && shares_origin_and_skip(rays[end], rays[i])) ++end;
    const std::size_t len = end - i;
    if (len == 1) {
      out[i] = trace<Isa, true, Wide>(bvh, rays[i], nullptr) ? 1 : 0;
      i = end;
      continue;
    }
    unsigned start[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (std::size_t k = 0; k < len; ++k) {
      const Vec3f d = rays[i + k].dir;
      octant[k] = std::uint8_t((std::bit_cast<std::uint32_t>(d.x) >> 31) | ((std::bit_cast<std::uint32_t>(d.y) >> 31) << 1) |
                               ((std::bit_cast<std::uint32_t>(d.z) >> 31) << 2));
      ++start[octant[k] + 1];
    }
    for (int o = 1; o < 9; ++o) start[o] += start[o - 1];
    for (std::size_t k = 0; k < len; ++k) order[start[octant[k]]++] = std::uint32_t(k);
    for (std::size_t p = 0; p < len; p += W) {
      const std::size_t m = len - p < W ? len - p : W;
      if (m == 1) {
        out[i + order[p]] = trace<Isa, true, Wide>(bvh, rays[i + order[p]], nullptr) ? 1 : 0;
        continue;
      }
      occluded_packet<Isa, PIsa, Wide>(bvh, rays + i, order + p, unsigned(m), out + i);
    }
    i = end;
  }
}

}  // namespace quadvis::bvh
