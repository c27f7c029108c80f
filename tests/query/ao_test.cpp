// Ambient occlusion against analytic answers. Tolerances come from the estimator's variance:
// with N cosine-weighted directions, an estimate of a true value p has standard deviation at
// most sqrt(p(1-p)/N) for independent directions (stratification only lowers it); tests allow
// 4 of those plus the stated model error of the tessellated scene.
#include "support/ao_estimate.hpp"
#include "support/meshes.hpp"
#include "support/real_meshes.hpp"

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>

namespace quadvis {
namespace {

using test::ao_at;
double sigma(double p, unsigned n) { return test::ao_sigma(p, n); }

class AoScale : public ::testing::TestWithParam<float> {};

TEST_P(AoScale, EveryVertexOfAFlatPlaneIsFullyOpen) {
  Mesh mesh = scenes::grid_plane(40, 1.0f);
  scenes::transform(mesh, GetParam(), {0.5f * GetParam(), -0.25f * GetParam(), 3.0f * GetParam()});
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 64;
  const AoResult r = ambient_occlusion(*tracer, mesh, opt);
  ASSERT_EQ(r.ao.size(), mesh.positions.size());
  for (std::size_t v = 0; v < r.ao.size(); ++v) ASSERT_EQ(r.ao[v], 1.0f) << "vertex " << v;
}

TEST_P(AoScale, EveryVertexOfAClosedConvexMeshIsFullyOpen) {
  Mesh mesh = scenes::icosphere(4, 1.0f);
  scenes::transform(mesh, GetParam(), {1.0f * GetParam(), 2.0f * GetParam(), -1.0f * GetParam()});
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 64;
  const AoResult r = ambient_occlusion(*tracer, mesh, opt);
  for (std::size_t v = 0; v < r.ao.size(); ++v) ASSERT_EQ(r.ao[v], 1.0f) << "vertex " << v;
  opt.per_face = true;
  const AoResult f = ambient_occlusion(*tracer, mesh, opt);
  ASSERT_EQ(f.ao.size(), mesh.polygon_count());
  for (std::size_t p = 0; p < f.ao.size(); ++p) ASSERT_EQ(f.ao[p], 1.0f) << "face " << p;
}

INSTANTIATE_TEST_SUITE_P(Scales, AoScale, ::testing::Values(1.0f, 1e-3f, 1e4f));

TEST(Ao, BottomOfAWellSeesTheSkyAsRSquaredOverRSquaredPlusHSquared) {
  for (const auto& [r, h] : {std::pair{1.0f, 1.0f}, {1.0f, 2.0f}, {2.0f, 1.0f}}) {
    const Mesh mesh = scenes::well(r, h, 128);
    const auto tracer = Qbvh::build(mesh);
    AoOptions opt;
    opt.samples = 16384;
    const double ao = ao_at(*tracer, AoRayGenerator(mesh, opt), opt.samples, 0);
    const double expected = double(r) * r / (double(r) * r + double(h) * h);
    // Model error: the 128-gon's area is r²·(64/π)·sin(π/64) ≈ 0.9996 πr².
    EXPECT_NEAR(ao, expected, 4 * sigma(expected, opt.samples) + 1e-3) << "r=" << r << " h=" << h;
  }
}

// The cosine-weighted fraction of the hemisphere (normal +z) where open(wx, wy, wz) holds, by a
// 1000 × 1000 midpoint quadrature through Malley's map: a reference independent of any tracer.
template <class Open>
double cosine_quadrature(Open open) {
  const int n = 1000;
  double sum = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double u1 = (i + 0.5) / n, u2 = (j + 0.5) / n;
      const double r = std::sqrt(u1), phi = 2 * M_PI * u2;
      sum += open(r * std::cos(phi), r * std::sin(phi), std::sqrt(1 - u1)) ? 1 : 0;
    }
  return sum / (double(n) * n);
}

// Floor/wall: from (d, y, 0), the directions that pass the finite wall x = 0, 0 <= y' <= 1, 0 <= z' <= 1.
double floor_wall_reference(double d, double y) {
  return cosine_quadrature([&](double wx, double wy, double wz) {
    if (wx >= 0) return true;
    const double t = d / -wx, hy = y + t * wy, hz = t * wz;
    return !(hy >= 0 && hy <= 1 && hz <= 1);
  });
}

TEST(Ao, FloorBesideAWallMatchesTheViewFactorAndTendsToOneHalfAtTheFoot) {
  const unsigned n = 32;
  const Mesh mesh = scenes::floor_with_wall(n);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 8192;
  opt.normals = NormalSource::area;
  const AoRayGenerator gen(mesh, opt);
  // Floor vertices on the +x side at y = 0.5, at distances 1/32, 2/32, 4/32 from the wall.
  for (int k : {1, 2, 4}) {
    const Vec3f want{float(k) / n, 0.5f, 0.0f};
    std::size_t v = mesh.positions.size();
    for (std::size_t i = 0; i < mesh.positions.size(); ++i)
      if (mesh.positions[i] == want) v = i;
    ASSERT_LT(v, mesh.positions.size()) << "no vertex at d=" << want.x;
    const double expected = floor_wall_reference(want.x, 0.5);
    EXPECT_NEAR(ao_at(*tracer, gen, opt.samples, v), expected, 4 * sigma(expected, opt.samples) + 2e-3)
        << "d=" << want.x;
  }
  // Nearest the wall, close to the limit of one half.
  const double near_foot = floor_wall_reference(1.0 / n, 0.5);
  EXPECT_NEAR(near_foot, 0.5, 0.05);
}

// Open unit box: from a floor point p, a direction is open exactly when its ray leaves through
// the missing top face [0,1]² × {1} (the walls and floor block the rest).
double open_box_reference(double px, double py) {
  return cosine_quadrature([&](double wx, double wy, double wz) {
    const double t = 1.0 / wz, x = px + t * wx, y = py + t * wy;
    return x >= 0 && x <= 1 && y >= 0 && y <= 1;
  });
}

TEST(Ao, OpenBoxFloorSeesTheSkyThroughItsOpeningAndLittleInTheCorner) {
  const unsigned n = 16;
  const Mesh mesh = scenes::open_box(n);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 8192;
  const AoRayGenerator gen(mesh, opt);
  // The floor's centre, a point beside a wall, and the one nearest the inner corner of three
  // faces (in the limit of tall walls that corner would see a quarter of the sky: 0.25).
  for (const Vec3f want : {Vec3f{0.5f, 0.5f, 0.0f}, Vec3f{0.0625f, 0.5f, 0.0f}, Vec3f{0.0625f, 0.0625f, 0.0f}}) {
    std::size_t v = mesh.positions.size();
    for (std::size_t i = 0; i < mesh.positions.size(); ++i)
      if (mesh.positions[i] == want) v = i;
    ASSERT_LT(v, mesh.positions.size());
    const double expected = open_box_reference(want.x, want.y);
    EXPECT_NEAR(ao_at(*tracer, gen, opt.samples, v), expected, 4 * sigma(expected, opt.samples) + 2e-3)
        << want.x << "," << want.y;
  }
}

TEST(Ao, AVertexInsideAClosedMeshIsFullyOccluded) {
  // A closed sphere with a small triangle floating at its centre: every ray from the triangle's
  // vertices hits the sphere.
  Mesh mesh = scenes::icosphere(3, 1.0f);
  const auto base = std::uint32_t(mesh.positions.size());
  mesh.positions.insert(mesh.positions.end(), {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.1f, 0}});
  const std::uint32_t tri[3] = {base, base + 1, base + 2};
  mesh.add_polygon(tri, 3);
  diagnose(mesh);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 256;
  const AoResult r = ambient_occlusion(*tracer, mesh, opt);
  for (std::uint32_t v = base; v < base + 3; ++v) EXPECT_EQ(r.ao[v], 0.0f) << "vertex " << v;
}

