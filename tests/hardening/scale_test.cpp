// Huge and tiny coordinates: AO, closest hits and line of sight are right across the range the
// command line accepts — meshes from 1e-12 across to coordinates of ±1e11 (tools/quadvis/common.hpp,
// check_traceable_scale) — through both trees. (Beyond it, the float products of the watertight
// test overflow or become subnormal: measured while choosing the bounds, closest-hit t turned
// infinite from 1e15, rays escaped a closed sphere at 1e30 and at 3.5e-14 across; those inputs
// are refused, see tests/cli/limits_test.cpp.)

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace quadvis {
namespace {

class Scale : public ::testing::TestWithParam<float> {};

/// AO of `point` from `samples` directions.
double ao_of(const Tracer& tracer, const Mesh& mesh, std::size_t point, unsigned samples) {
  AoOptions opt;
  opt.samples = samples;
  const AoRayGenerator gen(mesh, opt);
  std::vector<Ray> rays(samples);
  std::vector<std::uint8_t> occluded(samples);
  gen.rays(point, rays);
  tracer.occluded(rays, occluded);
  std::size_t open = 0;
  for (const std::uint8_t o : occluded) open += o ? 0 : 1;
  return double(open) / samples;
}

TEST_P(Scale, TheBottomOfAWellSeesTheSkyByItsViewFactor) {
  const float s = GetParam();
  Mesh mesh = scenes::well(1.0f, 1.0f, 64);
  scenes::transform(mesh, s, {0.25f * s, -0.5f * s, 2.0f * s});
  for (const auto& tracer : {std::unique_ptr<Tracer>(Qbvh::build(mesh)), std::unique_ptr<Tracer>(Bvh2::build(mesh))}) {
    const unsigned n = 4096;
    // The 64-gon mouth's exact value (data/README.md); 4 sigma of n independent directions.
    EXPECT_NEAR(ao_of(*tracer, mesh, 0, n), 0.499598, 4 * std::sqrt(0.25 / n)) << tracer->name() << " at scale " << s;
  }
}

TEST_P(Scale, EveryVertexOfAClosedConvexMeshIsFullyOpenAndItsCentreFullyOccluded) {
  const float s = GetParam();
  Mesh mesh = scenes::icosphere(3, 1.0f);
  const Vec3f centre{1.0f * s, 2.0f * s, -1.0f * s};
  scenes::transform(mesh, s, centre);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 64;
  const AoResult r = ambient_occlusion(*tracer, mesh, opt);
  for (std::size_t v = 0; v < r.ao.size(); ++v) ASSERT_EQ(r.ao[v], 1.0f) << "vertex " << v << " at scale " << s;
  std::vector<Ray> rays;
  for (unsigned i = 0; i < 256; ++i) rays.push_back({.origin = centre, .dir = ao_direction({0, 0, 1}, i, 256, 1, 0)});
  std::vector<Hit> hits(rays.size());
  tracer->intersect(rays, hits);
  for (const Hit& h : hits) {
    ASSERT_TRUE(h.hit()) << "a ray from the centre escaped at scale " << s;
    // The inscribed polyhedron lies between 0.98 and 1 radius from the centre (3 levels).
    ASSERT_GT(h.t, 0.98f * s) << "at scale " << s;
    ASSERT_LT(h.t, 1.0001f * s) << "at scale " << s;
  }
}

TEST_P(Scale, ASegmentThroughTheSphereIsBlockedAtItsSurfaceAndOneBesideItIsVisible) {
  const float s = GetParam();
  Mesh mesh = scenes::icosphere(3, 1.0f);
  scenes::transform(mesh, s, {});
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Segment> segments{{{-3 * s, 0.1f * s, 0}, {3 * s, 0.1f * s, 0}},
                                      {{-3 * s, 1.5f * s, 0}, {3 * s, 1.5f * s, 0}}};
  const LosResult r = line_of_sight(*tracer, mesh, segments, {});
  ASSERT_FALSE(r.answers[0].visible) << "at scale " << s;
  EXPECT_NEAR(r.answers[0].distance / s, 3.0f - std::sqrt(1.0f - 0.01f), 0.02f) << "at scale " << s;
  EXPECT_TRUE(r.answers[1].visible) << "at scale " << s;
  EXPECT_GT(r.epsilon, 0.0f) << "at scale " << s;
  EXPECT_LT(r.epsilon, 1e-5f * s) << "at scale " << s;
}

INSTANTIATE_TEST_SUITE_P(HugeAndTiny, Scale,
                         ::testing::Values(1e-12f, 1e-9f, 1e-3f, 1e3f, 1e6f, 1e9f, 2.5e10f),
                         [](const ::testing::TestParamInfo<float>& info) {
                           char name[32];
                           std::snprintf(name, sizeof name, "scale_%g", double(info.param));
                           std::string s = name;
                           for (char& c : s)
                             if (c == '-') c = 'm'; else if (c == '+' || c == '.') c = '_';
                           return s;
                         });

}  // namespace
}  // namespace quadvis
