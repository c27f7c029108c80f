#pragma once
// Helpers for AO tests: one point's estimate from the very rays `ambient_occlusion` traces,
// and the estimator's standard deviation that tolerances are derived from.
#include <quadvis/ao.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace quadvis::test {

/// Standard deviation of the open fraction of n independent cosine-weighted directions
/// when the true AO is p: sqrt(p(1-p)/n), floored at the one-sample resolution so that p = 0
/// or 1 still allows a sample's worth. Stratified sampling only lowers the real error.
inline double ao_sigma(double p, unsigned n) { return std::sqrt(std::max(p * (1 - p), 0.25 / n) / n); }

/// The AO estimate at one point (for tests that need many samples at a few points).
inline double ao_at(const Tracer& tracer, const AoRayGenerator& gen, unsigned samples, std::size_t point) {
  std::vector<Ray> rays(samples);
  std::vector<std::uint8_t> occ(samples);
  gen.rays(point, rays);
  tracer.occluded(rays, occ);
  unsigned open = 0;
  for (auto o : occ) open += o == 0;
  return double(open) / samples;
}

}  // namespace quadvis::test
