#pragma once
// Low-discrepancy hemisphere sampling for AO.

#include <quadvis/vec3.hpp>

#include <cmath>
#include <cstdint>

namespace quadvis::geometry {

/// SplitMix64 finaliser (Steele, Lea & Flood 2014): a well-mixed 64-bit hash.
inline std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// A uniform float in [0, 1) from the top 24 bits of a hash.
inline float unit_float(std::uint64_t h) { return float(h >> 40) * 0x1p-24f; }

/// Van der Corput radical inverse in base 2 (bit reversal), in [0, 1).
inline float radical_inverse2(std::uint32_t i) {
  i = (i << 16) | (i >> 16);
  i = ((i & 0x00FF00FFu) << 8) | ((i & 0xFF00FF00u) >> 8);
  i = ((i & 0x0F0F0F0Fu) << 4) | ((i & 0xF0F0F0F0u) >> 4);
  i = ((i & 0x33333333u) << 2) | ((i & 0xCCCCCCCCu) >> 2);
  i = ((i & 0x55555555u) << 1) | ((i & 0xAAAAAAAAu) >> 1);
  return float(i >> 8) * 0x1p-24f;
}

/// An orthonormal basis (t, b) completing unit n (Duff et al., "Building an Orthonormal
/// Basis, Revisited", JCGT 2017): branchless, continuous except at n.z = -0.
inline void orthonormal_basis(Vec3f n, Vec3f& t, Vec3f& b) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float c = n.x * n.y * a;
  t = {1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x};
  b = {c, sign + n.y * n.y * a, -n.y};
}

}  // namespace quadvis::geometry
