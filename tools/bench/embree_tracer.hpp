#pragma once
// Intel Embree 3 behind our Tracer interface — for `quadvis bench` only (tools/, never the
// library). Robust scene flag (rays through shared edges and vertices don't leak), the same
// skip rule as every tracer (a context filter function drops hits on the source vertex's
// triangles or source triangle), hits in [tnear, tfar].
#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <cstddef>
#include <memory>
#include <span>

namespace quadvis::bench {

/// RTC_BUILD_QUALITY_MEDIUM (Embree's default: binned SAH) or _HIGH (adds spatial splits: a
/// slower build, a tree that traces faster).
enum class EmbreeQuality { medium, high };

class EmbreeTracer final : public Tracer {
public:
  /// Builds the scene (Embree's builder uses every core; pin with taskset to time one).
  explicit EmbreeTracer(const Mesh& mesh, EmbreeQuality quality = EmbreeQuality::high);
  ~EmbreeTracer() override;
  using Tracer::intersect;
  using Tracer::occluded;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override;
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override;
  /// rtcOccluded8 / rtcOccluded16 on the rays grouped 8 or 16 at a time as they come (AO rays
  /// of one vertex are consecutive, so a packet mostly shares its origin).
  void occluded_packets(std::span<const Ray> rays, std::span<std::uint8_t> out, int width) const;
  std::string name() const override { return "embree"; }
  /// Bytes Embree reported allocating for the scene (its memory-monitor callback).
  std::size_t memory_bytes() const;
  double build_ms() const;

  struct Impl;

private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace quadvis::bench
