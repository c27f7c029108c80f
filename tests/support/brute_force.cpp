#include "support/brute_force.hpp"

#include "geometry/triangle_watertight.hpp"

#include <tbb/parallel_for.h>

namespace quadvis::test {
namespace {

Hit trace_all(const Mesh& mesh, const std::vector<std::uint8_t>& degenerate, const Ray& ray, bool any) {
  Hit best;
  const geometry::WatertightRay w = geometry::prepare_watertight(ray);
  if (!w.valid) return best;
  float tfar = ray.tfar;
  for (std::uint32_t id = 0; id < mesh.triangles.size(); ++id) {
    const Triangle& t = mesh.triangles[id];
    if (skips(mesh, ray, id)) continue;
    if (degenerate[id]) continue;
    geometry::TriangleHit h;
    if (!geometry::intersect_watertight(w, mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]], tfar, h))
      continue;
    if (!best.hit() || h.t < best.t || (h.t == best.t && id < best.triangle)) {
      best = {h.t, id, h.u, h.v};
      tfar = h.t;
      if (any) return best;
    }
  }
  return best;
}

}  // namespace

BruteForceTracer::BruteForceTracer(const Mesh& mesh) : mesh_(mesh), degenerate_(mesh.triangles.size()) {
  for (std::size_t t = 0; t < degenerate_.size(); ++t) degenerate_[t] = is_degenerate(mesh, t) ? 1 : 0;
}

void BruteForceTracer::occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
  tbb::parallel_for(std::size_t(0), rays.size(),
                    [&](std::size_t i) { out[i] = trace_all(mesh_, degenerate_, rays[i], true).hit() ? 1 : 0; });
}

void BruteForceTracer::intersect(std::span<const Ray> rays, std::span<Hit> out) const {
  tbb::parallel_for(std::size_t(0), rays.size(), [&](std::size_t i) { out[i] = trace_all(mesh_, degenerate_, rays[i], false); });
}

}  // namespace quadvis::test
