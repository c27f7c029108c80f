#pragma once
/// \file Rays and hits: the currency of every tracer.

#include <quadvis/vec3.hpp>

#include <cstdint>
#include <limits>

namespace quadvis {

inline constexpr std::uint32_t kInvalid = std::numeric_limits<std::uint32_t>::max();

/// A ray origin + t·dir for t in [tnear, tfar]. dir need not be normalised; t is in units of dir.
///
/// Self-intersection rule (shared by every tracer, so the oracle answers the same question):
/// the triangle `skip_triangle`, and every triangle with a corner exactly at the position of
/// `skip_vertex`, are never hit. Rays leaving a vertex set skip_vertex; rays leaving a face
/// centroid set skip_triangle. The rule goes by position, not by index, so that unwelded
/// copies of a vertex (scenes assembled from separate objects, seams of UV charts) are
/// skipped too: a ray from point x can meet a triangle with a corner at x only at t = 0
/// (or along its plane, which the watertight test counts as a miss), so the rule drops
/// nothing a ray leaving x could genuinely hit. A skip_vertex that is not a vertex of the
/// mesh skips nothing.
struct Ray {
  Vec3f origin;
  float tnear = 0.0f;
  Vec3f dir;
  float tfar = std::numeric_limits<float>::infinity();
  std::uint32_t skip_vertex = kInvalid;
  std::uint32_t skip_triangle = kInvalid;
};

/// The skip rule's test by position: one of the corners a, b, c is exactly at p.
inline bool has_corner_at(const Vec3f& a, const Vec3f& b, const Vec3f& c, const Vec3f& p) {
  return a == p || b == p || c == p;
}

/// A closest hit: origin + t·dir = (1-u-v)·A + u·B + v·C of triangle `triangle`.
/// triangle == kInvalid on a miss (then t is +inf).
struct Hit {
  float t = std::numeric_limits<float>::infinity();
  std::uint32_t triangle = kInvalid;
  float u = 0.0f;
  float v = 0.0f;
  bool hit() const { return triangle != kInvalid; }
};

}  // namespace quadvis
