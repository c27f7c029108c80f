// Line of sight through the quad-BVH against the brute-force oracle (every triangle, the same
// watertight test and tie rule): identical visible flags, hit triangles and distances, segment
// by segment, on 100,000 segments per mesh, a third of them ending exactly on the surface.
#include "los_fixtures.hpp"
#include "support/brute_force.hpp"
#include "support/real_meshes.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <bit>
#include <string>

namespace quadvis {
namespace {

constexpr std::size_t kSegments = 100000;

void expect_same_as_brute_force(const Mesh& mesh, std::uint64_t seed) {
  const std::vector<Segment> s = test::random_segments(mesh, kSegments, seed);
  const auto qbvh = Qbvh::build(mesh);
  const test::BruteForceTracer oracle(mesh);
  const LosResult got = line_of_sight(*qbvh, mesh, s, {});
  const LosResult want = line_of_sight(oracle, mesh, s, {});
  std::size_t differ = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const LosAnswer &g = got.answers[i], &w = want.answers[i];
    const bool same = g.visible == w.visible && g.triangle == w.triangle &&
                      std::bit_cast<std::uint32_t>(g.distance) == std::bit_cast<std::uint32_t>(w.distance);
    if (!same && ++differ <= 5)
      ADD_FAILURE() << "segment " << i << ": qbvh visible=" << g.visible << " triangle=" << g.triangle << " distance="
                    << g.distance << ", brute force visible=" << w.visible << " triangle=" << w.triangle
                    << " distance=" << w.distance;
  }
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(got.visible, want.visible);
  // Both answers occur often enough for the comparison to mean something.
  EXPECT_GT(want.visible, kSegments / 20);
  EXPECT_LT(want.visible, kSegments * 19 / 20);
}

TEST(LosOracle, TorusMatchesBruteForce) { expect_same_as_brute_force(scenes::torus(1.0f, 0.25f, 32, 16), 11); }
TEST(LosOracle, CityBlockMatchesBruteForce) { expect_same_as_brute_force(scenes::city_block(2, 10.0f, 12), 12); }
TEST(LosOracle, TriangleSoupMatchesBruteForce) { expect_same_as_brute_force(test::random_soup(1000, 5), 13); }
TEST(LosOracle, OpenBoxMatchesBruteForce) { expect_same_as_brute_force(scenes::open_box(8), 14); }

TEST(LosOracle, RealMeshMatchesBruteForce) {
  QUADVIS_REQUIRE_REAL_MESH(path, "elephant.off");
  expect_same_as_brute_force(io::read_mesh(path), 15);
}

}  // namespace
}  // namespace quadvis
