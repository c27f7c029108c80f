#pragma once
// Eight-lane float wrappers for ray packets (bvh/traverse_packet.hpp): lane k is ray k of the
// packet. Scalar is the reference (plain loops, the same IEEE operations as the AVX2 path, so
// both give the same bits) and lets the packet loop be tested on any CPU; the AVX2
// specialisation lives in vfloat8_avx2.hpp, included only by kernels_avx2.cpp.

#include "simd/vfloat4.hpp"

#include <bit>
#include <cstdint>

namespace quadvis::simd {

template <class Isa>
struct VFloat8;

template <>
struct VFloat8<Scalar> {
  static constexpr int width = 8;
  float v[8];
  static VFloat8 load(const float* p) {  // 32-byte aligned
    VFloat8 r;
    for (int i = 0; i < 8; ++i) r.v[i] = p[i];
    return r;
  }
  static VFloat8 broadcast(float x) {
    VFloat8 r;
    for (int i = 0; i < 8; ++i) r.v[i] = x;
    return r;
  }
  void store(float* p) const {  // 32-byte aligned
    for (int i = 0; i < 8; ++i) p[i] = v[i];
  }
  /// Bit i set when p[i] has its top bit set (a leaf reference, wide_node.hpp).
  static unsigned sign_mask(const std::uint32_t* p) {  // 32-byte aligned
    unsigned m = 0;
    for (int i = 0; i < 8; ++i) m |= (p[i] >> 31) << i;
    return m;
  }
  friend VFloat8 operator-(VFloat8 a, VFloat8 b) {
    for (int i = 0; i < 8; ++i) a.v[i] = a.v[i] - b.v[i];
    return a;
  }
  friend VFloat8 operator*(VFloat8 a, VFloat8 b) {
    for (int i = 0; i < 8; ++i) a.v[i] = a.v[i] * b.v[i];
    return a;
  }
  // min/max with SSE's operand semantics: when either is NaN, the second operand is returned.
  friend VFloat8 vmin(VFloat8 a, VFloat8 b) {
    for (int i = 0; i < 8; ++i) a.v[i] = a.v[i] < b.v[i] ? a.v[i] : b.v[i];
    return a;
  }
  friend VFloat8 vmax(VFloat8 a, VFloat8 b) {
    for (int i = 0; i < 8; ++i) a.v[i] = a.v[i] > b.v[i] ? a.v[i] : b.v[i];
    return a;
  }
  /// Lane i: b where s[i] has its sign bit set (-0 and -inf included), else a.
  friend VFloat8 select_by_sign(VFloat8 a, VFloat8 b, VFloat8 s) {
    for (int i = 0; i < 8; ++i) a.v[i] = (std::bit_cast<std::uint32_t>(s.v[i]) >> 31) ? b.v[i] : a.v[i];
    return a;
  }
  /// Bit i set when a[i] <= b[i] (false for NaN, as in the ordered AVX compare).
  friend unsigned cmp_le(VFloat8 a, VFloat8 b) {
    unsigned m = 0;
    for (int i = 0; i < 8; ++i) m |= unsigned(a.v[i] <= b.v[i]) << i;
    return m;
  }
};

}  // namespace quadvis::simd
