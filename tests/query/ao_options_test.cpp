// AoOptions beyond the defaults: max distance against its analytic effect on the well, the
// options refused, the normals used, per-face bent normals, progress reports.
//
// Tolerances as in ao_test.cpp: N cosine-weighted directions estimate a true value p with
// standard deviation at most sqrt(p(1-p)/N) (stratification only lowers it); 4 of those.
#include "support/ao_estimate.hpp"
#include "support/meshes.hpp"

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/error.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>

namespace quadvis {
namespace {

using test::ao_at;
double sigma(double p, unsigned n) { return test::ao_sigma(p, n); }

// From the bottom centre of a well whose wall is the prism over a regular N-gon of circumradius
// r, a ray at azimuth φ meets the wall at horizontal distance ρ(φ) (between the apothem
// r·cos(π/N) and r) after travelling ρ/sin θ, below the mouth while tan θ > ρ/h. With
// r <= D <= sqrt(r²cos²(π/N) + h²) the ray stops before the mouth matters, so it is open
// exactly when sin θ < ρ(φ)/D. Cosine-weighted, P(sin θ < s) = s², and the mean of ρ² over φ
// is the polygon's area over π:  AO = (N/2π)·sin(2π/N)·r² / D²  (→ r²/D² for a round well).
double well_ao_with_max_distance(double r, unsigned segments, double d) {
  return segments / (2 * M_PI) * std::sin(2 * M_PI / segments) * r * r / (d * d);
}

TEST(AoMaxDistance, AWellSeesMoreSkyWhenRaysStopShortOfItsMouthByTheAnalyticAmount) {
  const float r = 1.0f, h = 2.0f;
  const unsigned segments = 128;
  const Mesh mesh = scenes::well(r, h, segments);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 16384;
  const double unlimited = ao_at(*tracer, AoRayGenerator(mesh, opt), opt.samples, 0);
  EXPECT_NEAR(unlimited, 0.2, 4 * sigma(0.2, opt.samples) + 1e-3);  // r²/(r²+h²)
  for (const float d : {1.25f, 1.5f, 2.0f}) {
    opt.max_distance = d;
    const double expected = well_ao_with_max_distance(r, segments, d);
    const double ao = ao_at(*tracer, AoRayGenerator(mesh, opt), opt.samples, 0);
    EXPECT_NEAR(ao, expected, 4 * sigma(expected, opt.samples) + 1e-4) << "max distance " << d;
    EXPECT_GT(ao, unlimited + 0.04) << "max distance " << d;  // 0.05 more at d = h, far beyond 4 sigma
  }
}

TEST(AoMaxDistance, RaysShorterThanTheWallsNearestPointHitNothingAtAll) {
  // Every wall point is at least the apothem cos(π/128) = 0.9997 from the bottom centre.
  const Mesh mesh = scenes::well(1.0f, 1.0f, 128);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 1024;
  opt.max_distance = 0.999f;
  EXPECT_EQ(ao_at(*tracer, AoRayGenerator(mesh, opt), opt.samples, 0), 1.0);
}

TEST(AoOptionsRefused, ZeroSamplesAndANonPositiveOrNanMaxDistanceAreInputErrors) {
  const Mesh mesh = scenes::grid_plane(2);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 0;
  EXPECT_THROW(AoRayGenerator(mesh, opt), InputError);
  EXPECT_THROW(ambient_occlusion(*tracer, mesh, opt), InputError);
  opt.samples = 4;
  for (const float d : {0.0f, -1.0f, std::numeric_limits<float>::quiet_NaN()}) {
    opt.max_distance = d;
    EXPECT_THROW(ambient_occlusion(*tracer, mesh, opt), InputError) << "max distance " << d;
  }
}

TEST(AoNormals, FileNormalsAreRequiredForNormalsFileAndAreTheOnesUsed) {
  Mesh mesh = scenes::grid_plane(2);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 8;
  opt.normals = NormalSource::file;
  EXPECT_THROW(ambient_occlusion(*tracer, mesh, opt), InputError);
  // Tilted, unnormalised file normals: used as given, normalised.
  mesh.normals.assign(mesh.positions.size(), Vec3f{0.0f, 3.0f, 4.0f});
  const AoResult res = ambient_occlusion(*tracer, mesh, opt);
  ASSERT_EQ(res.normals.size(), mesh.positions.size());
  for (const Vec3f& n : res.normals) EXPECT_EQ(n, normalize(Vec3f{0.0f, 3.0f, 4.0f}));
  // The default (automatic) takes the file's when there are some; area weighting says +z.
  opt.normals = NormalSource::automatic;
  EXPECT_EQ(ambient_occlusion(*tracer, mesh, opt).normals, res.normals);
  opt.normals = NormalSource::area;
  for (const Vec3f& n : ambient_occlusion(*tracer, mesh, opt).normals) EXPECT_EQ(n, (Vec3f{0, 0, 1}));
}

TEST(AoPerFace, BentNormalsAreOnePerPolygonOfUnitLengthAndLeanOutOfTheBox) {
  const Mesh mesh = scenes::open_box(4);  // quads: 80 polygons, 160 triangles
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 256;
  opt.per_face = true;
  opt.bent_normals = true;
  const AoResult res = ambient_occlusion(*tracer, mesh, opt);
  ASSERT_EQ(res.ao.size(), mesh.polygon_count());
  ASSERT_EQ(res.bent_normals.size(), mesh.polygon_count());
  ASSERT_EQ(res.normals.size(), mesh.polygon_count());
  for (std::size_t p = 0; p < res.ao.size(); ++p) {
    EXPECT_NEAR(length(res.bent_normals[p]), 1.0f, 1e-5f) << "face " << p;
    // The only way out of the box is its open top, so every unoccluded direction climbs, and
    // so does their mean.
    if (res.ao[p] > 0) {
      EXPECT_GT(res.bent_normals[p].z, 0.0f) << "face " << p;
    }
  }
}

TEST(AoProgress, ReportsComeWithTheTotalAndReachIt) {
  const Mesh mesh = scenes::icosphere(2);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 16;
  std::atomic<std::uint64_t> most{0}, total_seen{0};
  std::atomic<int> calls{0};
  opt.progress = [&](std::uint64_t done, std::uint64_t total) {
    ++calls;
    total_seen = total;
    for (std::uint64_t m = most; done > m && !most.compare_exchange_weak(m, done);) {
    }
  };
  const AoResult res = ambient_occlusion(*tracer, mesh, opt);
  EXPECT_GT(calls.load(), 0);
  EXPECT_EQ(total_seen.load(), std::uint64_t(mesh.positions.size()) * opt.samples);
  EXPECT_EQ(most.load(), total_seen.load());
  EXPECT_EQ(res.rays, total_seen.load());
}

}  // namespace
}  // namespace quadvis
