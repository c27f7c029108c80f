#pragma once
// Watertight ray/triangle intersection: Woop, Benthin & Wald, "Watertight Ray/Triangle
// Intersection", JCGT 2(1), 2013. The ray is sheared so that it runs along +z; each vertex
// is transformed once, the same way for every triangle sharing it, and the 2-D edge
// functions of a shared edge are then exact negations of each other in floating point —
// so a ray through an edge or vertex hits at least one of the triangles around it.
// Edge functions that come out exactly zero are recomputed in double (the paper's fallback).
// Requires -ffp-contract=off (a fused multiply-add would break the antisymmetry).

#include <quadvis/ray.hpp>
#include <quadvis/vec3.hpp>

#include <emmintrin.h>

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <utility>

namespace quadvis::geometry {

/// The per-ray constants of the watertight test.
struct WatertightRay {
  int kx = 0, ky = 1, kz = 2;    ///< permuted axes: kz is the dominant direction axis
  float sx = 0, sy = 0, sz = 0;  ///< shear constants
  Vec3f origin;
  float tnear = 0, tfar = 0;
  bool valid = false;            ///< false for a zero, NaN or infinite direction, or NaN origin
};

// The functions the kernels call are always inlined: kernels_avx2.cpp is compiled with -mavx2,
// and an out-of-line copy it emitted could be the one the linker keeps for every path
// (tests/bvh/avx2_symbols.sh checks the object).
/// Whether the watertight test traces `ray` (WatertightRay::valid): a finite nonzero direction,
/// a finite origin, tnear and tfar not NaN and tnear <= tfar.
[[gnu::always_inline]] inline bool traceable(const Ray& ray) {
  // Lanes 0-2 of (origin, tnear) and (dir, tfar): |x| < inf is false for inf and NaN alike.
  static_assert(offsetof(Ray, origin) == 0 && offsetof(Ray, tnear) == 12 && offsetof(Ray, dir) == 16 &&
                offsetof(Ray, tfar) == 28);
  const __m128 o = _mm_loadu_ps(&ray.origin.x), d = _mm_loadu_ps(&ray.dir.x);
  const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)), inf = _mm_set1_ps(INFINITY);
  const int finite = _mm_movemask_ps(_mm_and_ps(_mm_cmplt_ps(_mm_and_ps(o, abs_mask), inf),
                                                _mm_cmplt_ps(_mm_and_ps(d, abs_mask), inf)));
  const int nonzero = _mm_movemask_ps(_mm_cmpneq_ps(d, _mm_setzero_ps()));
  // tnear <= tfar is false when either is NaN.
  return (finite & 7) == 7 && (nonzero & 7) != 0 && ray.tnear <= ray.tfar;
}

/// The ray's constants for the watertight test.
[[gnu::always_inline]] inline WatertightRay prepare_watertight(const Ray& ray) {
  WatertightRay w;
  const float d[3] = {ray.dir.x, ray.dir.y, ray.dir.z};
  const float ax = std::fabs(d[0]), ay = std::fabs(d[1]), az = std::fabs(d[2]);
  w.kz = (ax > ay) ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
  w.kx = (w.kz + 1) % 3;
  w.ky = (w.kx + 1) % 3;
  // Keep the winding of the sheared triangle independent of the direction's sign.
  if (d[w.kz] < 0.0f) std::swap(w.kx, w.ky);
  const float dz = d[w.kz];
  w.valid = traceable(ray);  // with a finite direction, dz (its largest component) is 0 only if all are
  // d[kx] / dz, d[ky] / dz, 1 / dz in one division (each lane rounded as the scalar one).
  alignas(16) float s[4];
  _mm_store_ps(s, _mm_div_ps(_mm_setr_ps(d[w.kx], d[w.ky], 1.0f, 1.0f), _mm_set1_ps(dz)));
  w.sx = s[0];
  w.sy = s[1];
  w.sz = s[2];
  w.origin = ray.origin;
  w.tnear = ray.tnear;
  w.tfar = ray.tfar;
  return w;
}

/// Result of one ray/triangle test: t along the ray, and barycentrics (u → B, v → C).
struct TriangleHit {
  float t, u, v;
};

/// Edge functions recomputed in double from the same float inputs: exact sign (the products
/// of two floats are exact in double, their difference correctly rounded).
[[gnu::always_inline]] inline double edge_function_double(float px, float py, float qx, float qy) {
  return double(qx) * double(py) - double(qy) * double(px);
}