TEST(Ao, FewSamplesConvergeToManyWithinTheEstimatorsPredictedError) {
  QUADVIS_REQUIRE_REAL_MESH(path, "cow.off");
  const Mesh mesh = io::read_mesh(path);
  const auto tracer = Qbvh::build(mesh);
  AoOptions few, many;
  few.samples = 64;
  many.samples = 4096;
  many.seed = 99;
  const AoResult a = ambient_occlusion(*tracer, mesh, few);
  const AoResult b = ambient_occlusion(*tracer, mesh, many);
  // Independent directions would give a mean squared error of p(1-p)/64 per vertex (plus the
  // 4096-sample estimate's own, 64 times smaller); the stratified set must do no worse.
  double sq = 0, predicted = 0;
  for (std::size_t v = 0; v < a.ao.size(); ++v) {
    const double d = double(a.ao[v]) - double(b.ao[v]);
    sq += d * d;
    const double p = b.ao[v];
    predicted += p * (1 - p) * (1.0 / 64 + 1.0 / 4096);
  }
  const double rms = std::sqrt(sq / double(a.ao.size())), rms_predicted = std::sqrt(predicted / double(a.ao.size()));
  RecordProperty("rms_x1e6", int(rms * 1e6));
  RecordProperty("rms_predicted_x1e6", int(rms_predicted * 1e6));
  EXPECT_GT(rms, 0.0);  // the two runs are different estimates
  EXPECT_LE(rms, rms_predicted) << "rms " << rms << " predicted " << rms_predicted;
}

