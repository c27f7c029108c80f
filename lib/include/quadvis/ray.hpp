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
/// triangles incident to `skip_vertex` and the triangle `skip_triangle` are never hit.
/// Rays leaving a vertex set skip_vertex; rays leaving a face centroid set skip_triangle.
struct Ray {
  Vec3f origin;
  float tnear = 0.0f;
  Vec3f dir;
  float tfar = std::numeric_limits<float>::infinity();
  std::uint32_t skip_vertex = kInvalid;
  std::uint32_t skip_triangle = kInvalid;
};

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
