#pragma once
// The quad-BVH traversal loops, written once over an ISA tag (simd/vfloat4.hpp) and
// instantiated by kernels_<isa>.cpp. Three parts, as in Embree: the 4-wide slab test of a
// node's children (box_test), the 4-wide watertight test of a leaf block (triangle_test),
// and the loop (trace) with an explicit stack; any-hit vs closest-hit is a compile-time flag.

#include "bvh/wide_node.hpp"
#include "geometry/triangle_watertight.hpp"
#include "simd/vfloat4.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

namespace quadvis::bvh {

// Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013: with correctly rounded reciprocals,
// scaling the exit distance by 1 + 2·gamma(3) (gamma(n) = n·u/(1 - n·u), u = 2^-24) makes
// the slab test conservative: a box the exact ray touches is never culled by rounding.
inline constexpr float kUnitRoundoff = 0x1p-24f;
inline constexpr float kRobustFarScale = 1.0f + 2.0f * (3.0f * kUnitRoundoff / (1.0f - 3.0f * kUnitRoundoff));

template <class Isa>
struct TraversalRay {
  using VF = simd::VFloat4<Isa>;
  VF ox, oy, oz;   // origin, broadcast
  VF ix, iy, iz;   // 1/dir, exactly (±inf for a zero component; see box_test)
  bool neg_x, neg_y, neg_z;
  geometry::WatertightRay w;
  VF wo_x, wo_y, wo_z;  // origin in the permuted axes of the watertight test
  VF sx, sy, sz;        // its shear constants
  VF tnear;
  bool has_skip;           // the ray has a skip rule (ray.hpp)
  bool skip_by_position;   // ... that names a vertex, at skip_position
  Vec3f skip_position;
  std::uint32_t skip_triangle;

