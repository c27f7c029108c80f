/// \file make_check_rays of check.hpp: the three ray families `quadvis check` traces through
/// both tracers. Random numbers come from the SplitMix64 hash of a counter (geometry/
/// sampling.hpp), not from <random>'s distributions, whose results the C++ standard leaves to
/// each library: the same seed gives the same rays with any compiler.

#include <quadvis/check.hpp>

#include "geometry/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace quadvis::check {
namespace {

/// A stream of hashes of (seed, stream, counter): one independent stream per family.
class RandomStream {
public:
  RandomStream(std::uint64_t seed, std::uint64_t stream)
      : state_(geometry::mix64(seed ^ geometry::mix64(stream + 0x51ED2701u))) {}
  std::uint64_t next() { return geometry::mix64(state_++); }
  float unit() { return geometry::unit_float(next()); }
  /// Uniform in [0, n), n > 0 (the modulo bias is below 2^-32 for any mesh we can hold).
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }
  /// Uniform on the unit sphere (Archimedes: z uniform, angle uniform).
  Vec3f direction() {
    const float z = 2.0f * unit() - 1.0f;
    const float phi = 6.28318530717958647692f * unit();
    const float s = std::sqrt(std::max(0.0f, 1.0f - z * z));
    return {s * std::cos(phi), s * std::sin(phi), z};
  }

private:
  std::uint64_t state_;
};

/// AO rays from a random subset of the vertices, exactly as `quadvis ao` casts them.
void ao_family(const Mesh& mesh, std::size_t count, const CheckRayOptions& opt, std::vector<Ray>& out) {
  if (count == 0) return;
  AoOptions ao;
  ao.seed = opt.seed;
  ao.samples = opt.ao_samples;
  // Casting vertices are known only after the normals are computed; the generator is cheap
  // next to the tracing, so build it once to learn them and again if the samples must grow.
  AoRayGenerator probe(mesh, ao);
  std::vector<std::uint32_t> sources;
  for (std::size_t v = 0; v < probe.points(); ++v)
    if (probe.casts_rays(v)) sources.push_back(static_cast<std::uint32_t>(v));
  if (sources.empty()) return;
  // Few vertices: more directions per vertex rather than fewer rays.
  const std::size_t needed = (count + ao.samples - 1) / ao.samples;
  if (needed > sources.size())
    ao.samples = static_cast<unsigned>((count + sources.size() - 1) / sources.size());
  const AoRayGenerator gen(mesh, ao);
  const std::size_t points = std::min(sources.size(), (count + ao.samples - 1) / ao.samples);
  // A partial Fisher–Yates shuffle picks `points` distinct vertices.
  RandomStream rng(opt.seed, 0);
  for (std::size_t i = 0; i < points; ++i) std::swap(sources[i], sources[i + rng.below(sources.size() - i)]);
  std::sort(sources.begin(), sources.begin() + static_cast<std::ptrdiff_t>(points));
  std::vector<Ray> rays(ao.samples);
  for (std::size_t i = 0; i < points && count > 0; ++i) {
    gen.rays(sources[i], rays);
    const std::size_t take = std::min<std::size_t>(count, rays.size());
    out.insert(out.end(), rays.begin(), rays.begin() + static_cast<std::ptrdiff_t>(take));
    count -= take;
  }
}

/// Segments between uniform points of the bounding box grown by a quarter on every side.
void segment_family(const Mesh& mesh, std::size_t count, const CheckRayOptions& opt, std::vector<Ray>& out) {
  const Aabb box = bounds(mesh);
  if (box.empty()) return;
  const Vec3f lo = box.lo - box.extent() * 0.25f;
  const Vec3f size = box.extent() * 1.5f;
  RandomStream rng(opt.seed, 1);
  auto point = [&] {
    const float x = rng.unit(), y = rng.unit(), z = rng.unit();
    return Vec3f{lo.x + size.x * x, lo.y + size.y * y, lo.z + size.z * z};
  };
  for (std::size_t i = 0; i < count; ++i) {
    Ray r;
    r.origin = point();
    r.dir = point() - r.origin;
    r.tnear = 0.0f;
    r.tfar = 1.0f;
    out.push_back(r);
  }
}

/// Unbounded rays from far outside aimed at vertices and edge midpoints.
void aimed_family(const Mesh& mesh, std::size_t count, const CheckRayOptions& opt, std::vector<Ray>& out) {
  std::vector<std::uint32_t> usable;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
    if (!is_degenerate(mesh, t)) usable.push_back(static_cast<std::uint32_t>(t));
  if (usable.empty()) return;
  const Aabb box = bounds(mesh);
  const float radius = 2.0f * (box.diagonal() > 0 ? box.diagonal() : 1.0f);
  RandomStream rng(opt.seed, 2);
  for (std::size_t i = 0; i < count; ++i) {
    const Triangle& tri = mesh.triangles[usable[rng.below(usable.size())]];
    const std::size_t k = rng.below(3);
    // Even rays at a vertex, odd ones at an edge's midpoint (float-rounded: as exact as the
    // ray can be given).
    const Vec3f a = mesh.positions[tri[k]], b = mesh.positions[tri[(k + 1) % 3]];
    const Vec3f target = i % 2 == 0 ? a : (a + b) * 0.5f;
    Ray r;
    r.origin = box.center() + rng.direction() * radius;
    r.dir = target - r.origin;
    out.push_back(r);
  }
}

}  // namespace

const char* family_name(RayFamily family) {
  switch (family) {
    case RayFamily::ao: return "ao";
    case RayFamily::segments: return "segments";
    case RayFamily::aimed: return "aimed";
  }
  return "?";
}

CheckRays make_check_rays(const Mesh& mesh, const CheckRayOptions& opt) {
  if (opt.ao_samples == 0) throw std::invalid_argument("make_check_rays: ao_samples must be at least 1");
  const std::size_t families = kRayFamilies.size();
  const std::size_t share = opt.rays / families;
  CheckRays set;
  set.rays.reserve(opt.rays);
  for (std::size_t f = 0; f < families; ++f) {
    set.begin[f] = set.rays.size();
    const std::size_t count = share + (f == 0 ? opt.rays % families : 0);
    switch (kRayFamilies[f]) {
      case RayFamily::ao: ao_family(mesh, count, opt, set.rays); break;
      case RayFamily::segments: segment_family(mesh, count, opt, set.rays); break;
      case RayFamily::aimed: aimed_family(mesh, count, opt, set.rays); break;
    }
  }
  set.begin[families] = set.rays.size();
  return set;
}

}  // namespace quadvis::check
