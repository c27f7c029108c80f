// Line of sight against scenes with known answers: walls, a window, a sphere; the ε window at
// both ends; endpoints on the surface; all pairs against the pairwise answers; determinism.
#include "los_fixtures.hpp"
#include "support/run.hpp"
#include "support/tracers.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <bit>
#include <cmath>
#include <string>
#include <vector>

namespace quadvis {
namespace {

LosAnswer answer(const Mesh& mesh, Segment s, std::optional<float> epsilon = std::nullopt) {
  const auto tracer = Qbvh::build(mesh);
  LosOptions opt;
  opt.epsilon = epsilon;
  const LosResult r = line_of_sight(*tracer, mesh, std::span<const Segment>(&s, 1), opt);
  return r.answers.at(0);
}

bool incident(const Mesh& mesh, std::uint32_t triangle, std::uint32_t vertex) {
  const Triangle& t = mesh.triangles.at(triangle);
  return t[0] == vertex || t[1] == vertex || t[2] == vertex;
}

TEST(Los, AWallBetweenTwoPointsBlocksAtTheExactDistance) {
  const Mesh mesh = test::wall();
  const LosAnswer a = answer(mesh, {{-2, 0.3f, 0.2f}, {3, 0.3f, 0.2f}});
  EXPECT_FALSE(a.visible);
  EXPECT_NEAR(a.distance, 2.0f, 1e-6f);
  EXPECT_NEAR(a.point.x, 0.0f, 1e-6f);
  EXPECT_NEAR(a.point.y, 0.3f, 1e-6f);
  EXPECT_NEAR(a.point.z, 0.2f, 1e-6f);
  EXPECT_EQ(a.triangle, 0u);  // z < y: the first triangle
  const LosAnswer back = answer(mesh, {{3, -0.5f, 0.7f}, {-2, -0.5f, 0.7f}});
  EXPECT_FALSE(back.visible);
  EXPECT_NEAR(back.distance, 3.0f, 1e-6f);
  EXPECT_EQ(back.triangle, 1u);
  // Beside the wall, over it, and stopping short of it: visible, with no hit reported.
  for (const Segment s : {Segment{{-2, 1.5f, 0}, {3, 1.5f, 0}}, Segment{{-2, 0, 1.01f}, {3, 0, 1.01f}},
                          Segment{{-2, 0, 0}, {-0.5f, 0, 0}}}) {
    const LosAnswer v = answer(mesh, s);
    EXPECT_TRUE(v.visible);
    EXPECT_TRUE(std::isnan(v.distance));
    EXPECT_EQ(v.triangle, kInvalid);
  }
}

TEST(Los, AWindowInAWallLetsTheSightLineThroughAndBlocksBesideIt) {
  const Mesh mesh = test::wall_with_window();
  EXPECT_TRUE(answer(mesh, {{-1, 1.5f, 1.5f}, {1, 1.5f, 1.5f}}).visible);
  EXPECT_TRUE(answer(mesh, {{-1, 1.01f, 1.99f}, {1, 1.99f, 1.01f}}).visible);  // diagonally, close to the frame
  const LosAnswer beside = answer(mesh, {{-1, 0.5f, 1.5f}, {1, 0.5f, 1.5f}});
  EXPECT_FALSE(beside.visible);
  EXPECT_NEAR(beside.distance, 1.0f, 1e-6f);
  const LosAnswer below = answer(mesh, {{-1, 1.5f, 0.99f}, {3, 1.5f, 0.99f}});
  EXPECT_FALSE(below.visible);
  EXPECT_NEAR(below.distance, 1.0f, 1e-6f);
  EXPECT_NEAR(below.point.z, 0.99f, 1e-6f);
}

TEST(Los, ASegmentThroughTheSphereIsBlockedAtItsSurfaceAndOneBesideItIsVisible) {
  const Mesh mesh = scenes::icosphere(4, 1.0f);
  const auto tracer = Qbvh::build(mesh);
  std::vector<Segment> s;
  // Aimed at vertex 0 from outside: the first hit is that vertex, 2|v| from the start.
  const Vec3f v = mesh.positions[0];
  s.push_back({v * 3.0f, v * -3.0f});
  s.push_back({{-3, 0.1f, 0.2f}, {3, 0.1f, 0.2f}});
  s.push_back({{-3, 1.5f, 0}, {3, 1.5f, 0}});
  s.push_back({{-3, 0, 1.001f}, {3, 0, 1.001f}});  // passes just over the unit sphere
  const LosResult r = line_of_sight(*tracer, mesh, s, {});
  ASSERT_EQ(r.answers.size(), 4u);
  EXPECT_EQ(r.traced, 4u);
  EXPECT_EQ(r.visible, 2u);
  EXPECT_FALSE(r.answers[0].visible);
  EXPECT_NEAR(r.answers[0].distance, 2.0f * length(v), 1e-5f);
  EXPECT_TRUE(incident(mesh, r.answers[0].triangle, 0));
  EXPECT_NEAR(length(r.answers[0].point - v), 0.0f, 1e-5f);
  // The exact unit sphere is hit 3 - sqrt(0.95) along; the tessellation lies within 0.1% inside it.
  const LosAnswer& b = r.answers[1];
  EXPECT_FALSE(b.visible);
  EXPECT_GE(b.distance, 3.0f - std::sqrt(0.95f) - 1e-6f);
  EXPECT_LE(b.distance, 3.0f - std::sqrt(0.95f) + 2e-3f);
  EXPECT_GE(length(b.point), 0.999f);
  // The hit point lies in the plane of the reported triangle.
  const Triangle& t = mesh.triangles[b.triangle];
  const Vec3f n = normalize(cross(mesh.positions[t[1]] - mesh.positions[t[0]], mesh.positions[t[2]] - mesh.positions[t[0]]));
  EXPECT_NEAR(dot(n, b.point - mesh.positions[t[0]]), 0.0f, 1e-6f);
  EXPECT_TRUE(r.answers[2].visible);
  EXPECT_TRUE(r.answers[3].visible);
}

class LosScale : public ::testing::TestWithParam<float> {};

// Ends exactly at a vertex, inside a triangle, on an edge: never blocked by the surface they lie on
// (at every scale, with the default ε), but blocked by the far side of the sphere.
TEST_P(LosScale, EndpointsOnTheSurfaceAreNotBlockedByTheTrianglesTheyLieOn) {
  const float scale = GetParam();
  const Vec3f offset{0.5f * scale, -2.0f * scale, 1.0f * scale};
  Mesh mesh = scenes::icosphere(4, 1.0f);
  scenes::transform(mesh, scale, offset);
  const auto tracer = Qbvh::build(mesh);
  std::vector<Segment> out, through;  // expected visible / blocked at the far side
  const auto add = [&](Vec3f on_surface, Vec3f outward) {
    out.push_back({on_surface, on_surface + outward * (2.0f * scale)});
    out.push_back({on_surface + outward * (2.0f * scale), on_surface});
    through.push_back({on_surface, on_surface - outward * (3.0f * scale)});
  };
  for (const Vec3f& p : mesh.positions) add(p, normalize(p - offset));
  for (const Triangle& t : mesh.triangles) {
    const Vec3d c = (to_double(mesh.positions[t[0]]) + to_double(mesh.positions[t[1]]) + to_double(mesh.positions[t[2]])) *
                    (1.0 / 3.0);
    const Vec3f centroid{float(c.x), float(c.y), float(c.z)};
    add(centroid, normalize(centroid - offset));
    const Vec3f mid = (mesh.positions[t[0]] + mesh.positions[t[1]]) * 0.5f;  // each edge, from one side or both
    add(mid, normalize(mid - offset));
  }
  const LosResult o = line_of_sight(*tracer, mesh, out, {});
  for (std::size_t i = 0; i < out.size(); ++i) ASSERT_TRUE(o.answers[i].visible) << "segment " << i;
  const LosResult b = line_of_sight(*tracer, mesh, through, {});
  for (std::size_t i = 0; i < through.size(); ++i) {
    ASSERT_FALSE(b.answers[i].visible) << "segment " << i;
    // The far side, not the start: the chord through the centre is 2 radii long, less the
    // tessellation's depth inside the unit sphere at both ends (up to 0.0015 each at 4 levels).
    ASSERT_NEAR(b.answers[i].distance, 2.0f * scale, 3e-3f * scale) << "segment " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Scales, LosScale, ::testing::Values(1.0f, 1e-3f, 1e4f));

TEST(Los, HitsWithinEpsilonOfEitherEndAreIgnored) {
  const Mesh mesh = test::wall();
  const float eps = 0.01f;
  EXPECT_TRUE(answer(mesh, {{-2, 0, 0}, {0.005f, 0, 0}}, eps).visible);    // wall 0.005 before the end
  EXPECT_TRUE(answer(mesh, {{-0.005f, 0, 0}, {2, 0, 0}}, eps).visible);    // 0.005 after the start
  const LosAnswer end = answer(mesh, {{-2, 0, 0}, {0.02f, 0, 0}}, eps);
  EXPECT_FALSE(end.visible);
  EXPECT_NEAR(end.distance, 2.0f, 1e-6f);
  const LosAnswer start = answer(mesh, {{-0.02f, 0, 0}, {2, 0, 0}}, eps);
  EXPECT_FALSE(start.visible);
  EXPECT_NEAR(start.distance, 0.02f, 1e-6f);
  // A start on the wall: blocked by it at t = 0 without a window, visible with the default one.
  const LosAnswer touching = answer(mesh, {{0, 0.3f, 0.2f}, {2, 0.3f, 0.2f}}, 0.0f);
  EXPECT_FALSE(touching.visible);
  EXPECT_EQ(touching.distance, 0.0f);
  EXPECT_TRUE(answer(mesh, {{0, 0.3f, 0.2f}, {2, 0.3f, 0.2f}}).visible);
}

TEST(Los, ZeroLengthAndShorterThanTwoEpsilonSegmentsAreVisibleByDefinition) {
  const Mesh mesh = test::wall();
  const auto tracer = Qbvh::build(mesh);
  LosOptions opt;
  opt.epsilon = 0.01f;
  const std::vector<Segment> s{{{0, 0, 0}, {0, 0, 0}},          // zero length, on the wall
                               {{-2, 0, 0}, {-2, 0, 0}},        // zero length, in the open
                               {{-0.009f, 0, 0}, {0.009f, 0, 0}},  // 0.018 < 2ε, across the wall
                               {{-0.011f, 0, 0}, {0.011f, 0, 0}}};  // 0.022 > 2ε: the wall, 0.011 from each end, blocks
  const LosResult r = line_of_sight(*tracer, mesh, s, opt);
  EXPECT_EQ(r.traced, 1u);
  EXPECT_EQ(r.visible, 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_TRUE(r.answers[i].visible) << i;
  EXPECT_FALSE(r.answers[3].visible);
  EXPECT_NEAR(r.answers[3].distance, 0.011f, 1e-7f);
  EXPECT_FALSE(segment_rays(s[0], 0.0f).has_value());  // zero length, even with no window
  EXPECT_FALSE(segment_rays(s[2], 0.01f).has_value());
  const std::optional<SegmentRays> rays = segment_rays(s[3], 0.01f);
  ASSERT_TRUE(rays.has_value());
  for (const Ray& ray : {rays->from_start, rays->from_end}) {
    EXPECT_NEAR(ray.tnear, 0.01 / 0.022, 1e-6);
    EXPECT_EQ(ray.tfar, 0.5f + kHalfOverlap);
  }
  EXPECT_EQ(rays->from_start.origin, s[3].from);
  EXPECT_EQ(rays->from_start.dir, (Vec3f{0.022f, 0, 0}));
  EXPECT_EQ(rays->from_end.origin, s[3].to);
  EXPECT_EQ(rays->from_end.dir, (Vec3f{-0.022f, 0, 0}));
}

// With one ray from `from`, t at `to` is rounded to about ulp(L): beyond a few diagonals that
// exceeds ε and a target on the surface is blocked by its own triangle. Both ends are ray origins.
TEST(Los, EndpointsOnTheSurfaceStayUnblockedWhenTheOtherEndIsFarAway) {
  const Mesh mesh = scenes::icosphere(4, 1.0f);
  const auto tracer = Qbvh::build(mesh);
  for (const float far : {30.0f, 1000.0f, 1e5f}) {
    std::vector<Segment> to_surface, through;
    for (const Vec3f& v : mesh.positions) {
      to_surface.push_back({v * far, v});
      to_surface.push_back({v, v * far});
      through.push_back({v * far, v * -far});
    }
    const LosResult r = line_of_sight(*tracer, mesh, to_surface, {});
    EXPECT_EQ(r.visible, to_surface.size()) << "far " << far;
    const LosResult b = line_of_sight(*tracer, mesh, through, {});
    EXPECT_EQ(b.visible, 0u) << "far " << far;
    for (std::size_t i = 0; i < through.size(); ++i)
      ASSERT_NEAR(b.answers[i].distance, (far - 1.0f) * length(mesh.positions[i]), 2e-6f * far) << far << " " << i;
  }
}

TEST(Los, ABlockerInTheFarHalfIsFoundClosestToTheStart) {
  // Two walls in the half nearer `to`: the answer is the one nearer `from`, though the ray from
  // `to` meets the other first.
  Mesh mesh = test::make_mesh({{6, -1, -1}, {6, 1, -1}, {6, 1, 1}, {8, -1, -1}, {8, 1, -1}, {8, 1, 1}},
                              {{0, 1, 2}, {3, 4, 5}});
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Segment> s{{{0, 0.5f, -0.5f}, {10, 0.5f, -0.5f}}, {{10, 0.5f, -0.5f}, {0, 0.5f, -0.5f}}};
  const LosResult r = line_of_sight(*tracer, mesh, s, {});
  EXPECT_EQ(r.answers[0].triangle, 0u);
  EXPECT_NEAR(r.answers[0].distance, 6.0f, 1e-5f);
  EXPECT_EQ(r.answers[1].triangle, 1u);
  EXPECT_NEAR(r.answers[1].distance, 2.0f, 1e-5f);
  EXPECT_EQ(r.rays, 4u);  // the first: both halves and the third ray; the second: its first half
}

TEST(Los, EpsilonDefaultsToAMillionthOfTheDiagonalAndMustBeFiniteAndNonNegative) {
  const Mesh mesh = scenes::icosphere(2, 3.0f);
  EXPECT_FLOAT_EQ(default_epsilon(mesh), 1e-6f * bounds(mesh).diagonal());
  EXPECT_FLOAT_EQ(resolve_epsilon(std::nullopt, mesh), 1e-6f * bounds(mesh).diagonal());
  EXPECT_EQ(resolve_epsilon(0.25f, mesh), 0.25f);
  EXPECT_EQ(resolve_epsilon(0.0f, mesh), 0.0f);
  const auto message = [](float e) -> std::string {
    try {
      check_epsilon(e);
    } catch (const InputError& x) {
      return x.what();
    }
    return "";
  };
  EXPECT_EQ(message(-1.0f), "--epsilon must be a finite number >= 0, got -1");
  EXPECT_EQ(message(NAN), "--epsilon must be a finite number >= 0, got nan");
  EXPECT_EQ(message(INFINITY), "--epsilon must be a finite number >= 0, got inf");
  EXPECT_EQ(message(1e-3f), "");
}

TEST(Los, SegmentsWhoseLengthOverflowsFloatAreNotTraceable) {
  EXPECT_TRUE(segment_is_traceable({{-1e30f, 0, 0}, {1e30f, 0, 0}}));
  EXPECT_FALSE(segment_is_traceable({{-3e38f, 0, 0}, {3e38f, 0, 0}}));
}

bool same(const LosAnswer& a, const LosAnswer& b) {
  return a.visible == b.visible && a.triangle == b.triangle &&
         std::bit_cast<std::uint32_t>(a.distance) == std::bit_cast<std::uint32_t>(b.distance) && a.point == b.point;
}

TEST(Los, SameAnswersForOneAndTwoThreadsAndForEveryTracer) {
  const Mesh mesh = io::read_mesh(test::data_file("city_block.off"));
  const std::vector<Segment> s = test::random_segments(mesh, 30000, 7);
  const auto qbvh = Qbvh::build(mesh);
  LosResult one, two;
  {
    const tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = line_of_sight(*qbvh, mesh, s, {});
  }
  {
    const tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = line_of_sight(*qbvh, mesh, s, {});
  }
  ASSERT_EQ(one.visible, two.visible);
  EXPECT_GT(one.visible, 3000u);   // the scene has both answers in number
  EXPECT_LT(one.visible, 27000u);
  for (std::size_t i = 0; i < s.size(); ++i) ASSERT_TRUE(same(one.answers[i], two.answers[i])) << "segment " << i;
  for (const std::string& name : test::tracer_names()) {
    const auto tracer = test::make_tracer(name, mesh);
    const LosResult r = line_of_sight(*tracer, mesh, s, {});
    for (std::size_t i = 0; i < s.size(); ++i) ASSERT_TRUE(same(one.answers[i], r.answers[i])) << name << " segment " << i;
  }
}

// ------------------------------------------------------------------------------ all pairs

TEST(LosAllPairs, CountsAndRowsEqualThePairwiseAnswersForAnyBlockSize) {
  const Mesh mesh = io::read_mesh(test::data_file("city_block.off"));
  const auto tracer = Qbvh::build(mesh);
  // Observers from street level to above the roofs, targets on and between the boxes.
  std::vector<Vec3f> observers = test::random_points(37, {0, 0, 0.1f}, {10, 10, 8}, 3);
  const std::vector<Vec3f> targets = test::random_points(53, {0, 0, 0}, {10, 10, 5}, 4);
  observers.push_back(targets[5]);  // an observer at a target: zero length, visible
  std::vector<Segment> pairs;
  for (const Vec3f& o : observers)
    for (const Vec3f& t : targets) pairs.push_back({o, t});
  const LosResult pairwise = line_of_sight(*tracer, mesh, pairs, {});
  std::vector<std::int32_t> sees(observers.size(), 0), seen_by(targets.size(), 0);
  for (std::size_t o = 0; o < observers.size(); ++o)
    for (std::size_t t = 0; t < targets.size(); ++t) {
      const bool v = pairwise.answers[o * targets.size() + t].visible;
      sees[o] += v;
      seen_by[t] += v;
    }
  EXPECT_TRUE(pairwise.answers[(observers.size() - 1) * targets.size() + 5].visible);
  EXPECT_GT(pairwise.visible, pairs.size() / 10);
  EXPECT_LT(pairwise.visible, pairs.size() * 9 / 10);

  for (const std::size_t budget : {std::size_t(1), std::size_t(60), std::size_t(1000), LosOptions{}.max_pairs_in_memory}) {
    LosOptions opt;
    opt.max_pairs_in_memory = budget;
    std::size_t next_row = 0;
    const AllPairsResult r =
        all_pairs_line_of_sight(*tracer, mesh, observers, targets, opt, [&](std::size_t o, std::span<const std::uint8_t> row) {
          ASSERT_EQ(o, next_row++);
          ASSERT_EQ(row.size(), targets.size());
          for (std::size_t t = 0; t < targets.size(); ++t)
            ASSERT_EQ(row[t] != 0, pairwise.answers[o * targets.size() + t].visible) << "budget " << budget << " " << o << "," << t;
        });
    EXPECT_EQ(next_row, observers.size());
    EXPECT_EQ(r.pairs, pairs.size());
    EXPECT_EQ(r.visible, pairwise.visible);
    EXPECT_EQ(r.traced, pairwise.traced);
    EXPECT_EQ(r.sees, sees);
    EXPECT_EQ(r.seen_by, seen_by);
  }
}

TEST(LosAllPairs, NoObserversOrNoTargetsMeansNoPairsAndNoRows) {
  const Mesh mesh = test::wall();
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> some{{-1, 0, 0}, {1, 0, 0}};
  int rows = 0;
  const auto count = [&](std::size_t, std::span<const std::uint8_t>) { ++rows; };
  const AllPairsResult a = all_pairs_line_of_sight(*tracer, mesh, {}, some, {}, count);
  EXPECT_EQ(a.pairs, 0u);
  EXPECT_EQ(a.seen_by, (std::vector<std::int32_t>{0, 0}));
  const AllPairsResult b = all_pairs_line_of_sight(*tracer, mesh, some, some, {}, count);
  EXPECT_EQ(rows, 2);
  EXPECT_EQ(b.sees, (std::vector<std::int32_t>{1, 1}));  // each sees itself only: the wall is between
  EXPECT_EQ(b.traced, 2u);
}

}  // namespace
}  // namespace quadvis