  TraversalRay(const Ray& r, const Vec3f* positions, std::size_t vertices) : w(geometry::prepare_watertight(r)) {
    wo_x = VF::broadcast(w.origin[w.kx]);
    wo_y = VF::broadcast(w.origin[w.ky]);
    wo_z = VF::broadcast(w.origin[w.kz]);
    sx = VF::broadcast(w.sx);
    sy = VF::broadcast(w.sy);
    sz = VF::broadcast(w.sz);
    tnear = VF::broadcast(r.tnear);
    skip_by_position = r.skip_vertex < vertices;
    skip_position = skip_by_position ? positions[r.skip_vertex] : Vec3f{};
    skip_triangle = r.skip_triangle;
    has_skip = skip_by_position || skip_triangle != kInvalid;
    ox = VF::broadcast(r.origin.x);
    oy = VF::broadcast(r.origin.y);
    oz = VF::broadcast(r.origin.z);
    const float inv_x = 1.0f / r.dir.x, inv_y = 1.0f / r.dir.y, inv_z = 1.0f / r.dir.z;
    ix = VF::broadcast(inv_x);
    iy = VF::broadcast(inv_y);
    iz = VF::broadcast(inv_z);
    neg_x = std::signbit(inv_x);
    neg_y = std::signbit(inv_y);
    neg_z = std::signbit(inv_z);
  }
};

/// Bit i set when child i's box overlaps the ray on [tnear, tfar]; entry[i] its entry distance.
/// The exit distance, including the ray's own tfar, is scaled by kRobustFarScale: the box of
/// a triangle hit exactly at tfar (an inclusive bound, or the best hit so far) is never culled,
/// so every triangle tied at the closest distance is tested and the lowest id wins.
/// Near and far planes are picked by the direction's sign, so an empty slot (lo = +inf,
/// hi = -inf) gives entry +inf > exit -inf and is never hit. A zero direction component gives
/// ±inf distances, or NaN when the origin lies exactly on that slab's plane; SSE min/max return
/// their second operand when either is NaN, so the per-axis distances go first and the ray's
/// own (finite) tnear/tfar last: a NaN axis then constrains nothing, which is conservative.
template <class Isa>
inline unsigned box_test(const TraversalRay<Isa>& r, const WideNode4& n, float tnear, float tfar,
                         simd::VFloat4<Isa>& entry) {
  using VF = simd::VFloat4<Isa>;
  const VF near_x = (VF::load(r.neg_x ? n.hi_x : n.lo_x) - r.ox) * r.ix;
  const VF near_y = (VF::load(r.neg_y ? n.hi_y : n.lo_y) - r.oy) * r.iy;
  const VF near_z = (VF::load(r.neg_z ? n.hi_z : n.lo_z) - r.oz) * r.iz;
  const VF far_x = (VF::load(r.neg_x ? n.lo_x : n.hi_x) - r.ox) * r.ix;
  const VF far_y = (VF::load(r.neg_y ? n.lo_y : n.hi_y) - r.oy) * r.iy;
  const VF far_z = (VF::load(r.neg_z ? n.lo_z : n.hi_z) - r.oz) * r.iz;
  const VF scale = VF::broadcast(kRobustFarScale);
  entry = vmax(near_x, vmax(near_y, vmax(near_z, VF::broadcast(tnear))));
  const VF exit = vmin(far_x, vmin(far_y, vmin(far_z, VF::broadcast(tfar)))) * scale;
  return cmp_le(entry, exit);
}

/// Lanes of `tri` among `lanes` whose triangle the ray's skip rule (ray.hpp) excludes: its
/// source triangle, and triangles with a corner at its source vertex's position (compared on
/// the block's own copies of the vertices, which are the mesh's floats). Checked only for
/// lanes that hit.
template <class Isa>
inline unsigned skipped_lanes(const TraversalRay<Isa>& r, const Tri4& tri, unsigned lanes) {
  unsigned out = 0;
  for (; lanes; lanes &= lanes - 1) {
    const int i = std::countr_zero(lanes);
    const auto corner = [&](const float (&v)[3][4]) { return Vec3f{v[0][i], v[1][i], v[2][i]}; };
    if (tri.id[i] == r.skip_triangle ||
        (r.skip_by_position && has_corner_at(corner(tri.a), corner(tri.b), corner(tri.c), r.skip_position)))
      out |= 1u << i;
  }
  return out;
}

/// The watertight test (geometry/triangle_watertight.hpp) on the four lanes of a block, with the
/// same operations in the same order: the sign test in float on all four lanes at once, then t
/// and the barycentrics in double for the lanes inside (rarely more than one). Returns the mask
/// of lanes hit with t in [tnear, tfar] and not excluded by the ray's skip rule; t, u, v per
/// lane. Lanes with an edge function exactly zero go through the double fallback — after the
/// skip rule, because a ray leaving a vertex meets every triangle around it with two edge
/// functions exactly zero.
template <class Isa>
[[gnu::always_inline]] inline unsigned triangle_test(const TraversalRay<Isa>& r, const Tri4& tri, float tfar, float* t_out,
                              float* u_out, float* v_out) {
  using VF = simd::VFloat4<Isa>;
  const geometry::WatertightRay& w = r.w;
  const VF o_x = r.wo_x, o_y = r.wo_y, o_z = r.wo_z, sx = r.sx, sy = r.sy;
  const VF Akz = VF::load(tri.a[w.kz]) - o_z, Bkz = VF::load(tri.b[w.kz]) - o_z,
           Ckz = VF::load(tri.c[w.kz]) - o_z;
  const VF Ax = (VF::load(tri.a[w.kx]) - o_x) - sx * Akz, Ay = (VF::load(tri.a[w.ky]) - o_y) - sy * Akz;
  const VF Bx = (VF::load(tri.b[w.kx]) - o_x) - sx * Bkz, By = (VF::load(tri.b[w.ky]) - o_y) - sy * Bkz;
  const VF Cx = (VF::load(tri.c[w.kx]) - o_x) - sx * Ckz, Cy = (VF::load(tri.c[w.ky]) - o_y) - sy * Ckz;
  const VF U = Cx * By - Cy * Bx;
  const VF V = Ax * Cy - Ay * Cx;
  const VF W = Bx * Ay - By * Ax;
  const VF zero = VF::broadcast(0.0f);
  const unsigned nonneg = cmp_ge(U, zero) & cmp_ge(V, zero) & cmp_ge(W, zero);
  const unsigned nonpos = cmp_le(U, zero) & cmp_le(V, zero) & cmp_le(W, zero);
  unsigned zero_edge = (cmp_eq(U, zero) | cmp_eq(V, zero) | cmp_eq(W, zero)) & 0xFu;
  unsigned inside = (nonneg | nonpos) & ~zero_edge & 0xFu;
  if (r.has_skip) {
    if (inside) inside &= ~skipped_lanes(r, tri, inside);
    if (zero_edge) zero_edge &= ~skipped_lanes(r, tri, zero_edge);
  }
  unsigned candidates = inside | zero_edge;
  if (!candidates) return 0;
  const VF sz = r.sz;
  const VF Az = sz * Akz, Bz = sz * Bkz, Cz = sz * Ckz;
  unsigned hits = 0;
  for (; candidates; candidates &= candidates - 1) {
    const int i = std::countr_zero(candidates);
    const float ax = Ax[i], ay = Ay[i], bx = Bx[i], by = By[i], cx = Cx[i], cy = Cy[i];
    const float az = Az[i], bz = Bz[i], cz = Cz[i];
    geometry::TriangleHit h;
    const bool hit = (inside >> i) & 1u
                         ? geometry::watertight_hit_double(ax, ay, bx, by, cx, cy, az, bz, cz, w.tnear, tfar, h)
                         : geometry::watertight_double_fallback(ax, ay, bx, by, cx, cy, az, bz, cz, w.tnear, tfar, h);
    if (hit) {
      t_out[i] = h.t;
      u_out[i] = h.u;
      v_out[i] = h.v;
      hits |= 1u << i;
    }
  }
  return hits;
}

/// Any hit (AnyHit = true: returns at the first hit) or closest hit (children visited near to
/// far, pruned by the best t so far; ties between triangles broken by the lower id so the
/// answer does not depend on traversal order).
template <class Isa, bool AnyHit>
inline bool trace(const QbvhView& bvh, const Ray& ray, Hit* best) {
  if (!bvh.nodes) return false;
  const TraversalRay<Isa> r(ray, bvh.mesh_positions, bvh.mesh_vertices);
  if (!r.w.valid) return false;
  float tfar = ray.tfar;
  bool found = false;

  struct Entry {
    std::uint32_t ref;
    float dist;
  };
  Entry stack[kWideStackSize];
  int top = 0;
  stack[top++] = {0, ray.tnear};
  alignas(16) float t[4], u[4], v[4];
  alignas(16) float entry_dist[4];

  while (top > 0) {
    const Entry e = stack[--top];
    if (!AnyHit && e.dist > tfar * kRobustFarScale) continue;
    const WideNode4& node = bvh.nodes[e.ref];
    simd::VFloat4<Isa> entry;
    unsigned mask = box_test(r, node, ray.tnear, tfar, entry);
    if (!mask) continue;
    entry.store(entry_dist);
    // Leaves are tested at once; inner children go straight onto the stack.
    const int first = top;
    for (unsigned m = mask; m; m &= m - 1) {
      const int i = std::countr_zero(m);
      const std::uint32_t child = node.child[i];
      if (!(child & kLeafBit)) {
        stack[top++] = {child, entry_dist[i]};
        continue;
      }
      const Tri4* block = bvh.blocks + (child & ~kLeafBit);
      for (unsigned b = 0; b < node.blocks[i]; ++b, ++block) {
        unsigned hits = triangle_test(r, *block, tfar, t, u, v);
        if (AnyHit && hits) return true;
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
    }
    // Closest hit: insertion sort of the pushed children by entry distance, descending, so the
    // nearest is popped first and prunes the rest. (Any hit: sorting made AO rays visit more
    // nodes — callgrind on armadillo — as the boxes around a ray's origin all tie at entry 0.)
    for (int a = first + 1; !AnyHit && a < top; ++a) {
      const Entry x = stack[a];
      int b = a;
      for (; b > first && stack[b - 1].dist < x.dist; --b) stack[b] = stack[b - 1];
      stack[b] = x;
    }
  }
  return found;
}

template <class Isa>
void occluded_batch(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) out[i] = trace<Isa, true>(bvh, rays[i], nullptr) ? 1 : 0;
}

template <class Isa>
void intersect_batch(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    Hit h;
    if (!trace<Isa, false>(bvh, rays[i], &h)) h = Hit{};
    out[i] = h;
  }
}

}  // namespace quadvis::bvh
