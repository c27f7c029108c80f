#pragma once
// The AVX2 specialisations of VFloat8 (one __m256: an 8-wide node's lanes) and VFloat16 (two
// __m256: a 16-ray packet's lanes, the low half rays 0-7). Included only by kernels_avx2.cpp
// (compiled with -mavx2), never by public headers.

#include "simd/vfloat8.hpp"

#include <immintrin.h>

namespace quadvis::simd {

template <>
struct VFloat8<Avx2> {
  static constexpr int width = 8;
  __m256 m;
  static VFloat8 load(const float* p) { return {_mm256_load_ps(p)}; }  // 32-byte aligned
  static VFloat8 broadcast(float x) { return {_mm256_set1_ps(x)}; }
  void store(float* p) const { _mm256_store_ps(p, m); }  // 32-byte aligned
  static unsigned sign_mask(const std::uint32_t* p) {    // 32-byte aligned
    return unsigned(_mm256_movemask_ps(_mm256_load_ps(reinterpret_cast<const float*>(p))));
  }
  friend VFloat8 operator-(VFloat8 a, VFloat8 b) { return {_mm256_sub_ps(a.m, b.m)}; }
  friend VFloat8 operator*(VFloat8 a, VFloat8 b) { return {_mm256_mul_ps(a.m, b.m)}; }
  // vminps/vmaxps return their second operand when either is NaN (as the Scalar reference).
  friend VFloat8 vmin(VFloat8 a, VFloat8 b) { return {_mm256_min_ps(a.m, b.m)}; }
  friend VFloat8 vmax(VFloat8 a, VFloat8 b) { return {_mm256_max_ps(a.m, b.m)}; }
  friend VFloat8 select_by_sign(VFloat8 a, VFloat8 b, VFloat8 s) { return {_mm256_blendv_ps(a.m, b.m, s.m)}; }
  friend unsigned cmp_le(VFloat8 a, VFloat8 b) {
    return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.m, b.m, _CMP_LE_OQ)));
  }
  friend unsigned cmp_gt(VFloat8 a, VFloat8 b) {
    return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.m, b.m, _CMP_GT_OQ)));
  }
};

template <>
struct VFloat16<Avx2> {
  static constexpr int width = 16;
  __m256 lo, hi;
  static VFloat16 load(const float* p) { return {_mm256_load_ps(p), _mm256_load_ps(p + 8)}; }  // 32-byte aligned
  static VFloat16 broadcast(float x) {
    const __m256 v = _mm256_set1_ps(x);
    return {v, v};
  }
  void store(float* p) const {  // 32-byte aligned
    _mm256_store_ps(p, lo);
    _mm256_store_ps(p + 8, hi);
  }
  friend VFloat16 operator-(VFloat16 a, VFloat16 b) { return {_mm256_sub_ps(a.lo, b.lo), _mm256_sub_ps(a.hi, b.hi)}; }
  friend VFloat16 operator*(VFloat16 a, VFloat16 b) { return {_mm256_mul_ps(a.lo, b.lo), _mm256_mul_ps(a.hi, b.hi)}; }
  friend VFloat16 vmin(VFloat16 a, VFloat16 b) { return {_mm256_min_ps(a.lo, b.lo), _mm256_min_ps(a.hi, b.hi)}; }
  friend VFloat16 vmax(VFloat16 a, VFloat16 b) { return {_mm256_max_ps(a.lo, b.lo), _mm256_max_ps(a.hi, b.hi)}; }
  friend VFloat16 select_by_sign(VFloat16 a, VFloat16 b, VFloat16 s) {
    return {_mm256_blendv_ps(a.lo, b.lo, s.lo), _mm256_blendv_ps(a.hi, b.hi, s.hi)};
  }
  friend unsigned cmp_le(VFloat16 a, VFloat16 b) {
    return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.lo, b.lo, _CMP_LE_OQ))) |
           unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.hi, b.hi, _CMP_LE_OQ))) << 8;
  }
  friend unsigned cmp_gt(VFloat16 a, VFloat16 b) {
    return unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.lo, b.lo, _CMP_GT_OQ))) |
           unsigned(_mm256_movemask_ps(_mm256_cmp_ps(a.hi, b.hi, _CMP_GT_OQ))) << 8;
  }
};

}  // namespace quadvis::simd
