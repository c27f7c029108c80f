// The quad-BVH kernels' traversal paths that the default build does not reach: leaves of
// several Tri4 blocks (max_leaf_size > 4), one-triangle leaves, and rays leaving a vertex
// (the skip rule on every block around the origin) — each ISA against brute force, and the
// ISAs against each other bit for bit (t, u, v, triangle).
#include "support/brute_force.hpp"
#include "support/meshes.hpp"
#include "support/rays.hpp"

#include <quadvis/bvh.hpp>

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <vector>

namespace quadvis {
namespace {

class QbvhKernels : public ::testing::TestWithParam<unsigned> {};

TEST_P(QbvhKernels, EveryLeafSizeAndIsaMatchesBruteForceAndEachOtherBitForBit) {
  const Mesh mesh = test::random_soup(600, 11);
  std::vector<Ray> rays = test::random_rays(mesh, 4000, 5);
  const std::vector<Ray> from_vertices = test::rays_from_vertices(mesh, 4, 9);
  rays.insert(rays.end(), from_vertices.begin(), from_vertices.end());

  const test::BruteForceTracer brute(mesh);
  std::vector<std::uint8_t> occ_ref(rays.size());
  std::vector<Hit> hit_ref(rays.size());
  brute.occluded(rays, occ_ref);
  brute.intersect(rays, hit_ref);
  std::size_t hits = 0;
  for (const Hit& h : hit_ref) hits += h.hit();
  ASSERT_GT(hits, rays.size() / 10) << "the ray set should hit often enough to test something";

  BuildOptions options;
  options.max_leaf_size = GetParam();
  std::vector<std::vector<Hit>> per_isa;
  for (Isa isa : available_isas()) {
    const auto bvh = Qbvh::build(mesh, options, isa);
    std::vector<std::uint8_t> occ(rays.size());
    std::vector<Hit> hit(rays.size());
    bvh->occluded(rays, occ);
    bvh->intersect(rays, hit);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_EQ(occ[i], occ_ref[i]) << bvh->name() << " leaf size " << GetParam() << " ray " << i;
      ASSERT_EQ(hit[i].triangle, hit_ref[i].triangle) << bvh->name() << " leaf size " << GetParam() << " ray " << i;
      if (hit[i].hit()) {
        ASSERT_EQ(hit[i].t, hit_ref[i].t) << bvh->name() << " ray " << i;
      }
    }
    per_isa.push_back(std::move(hit));
  }
  for (std::size_t k = 1; k < per_isa.size(); ++k)
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const Hit &a = per_isa[0][i], &b = per_isa[k][i];
      ASSERT_EQ(a.triangle, b.triangle) << "ray " << i;
      ASSERT_EQ(std::bit_cast<std::uint32_t>(a.t), std::bit_cast<std::uint32_t>(b.t)) << "ray " << i;
      ASSERT_EQ(std::bit_cast<std::uint32_t>(a.u), std::bit_cast<std::uint32_t>(b.u)) << "ray " << i;
      ASSERT_EQ(std::bit_cast<std::uint32_t>(a.v), std::bit_cast<std::uint32_t>(b.v)) << "ray " << i;
    }
}

INSTANTIATE_TEST_SUITE_P(LeafSizes, QbvhKernels, ::testing::Values(1u, 4u, 7u, 16u));

}  // namespace
}  // namespace quadvis
