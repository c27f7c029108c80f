#pragma once
// Wider float wrappers: VFloat8, the eight lanes of an 8-wide node's slab test (traverse.hpp's
// Wide8, AVX2 only), and VFloat16, the sixteen lanes of a ray packet (bvh/traverse_packet.hpp):
// lane k is ray k of the packet. VFloat16<Scalar> is the reference (plain loops, the same IEEE
// operations as the AVX2 path, so both give the same bits) and lets the packet loop be tested on
// any CPU; the AVX2 specialisations live in vfloat8_avx2.hpp, included only by kernels_avx2.cpp.

#include "simd/vfloat4.hpp"

#include <bit>
#include <cstdint>

namespace quadvis::simd {

template <class Isa>
struct VFloat8;
template <class Isa>
struct VFloat16;

template <>
struct VFloat16<Scalar> {
  static constexpr int width = 16;
  float v[16];
  static VFloat16 load(const float* p) {  // 32-byte aligned
    VFloat16 r;
    for (int i = 0; i < 16; ++i) r.v[i] = p[i];
    return r;
  }
  static VFloat16 broadcast(float x) {
    VFloat16 r;
    for (int i = 0; i < 16; ++i) r.v[i] = x;
    return r;
  }
  void store(float* p) const {  // 32-byte aligned
    for (int i = 0; i < 16; ++i) p[i] = v[i];
  }
  friend VFloat16 operator-(VFloat16 a, VFloat16 b) {
    for (int i = 0; i < 16; ++i) a.v[i] = a.v[i] - b.v[i];
    return a;
  }
  friend VFloat16 operator*(VFloat16 a, VFloat16 b) {
    for (int i = 0; i < 16; ++i) a.v[i] = a.v[i] * b.v[i];
    return a;
  }
  // min/max with SSE's operand semantics: when either is NaN, the second operand is returned.
  friend VFloat16 vmin(VFloat16 a, VFloat16 b) {
    for (int i = 0; i < 16; ++i) a.v[i] = a.v[i] < b.v[i] ? a.v[i] : b.v[i];
    return a;
  }
  friend VFloat16 vmax(VFloat16 a, VFloat16 b) {
    for (int i = 0; i < 16; ++i) a.v[i] = a.v[i] > b.v[i] ? a.v[i] : b.v[i];
    return a;
  }
  /// Lane i: b where s[i] has its sign bit set (-0 and -inf included), else a.
  friend VFloat16 select_by_sign(VFloat16 a, VFloat16 b, VFloat16 s) {
    for (int i = 0; i < 16; ++i) a.v[i] = (std::bit_cast<std::uint32_t>(s.v[i]) >> 31) ? b.v[i] : a.v[i];
    return a;
  }
  /// Bit i set when a[i] <= b[i] (false for NaN, as in the ordered AVX compare).
  friend unsigned cmp_le(VFloat16 a, VFloat16 b) {
    unsigned m = 0;
    for (int i = 0; i < 16; ++i) m |= unsigned(a.v[i] <= b.v[i]) << i;
    return m;
  }
  /// Bit i set when a[i] > b[i] (false for NaN).
  friend unsigned cmp_gt(VFloat16 a, VFloat16 b) {
    unsigned m = 0;
    for (int i = 0; i < 16; ++i) m |= unsigned(a.v[i] > b.v[i]) << i;
    return m;
  }
};

}  // namespace quadvis::simd
