#pragma once
/// \file The Tracer interface: every acceleration structure (quad-BVH, binary BVH, CGAL,
/// the benchmark's Embree) answers the same two questions on the same rays.

#include <quadvis/ray.hpp>

#include <cstdint>
#include <span>
#include <string>

namespace quadvis {

class Tracer {
public:
  virtual ~Tracer() = default;

  /// out[i] = 1 when rays[i] hits any triangle in [tnear, tfar] (skip rule applied), else 0.
  /// Precondition: out.size() == rays.size(). Thread-safe: concurrent calls are fine.
  virtual void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const = 0;
  /// The answers of occluded(), bit for bit, for rays that mostly share one origin and skip rule
  /// (one point's AO rays, the rays from one vertex to many viewpoints; direction, tnear and tfar
  /// are each ray's own): a tracer may trace runs of such rays together, as packets. Any ray is
  /// answered, whatever its neighbours; the sharing only makes it faster. Default: occluded().
  virtual void occluded_from_origin(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
    occluded(rays, out);
  }
  /// out[i] = the closest hit of rays[i] in [tnear, tfar] (skip rule applied), or a miss.
  virtual void intersect(std::span<const Ray> rays, std::span<Hit> out) const = 0;
  /// A short name for reports ("qbvh", "bvh2", "cgal", …).
  virtual std::string name() const = 0;

  bool occluded(const Ray& ray) const {
    std::uint8_t r = 0;
    occluded(std::span<const Ray>(&ray, 1), std::span<std::uint8_t>(&r, 1));
    return r != 0;
  }
  Hit intersect(const Ray& ray) const {
    Hit h;
    intersect(std::span<const Ray>(&ray, 1), std::span<Hit>(&h, 1));
    return h;
  }
};

}  // namespace quadvis