TEST(Ao, SameBytesForAnyThreadCountAndOnRerun) {
  const Mesh mesh = scenes::city_block(3);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 32;
  opt.bent_normals = true;
  AoResult one;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = ambient_occlusion(*tracer, mesh, opt);
  }
  const AoResult many = ambient_occlusion(*tracer, mesh, opt);
  const AoResult again = ambient_occlusion(*tracer, mesh, opt);
  EXPECT_EQ(one.ao, many.ao);
  EXPECT_EQ(many.ao, again.ao);
  ASSERT_EQ(one.bent_normals.size(), many.bent_normals.size());
  for (std::size_t i = 0; i < one.bent_normals.size(); ++i) ASSERT_EQ(one.bent_normals[i], many.bent_normals[i]);
  // A different seed gives different estimates somewhere (the seed is used).
  opt.seed = 2;
  EXPECT_NE(ambient_occlusion(*tracer, mesh, opt).ao, one.ao);
}

TEST(Ao, BentNormalPointsAwayFromTheWall) {
  const Mesh mesh = scenes::floor_with_wall(16);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 1024;
  opt.bent_normals = true;
  const AoResult res = ambient_occlusion(*tracer, mesh, opt);
  for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
    const Vec3f p = mesh.positions[v];
    if (p.z != 0.0f || p.x <= 0.0f || p.x > 0.2f || p.y < 0.3f || p.y > 0.7f) continue;
    EXPECT_GT(res.bent_normals[v].x, 0.1f) << "vertex " << v;  // leans away from the wall at x = 0
    EXPECT_NEAR(length(res.bent_normals[v]), 1.0f, 1e-5f);
  }
}

TEST(Ao, DirectionsAreCosineDistributedInTheHemisphere) {
  // Mean of cos(theta) under a cosine-weighted density is 2/3; all directions above the plane.
  const Vec3f n = normalize(Vec3f{0.3f, -0.5f, 0.8f});
  const unsigned samples = 4096;
  double mean_cos = 0;
  for (unsigned i = 0; i < samples; ++i) {
    const Vec3f d = ao_direction(n, i, samples, 5, 17);
    ASSERT_GT(dot(d, n), 0.0f);
    ASSERT_NEAR(length(d), 1.0f, 1e-5f);
    mean_cos += dot(d, n);
  }
  EXPECT_NEAR(mean_cos / samples, 2.0 / 3.0, 2e-3);
}

}  // namespace
}  // namespace quadvis