/// t and the barycentrics of a hit from its edge functions in double (det = U + V + W). The
/// window is checked on the t that is reported (rounded to float), so a hit at exactly the best
/// t so far is still accepted and ties are decided by id.
[[gnu::always_inline]] inline bool hit_from_edges_double(double U, double V, double W, float Az, float Bz, float Cz,
                                  float tnear, float tfar, TriangleHit& hit) {
  const double det = U + V + W;
  if (det == 0.0) return false;
  const double T = U * Az + V * Bz + W * Cz;
  const float t = float(T / det);
  if (!(t >= tnear && t <= tfar)) return false;
  hit = {t, float(V / det), float(W / det)};
  return true;
}

/// t and the barycentrics of a hit, in double from the sheared float coordinates, once the
/// sign test has said the ray passes inside. In float, the edge functions of a sliver (two
/// long edges and a short one) far from the origin lose most of their digits to
/// cancellation, and t = T/det with them: 1e-3 relative error was seen on an interior scene's
/// wall strips. In double the edge functions are correct to the last bit of the sheared
/// coordinates, so t is as accurate as the vertices' own rounding allows.
inline bool watertight_hit_double(float Ax, float Ay, float Bx, float By, float Cx, float Cy,
                                  float Az, float Bz, float Cz, float tnear, float tfar,
                                  TriangleHit& hit) {
  return hit_from_edges_double(edge_function_double(Bx, By, Cx, Cy), edge_function_double(Cx, Cy, Ax, Ay),
                               edge_function_double(Ax, Ay, Bx, By), Az, Bz, Cz, tnear, tfar, hit);
}

/// The fallback of the watertight test for a triangle with an edge function that is exactly
/// zero in float: the sign test itself redone in double (exact signs), then as above.
/// Shared by the scalar test and by the lanes of the 4-wide test.
inline bool watertight_double_fallback(float Ax, float Ay, float Bx, float By, float Cx, float Cy,
                                       float Az, float Bz, float Cz, float tnear, float tfar,
                                       TriangleHit& hit) {
  const double U = edge_function_double(Bx, By, Cx, Cy);
  const double V = edge_function_double(Cx, Cy, Ax, Ay);
  const double W = edge_function_double(Ax, Ay, Bx, By);
  if ((U < 0 || V < 0 || W < 0) && (U > 0 || V > 0 || W > 0)) return false;
  return hit_from_edges_double(U, V, W, Az, Bz, Cz, tnear, tfar, hit);
}

/// Tests one triangle; returns true and fills `hit` when the ray hits it with t in [tnear, tfar].
/// The 4-wide kernels perform exactly these operations in this order, lane by lane, so both
/// paths give the same bits: the sign test in float (the part that must be watertight), the
/// rest in double.
inline bool intersect_watertight(const WatertightRay& r, Vec3f a, Vec3f b, Vec3f c,
                                 float tfar, TriangleHit& hit) {
  const Vec3f A = a - r.origin, B = b - r.origin, C = c - r.origin;
  const float Ax = A[r.kx] - r.sx * A[r.kz], Ay = A[r.ky] - r.sy * A[r.kz];
  const float Bx = B[r.kx] - r.sx * B[r.kz], By = B[r.ky] - r.sy * B[r.kz];
  const float Cx = C[r.kx] - r.sx * C[r.kz], Cy = C[r.ky] - r.sy * C[r.kz];
  const float U = Cx * By - Cy * Bx;
  const float V = Ax * Cy - Ay * Cx;
  const float W = Bx * Ay - By * Ax;
  const float Az = r.sz * A[r.kz], Bz = r.sz * B[r.kz], Cz = r.sz * C[r.kz];
  if (U == 0.0f || V == 0.0f || W == 0.0f)
    return watertight_double_fallback(Ax, Ay, Bx, By, Cx, Cy, Az, Bz, Cz, r.tnear, tfar, hit);
  const bool inside = (U >= 0 && V >= 0 && W >= 0) || (U <= 0 && V <= 0 && W <= 0);
  if (!inside) return false;
  return watertight_hit_double(Ax, Ay, Bx, By, Cx, Cy, Az, Bz, Cz, r.tnear, tfar, hit);
}

}  // namespace quadvis::geometry
