#pragma once
// Thin 4-lane float/mask wrappers, one specialisation per ISA tag, so that the traversal
// loops in bvh/traverse.hpp are written once. Scalar is the reference: plain loops over
// four lanes, IEEE operations in the same order as the SSE path, so both give the same bits.

#include <bit>
#include <cstdint>

namespace quadvis::simd {

struct Scalar {
  static constexpr int width = 4;
};
struct Sse41 {
  static constexpr int width = 4;
};
/// The AVX2 path: its 4-wide node and triangle tests are the SSE ones (VEX-encoded in the
/// -mavx2 file), its packets 16 rays wide (vfloat8_avx2.hpp). A tag of its own, so that no
/// template instantiated in kernels_avx2.cpp is also instantiated (with SSE flags) elsewhere:
/// the linker keeps one copy of each, and an AVX copy must never reach an SSE-only CPU.
struct Avx2 {
  static constexpr int width = 4;
};

/// Tags whose VFloat4 is an __m128 (vfloat4_sse41.hpp).
template <class Isa>
inline constexpr bool kM128Lanes = false;
template <>
inline constexpr bool kM128Lanes<Sse41> = true;
template <>
inline constexpr bool kM128Lanes<Avx2> = true;

template <class Isa>
struct VFloat4;

template <>
struct VFloat4<Scalar> {
  float v[4];
  static VFloat4 load(const float* p) { return {{p[0], p[1], p[2], p[3]}}; }
  static VFloat4 broadcast(float x) { return {{x, x, x, x}}; }
  float operator[](int i) const { return v[i]; }
  /// Bit i set when p[i] has its top bit set.
  static unsigned sign_mask(const std::uint32_t* p) {
    unsigned m = 0;
    for (int i = 0; i < 4; ++i) m |= (p[i] >> 31) << i;
    return m;
  }
  void store(float* p) const {
    for (int i = 0; i < 4; ++i) p[i] = v[i];
  }
#define QUADVIS_SCALAR_BINOP(op)                                 \
  friend VFloat4 operator op(VFloat4 a, VFloat4 b) {             \
    VFloat4 r;                                                   \
    for (int i = 0; i < 4; ++i) r.v[i] = a.v[i] op b.v[i];       \
    return r;                                                    \
  }
  QUADVIS_SCALAR_BINOP(+)
  QUADVIS_SCALAR_BINOP(-)
  QUADVIS_SCALAR_BINOP(*)
  QUADVIS_SCALAR_BINOP(/)
#undef QUADVIS_SCALAR_BINOP
  // min/max with SSE's operand semantics: when either is NaN, the second operand is returned.
  friend VFloat4 vmin(VFloat4 a, VFloat4 b) {
    VFloat4 r;
    for (int i = 0; i < 4; ++i) r.v[i] = a.v[i] < b.v[i] ? a.v[i] : b.v[i];
    return r;
  }
  friend VFloat4 vmax(VFloat4 a, VFloat4 b) {
    VFloat4 r;
    for (int i = 0; i < 4; ++i) r.v[i] = a.v[i] > b.v[i] ? a.v[i] : b.v[i];
    return r;
  }
  /// Bit i set when the comparison holds in lane i (false for NaN, as in SSE ordered compares).
#define QUADVIS_SCALAR_CMP(name, op)                              \
  friend unsigned name(VFloat4 a, VFloat4 b) {                    \
    unsigned m = 0;                                               \
    for (int i = 0; i < 4; ++i) m |= unsigned(a.v[i] op b.v[i]) << i; \
    return m;                                                     \
  }
  QUADVIS_SCALAR_CMP(cmp_le, <=)
  QUADVIS_SCALAR_CMP(cmp_ge, >=)
  QUADVIS_SCALAR_CMP(cmp_lt, <)
  QUADVIS_SCALAR_CMP(cmp_gt, >)
  QUADVIS_SCALAR_CMP(cmp_eq, ==)
#undef QUADVIS_SCALAR_CMP
  /// Lane masks: all bits set where the comparison holds (false for NaN), combined with & and |,
  /// read with movemask (bit i = lane i's top bit).
#define QUADVIS_SCALAR_MASK(name, op)                                                  \
  friend VFloat4 name(VFloat4 a, VFloat4 b) {                                           \
    VFloat4 r;                                                                          \
    for (int i = 0; i < 4; ++i) r.v[i] = std::bit_cast<float>(a.v[i] op b.v[i] ? ~0u : 0u); \
    return r;                                                                           \
  }
  QUADVIS_SCALAR_MASK(mask_le, <=)
  QUADVIS_SCALAR_MASK(mask_ge, >=)
  QUADVIS_SCALAR_MASK(mask_eq, ==)
#undef QUADVIS_SCALAR_MASK
#define QUADVIS_SCALAR_BITOP(op)                                                                      \
  friend VFloat4 operator op(VFloat4 a, VFloat4 b) {                                                 \
    VFloat4 r;                                                                                       \
    for (int i = 0; i < 4; ++i)                                                                      \
      r.v[i] = std::bit_cast<float>(std::bit_cast<std::uint32_t>(a.v[i]) op std::bit_cast<std::uint32_t>(b.v[i])); \
    return r;                                                                                        \
  }
  QUADVIS_SCALAR_BITOP(&)
  QUADVIS_SCALAR_BITOP(|)
#undef QUADVIS_SCALAR_BITOP
  unsigned movemask() const {
    unsigned m = 0;
    for (int i = 0; i < 4; ++i) m |= (std::bit_cast<std::uint32_t>(v[i]) >> 31) << i;
    return m;
  }
};

}  // namespace quadvis::simd

namespace quadvis::simd {
/// A hint to fetch the cache lines of a 128-byte node (no effect on any answer).
inline void prefetch(const void* p) {
  __builtin_prefetch(p);
  __builtin_prefetch(static_cast<const char*>(p) + 64);
}
}  // namespace quadvis::simd
