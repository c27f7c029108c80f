#pragma once
// The AVX2 specialisation of VFloat8: one __m256 per packet quantity. Included only by
// kernels_avx2.cpp (compiled with -mavx2), never by public headers.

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
};

}  // namespace quadvis::simd
