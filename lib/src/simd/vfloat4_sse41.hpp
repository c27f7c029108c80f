#pragma once
// The SSE4.1 specialisation of VFloat4 (tags Sse41 and Avx2). Included only by kernel translation
// units (kernels_sse41.cpp, kernels_avx2.cpp), never by public headers.

#include "simd/vfloat4.hpp"

#include <smmintrin.h>

namespace quadvis::simd {

template <class Isa>
  requires kM128Lanes<Isa>
struct VFloat4<Isa> {
  __m128 m;
  static VFloat4 load(const float* p) { return {_mm_load_ps(p)}; }  // 16-byte aligned
  static VFloat4 broadcast(float x) { return {_mm_set1_ps(x)}; }
  /// Bit i set when p[i] has its top bit set (p 16-byte aligned).
  static unsigned sign_mask(const std::uint32_t* p) {
    return unsigned(_mm_movemask_ps(_mm_castsi128_ps(_mm_load_si128(reinterpret_cast<const __m128i*>(p)))));
  }
  float operator[](int i) const {
    alignas(16) float t[4];
    _mm_store_ps(t, m);
    return t[i];
  }
  void store(float* p) const { _mm_storeu_ps(p, m); }
  friend VFloat4 operator+(VFloat4 a, VFloat4 b) { return {_mm_add_ps(a.m, b.m)}; }
  friend VFloat4 operator-(VFloat4 a, VFloat4 b) { return {_mm_sub_ps(a.m, b.m)}; }
  friend VFloat4 operator*(VFloat4 a, VFloat4 b) { return {_mm_mul_ps(a.m, b.m)}; }
  friend VFloat4 operator/(VFloat4 a, VFloat4 b) { return {_mm_div_ps(a.m, b.m)}; }
  friend VFloat4 vmin(VFloat4 a, VFloat4 b) { return {_mm_min_ps(a.m, b.m)}; }
  friend VFloat4 vmax(VFloat4 a, VFloat4 b) { return {_mm_max_ps(a.m, b.m)}; }
  friend unsigned cmp_le(VFloat4 a, VFloat4 b) { return unsigned(_mm_movemask_ps(_mm_cmple_ps(a.m, b.m))); }
  friend unsigned cmp_ge(VFloat4 a, VFloat4 b) { return unsigned(_mm_movemask_ps(_mm_cmpge_ps(a.m, b.m))); }
  friend unsigned cmp_lt(VFloat4 a, VFloat4 b) { return unsigned(_mm_movemask_ps(_mm_cmplt_ps(a.m, b.m))); }
  friend unsigned cmp_gt(VFloat4 a, VFloat4 b) { return unsigned(_mm_movemask_ps(_mm_cmpgt_ps(a.m, b.m))); }
  friend unsigned cmp_eq(VFloat4 a, VFloat4 b) { return unsigned(_mm_movemask_ps(_mm_cmpeq_ps(a.m, b.m))); }
  friend VFloat4 mask_le(VFloat4 a, VFloat4 b) { return {_mm_cmple_ps(a.m, b.m)}; }
  friend VFloat4 mask_ge(VFloat4 a, VFloat4 b) { return {_mm_cmpge_ps(a.m, b.m)}; }
  friend VFloat4 mask_eq(VFloat4 a, VFloat4 b) { return {_mm_cmpeq_ps(a.m, b.m)}; }
  friend VFloat4 operator&(VFloat4 a, VFloat4 b) { return {_mm_and_ps(a.m, b.m)}; }
  friend VFloat4 operator|(VFloat4 a, VFloat4 b) { return {_mm_or_ps(a.m, b.m)}; }
  unsigned movemask() const { return unsigned(_mm_movemask_ps(m)); }
};

}  // namespace quadvis::simd
