// Qbvh::count_occluded / count_intersect: the counting copy of the single-ray loop (4-wide, or the
// avx2 path's 8-wide) gives the timed kernels' answers bit for bit, and counts exactly the work the
// loop does on scenes whose trees are known (node visits, block tests, candidate lanes derived
// from traverse.hpp's loop).
#include "support/meshes.hpp"
#include "support/rays.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadvis {
namespace {

struct Counted {
  TraversalCounts any, closest;
  std::uint8_t occluded = 0;
  Hit hit;
};

// One ray through both counting entry points.
Counted count(const Qbvh& bvh, const Ray& ray) {
  Counted c;
  const std::vector<Ray> rays{ray};
  std::vector<std::uint8_t> occ(1);
  std::vector<Hit> hit(1);
  c.any = bvh.count_occluded(rays, occ);
  c.closest = bvh.count_intersect(rays, hit);
  c.occluded = occ[0];
  c.hit = hit[0];
  return c;
}

Ray down_from(float x, float y, float z) {
  Ray r;
  r.origin = {x, y, z};
  r.dir = {0, 0, -1};
  return r;
}

void expect_counts(const TraversalCounts& c, std::uint64_t nodes, std::uint64_t blocks, std::uint64_t candidates,
                   const std::string& what) {
  EXPECT_EQ(c.rays, 1u) << what;
  EXPECT_EQ(c.nodes, nodes) << what << ": nodes";
  EXPECT_EQ(c.blocks, blocks) << what << ": blocks";
  EXPECT_EQ(c.candidates, candidates) << what << ": candidates";
}

class TraversalCountsAnswers : public ::testing::TestWithParam<unsigned> {};

TEST_P(TraversalCountsAnswers, CountingPassGivesTheKernelsAnswersBitForBitOnEveryIsa) {
  const std::vector<std::pair<std::string, Mesh>> meshes = {
      {"random_soup", test::random_soup(700, 21)},
      {"icosphere", scenes::icosphere(3)},
      {"torus", scenes::torus(1.0f, 0.3f, 40, 20)},
  };
  BuildOptions options;
  options.max_leaf_size = GetParam();
  for (const auto& [name, mesh] : meshes) {
    std::vector<Ray> rays = test::random_rays(mesh, 3000, 17);
    const std::vector<Ray> from_vertices = test::rays_from_vertices(mesh, 3, 23);
    rays.insert(rays.end(), from_vertices.begin(), from_vertices.end());
    Ray invalid;  // a zero direction: no node is visited
    invalid.dir = {0, 0, 0};
    rays.push_back(invalid);
    for (Isa isa : available_isas()) {
      const auto bvh = Qbvh::build(mesh, options, isa);
      const std::string what = name + " " + bvh->name() + " leaf size " + std::to_string(GetParam());
      std::vector<std::uint8_t> occ(rays.size()), occ_counted(rays.size(), 7);
      std::vector<Hit> hit(rays.size()), hit_counted(rays.size());
      bvh->occluded(rays, occ);
      bvh->intersect(rays, hit);
      const TraversalCounts any = bvh->count_occluded(rays, occ_counted);
      const TraversalCounts closest = bvh->count_intersect(rays, hit_counted);
      std::size_t occluded = 0, hits = 0;
      for (std::size_t i = 0; i < rays.size(); ++i) {
        ASSERT_EQ(occ_counted[i], occ[i]) << what << " ray " << i;
        ASSERT_EQ(hit_counted[i].triangle, hit[i].triangle) << what << " ray " << i;
        ASSERT_EQ(std::bit_cast<std::uint32_t>(hit_counted[i].t), std::bit_cast<std::uint32_t>(hit[i].t)) << what << " ray " << i;
        ASSERT_EQ(std::bit_cast<std::uint32_t>(hit_counted[i].u), std::bit_cast<std::uint32_t>(hit[i].u)) << what << " ray " << i;
        ASSERT_EQ(std::bit_cast<std::uint32_t>(hit_counted[i].v), std::bit_cast<std::uint32_t>(hit[i].v)) << what << " ray " << i;
        occluded += occ[i];
        hits += hit[i].hit();
      }
      ASSERT_GT(occluded, rays.size() / 10) << what << ": the rays should hit often enough to test something";
      ASSERT_LT(occluded, rays.size()) << what;
      EXPECT_EQ(any.node_width, isa == Isa::avx2 ? 8u : 4u) << what;
      EXPECT_EQ(closest.node_width, any.node_width) << what;
      EXPECT_EQ(any.rays, rays.size()) << what;
      EXPECT_EQ(closest.rays, rays.size()) << what;
      EXPECT_EQ(any.hits, occluded) << what;
      EXPECT_EQ(closest.hits, hits) << what;
      // Every valid ray tests the root; a hit needs a block with a candidate lane.
      EXPECT_GE(any.nodes, rays.size() - 1) << what;
      EXPECT_GE(any.candidates, any.hits) << what;
      EXPECT_GE(closest.candidates, closest.hits) << what;
      EXPECT_GE(any.blocks, any.hits) << what;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(LeafSizes, TraversalCountsAnswers, ::testing::Values(1u, 4u, 8u));

// One triangle: the builder's tree is a root (node 0) with one leaf slot of one Tri4 block whose
// four lanes are the same triangle (the unused lanes repeat the first, wide_node.hpp). The loop
// always starts with the root's slab test (1 node, whatever the ray) and tests the leaf's block
// only if the slab test hits its box (1 block). Candidates are the lanes past the float sign test
// and the skip rule: a ray through the triangle passes the sign test in all four (duplicate)
// lanes, so 4, for any hit as for closest hit; one through the box but outside the triangle 0.
TEST(TraversalCounts, OneTriangleCountsTheRootTheBlockAndItsFourLanes) {
  const Mesh mesh = test::make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}});
  const auto bvh = Qbvh::build(mesh);
  ASSERT_EQ(bvh->stats().inner_nodes, 1u);
  ASSERT_EQ(bvh->stats().leaves, 1u);

  const Counted hit = count(*bvh, down_from(0.25f, 0.25f, 1.0f));
  EXPECT_EQ(hit.occluded, 1);
  EXPECT_EQ(hit.hit.triangle, 0u);
  EXPECT_EQ(hit.any.hits, 1u);
  EXPECT_EQ(hit.closest.hits, 1u);
  expect_counts(hit.any, 1, 1, 4, "hit, any");
  expect_counts(hit.closest, 1, 1, 4, "hit, closest");

  // In the box (x, y in [0,1], z = 0) but past the hypotenuse: the block is tested, no lane
  // passes the sign test.
  const Counted in_box = count(*bvh, down_from(0.9f, 0.9f, 1.0f));
  EXPECT_EQ(in_box.occluded, 0);
  EXPECT_FALSE(in_box.hit.hit());
  expect_counts(in_box.any, 1, 1, 0, "in the box, any");
  expect_counts(in_box.closest, 1, 1, 0, "in the box, closest");

  // Missing the root's only box: the root's slab test, nothing else.
  const Counted miss = count(*bvh, down_from(5.0f, 5.0f, 1.0f));
  EXPECT_EQ(miss.occluded, 0);
  EXPECT_EQ(miss.any.hits, 0u);
  expect_counts(miss.any, 1, 0, 0, "miss, any");
  expect_counts(miss.closest, 1, 0, 0, "miss, closest");

  // Aimed at the triangle but ending before it (t = 1): tfar culls the box at the root.
  Ray short_ray = down_from(0.25f, 0.25f, 1.0f);
  short_ray.tfar = 0.5f;
  const Counted short_counts = count(*bvh, short_ray);
  EXPECT_EQ(short_counts.occluded, 0);
  expect_counts(short_counts.any, 1, 0, 0, "short, any");
  expect_counts(short_counts.closest, 1, 0, 0, "short, closest");

  // Through the triangle, which the skip rule excludes (by id, and by a corner's position): the
  // block is tested and its four lanes pass the sign test, but none survives the skip rule.
  Ray skip_id = down_from(0.25f, 0.25f, 1.0f);
  skip_id.skip_triangle = 0;
  Ray skip_vertex = down_from(0.25f, 0.25f, 1.0f);
  skip_vertex.skip_vertex = 1;
  for (const Ray& r : {skip_id, skip_vertex}) {
    const Counted skipped = count(*bvh, r);
    EXPECT_EQ(skipped.occluded, 0);
    EXPECT_FALSE(skipped.hit.hit());
    expect_counts(skipped.any, 1, 1, 0, "skipped, any");
    expect_counts(skipped.closest, 1, 1, 0, "skipped, closest");
  }

  // A zero direction is not traced at all (trace: !r.w.valid).
  Ray zero;
  zero.dir = {0, 0, 0};
  expect_counts(count(*bvh, zero).any, 0, 0, 0, "zero direction");
}

// Two triangles 100 apart along x, one per leaf (max_leaf_size 1): the root has two leaf slots,
// each box flat at z = 0. A vertical ray through one triangle misses the other's box: 1 node
// (the root), 1 block (its own leaf; the other's is never tested), 4 candidate lanes.
TEST(TraversalCounts, ARayMissingOneLeafBoxDoesNotTestItsBlock) {
  const Mesh mesh = test::make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {100, 0, 0}, {101, 0, 0}, {100, 1, 0}},
                                    {{0, 1, 2}, {3, 4, 5}});
  BuildOptions options;
  options.max_leaf_size = 1;
  const auto bvh = Qbvh::build(mesh, options);
  ASSERT_EQ(bvh->stats().inner_nodes, 1u);
  ASSERT_EQ(bvh->stats().leaves, 2u);
  for (const auto& [x, id] : {std::pair{0.25f, 0u}, std::pair{100.25f, 1u}}) {
    const Counted c = count(*bvh, down_from(x, 0.25f, 1.0f));
    EXPECT_EQ(c.occluded, 1);
    EXPECT_EQ(c.hit.triangle, id);
    expect_counts(c.any, 1, 1, 4, "hit " + std::to_string(id) + ", any");
    expect_counts(c.closest, 1, 1, 4, "hit " + std::to_string(id) + ", closest");
  }
  // Between them: in the root's node, in neither child box.
  const Counted between = count(*bvh, down_from(50.0f, 0.25f, 1.0f));
  expect_counts(between.any, 1, 0, 0, "between, any");
  expect_counts(between.closest, 1, 0, 0, "between, closest");
}

// Two triangles stacked 100 apart along z, one per leaf: a vertical ray enters both leaf boxes.
// Any hit tests the first leaf in lane order and returns on its hit: 1 block. Closest hit goes
// near to far: the upper leaf (entry t = 1) hits at t = 1, and the lower one (entry t = 101) is
// popped and dropped as farther than the best hit: 1 block. Through both boxes but outside both
// triangles, closest hit tests both blocks; any hit too (no hit to stop at).
TEST(TraversalCounts, ClosestHitDropsTheFartherLeafAfterTheNearerHits) {
  const Mesh mesh = test::make_mesh(
      {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, -100}, {1, 0, -100}, {0, 1, -100}}, {{0, 1, 2}, {3, 4, 5}});
  BuildOptions options;
  options.max_leaf_size = 1;
  const auto bvh = Qbvh::build(mesh, options);
  ASSERT_EQ(bvh->stats().inner_nodes, 1u);
  ASSERT_EQ(bvh->stats().leaves, 2u);

  const Counted from_above = count(*bvh, down_from(0.25f, 0.25f, 1.0f));
  EXPECT_EQ(from_above.hit.triangle, 0u);
  EXPECT_EQ(from_above.hit.t, 1.0f);
  expect_counts(from_above.any, 1, 1, 4, "from above, any");
  expect_counts(from_above.closest, 1, 1, 4, "from above, closest");

  Ray from_below = down_from(0.25f, 0.25f, -200.0f);
  from_below.dir = {0, 0, 1};
  const Counted below = count(*bvh, from_below);
  EXPECT_EQ(below.hit.triangle, 1u);
  expect_counts(below.closest, 1, 1, 4, "from below, closest");

  // Starting past the upper triangle (tnear 50): only the lower leaf's box is entered.
  Ray past = down_from(0.25f, 0.25f, 1.0f);
  past.tnear = 50.0f;
  const Counted past_counts = count(*bvh, past);
  EXPECT_EQ(past_counts.hit.triangle, 1u);
  expect_counts(past_counts.any, 1, 1, 4, "past the upper, any");
  expect_counts(past_counts.closest, 1, 1, 4, "past the upper, closest");

  const Counted both_boxes = count(*bvh, down_from(0.9f, 0.9f, 1.0f));
  EXPECT_FALSE(both_boxes.hit.hit());
  expect_counts(both_boxes.any, 1, 2, 0, "both boxes, any");
  expect_counts(both_boxes.closest, 1, 2, 0, "both boxes, closest");
}

// Sixteen triangles in a row along x, one per leaf: a tree with inner nodes below the root. A
// vertical ray through one triangle enters only the boxes on the path to its leaf (the others are
// 10 apart), so it visits as many nodes as its leaf is deep (root = depth 0, a leaf in a slot of
// a node at depth d - 1 is at depth d) and tests one block; every leaf is at the same depth here.
Mesh row_of_sixteen() {
  std::vector<Vec3f> p;
  std::vector<Triangle> t;
  for (std::uint32_t i = 0; i < 16; ++i) {
    const float x = 10.0f * float(i);
    p.insert(p.end(), {{x, 0, 0}, {x + 1, 0, 0}, {x, 1, 0}});
    t.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  return test::make_mesh(p, t);
}

TEST(TraversalCounts, ARayThroughOneLeafVisitsTheNodesOnItsPath) {
  const Mesh mesh = row_of_sixteen();
  BuildOptions options;
  options.max_leaf_size = 1;
  const auto bvh = Qbvh::build(mesh, options, Isa::sse41);  // the 4-wide loop
  const BvhStats& s = bvh->stats();
  ASSERT_EQ(s.leaves, 16u);
  ASSERT_GE(s.max_leaf_depth, 2u) << "the tree should have inner nodes below the root";
  ASSERT_EQ(s.mean_leaf_depth, double(s.max_leaf_depth)) << "the test's premise: every leaf at one depth";
  for (std::uint32_t i = 0; i < 16; ++i) {
    const Counted c = count(*bvh, down_from(10.0f * float(i) + 0.25f, 0.25f, 1.0f));
    EXPECT_EQ(c.hit.triangle, i);
    expect_counts(c.any, s.max_leaf_depth, 1, 4, "triangle " + std::to_string(i) + ", any");
    expect_counts(c.closest, s.max_leaf_depth, 1, 4, "triangle " + std::to_string(i) + ", closest");
  }
  // Totals add up over a batch, and the per-ray means divide them.
  std::vector<Ray> rays;
  for (std::uint32_t i = 0; i < 16; ++i) rays.push_back(down_from(10.0f * float(i) + 0.25f, 0.25f, 1.0f));
  rays.push_back(down_from(-50.0f, 0.25f, 1.0f));  // misses the root's boxes: 1 node
  std::vector<std::uint8_t> occ(rays.size());
  const TraversalCounts all = bvh->count_occluded(rays, occ);
  EXPECT_EQ(all.rays, 17u);
  EXPECT_EQ(all.hits, 16u);
  EXPECT_EQ(all.nodes, 16 * s.max_leaf_depth + 1);
  EXPECT_EQ(all.blocks, 16u);
  EXPECT_EQ(all.candidates, 64u);
  EXPECT_DOUBLE_EQ(all.nodes_per_ray(), double(16 * s.max_leaf_depth + 1) / 17.0);
  EXPECT_DOUBLE_EQ(all.blocks_per_ray(), 16.0 / 17.0);
  EXPECT_DOUBLE_EQ(all.candidates_per_ray(), 64.0 / 17.0);
  EXPECT_DOUBLE_EQ(all.hit_fraction(), 16.0 / 17.0);
}

// The same row on the avx2 path, whose loop walks the 8-wide nodes (widen_to_8.hpp) and which
// counts those. The quad-BVH is a root of four inner children of four leaves each (depth 2 above);
// the 8-wide root takes the four and opens one (their boxes are alike, 31 x 1 x 0, so the first
// of the largest), whose four leaves fit beside the other three; then no other fits (7 - 1 + 4 = 10
// > 8). So four triangles lie one 8-wide node deep and twelve two: 28 nodes in all.
TEST(TraversalCounts, TheAvx2PathCountsItsEightWideNodes) {
  if (!isa_available(Isa::avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
  const Mesh mesh = row_of_sixteen();
  BuildOptions options;
  options.max_leaf_size = 1;
  const auto four = Qbvh::build(mesh, options, Isa::sse41);
  ASSERT_EQ(four->stats().max_leaf_depth, 2u) << "the test's premise: a root of four nodes of four leaves";
  ASSERT_EQ(four->stats().mean_leaf_depth, 2.0);
  const auto bvh = Qbvh::build(mesh, options, Isa::avx2);
  std::map<std::uint64_t, int> triangles_at_depth;
  std::uint64_t total = 0;
  for (std::uint32_t i = 0; i < 16; ++i) {
    const Counted c = count(*bvh, down_from(10.0f * float(i) + 0.25f, 0.25f, 1.0f));
    const std::string what = "triangle " + std::to_string(i);
    EXPECT_EQ(c.hit.triangle, i) << what;
    EXPECT_EQ(c.any.node_width, 8u) << what;
    EXPECT_EQ(c.closest.node_width, 8u) << what;
    expect_counts(c.closest, c.any.nodes, 1, 4, what + ", closest");  // the same path, one block
    expect_counts(c.any, c.any.nodes, 1, 4, what + ", any");
    ++triangles_at_depth[c.any.nodes];
    total += c.any.nodes;
  }
  EXPECT_EQ(triangles_at_depth, (std::map<std::uint64_t, int>{{1, 4}, {2, 12}}));
  EXPECT_EQ(total, 28u);
  // The 4-wide loop on the same ray: two nodes deep.
  const Counted on_four = count(*four, down_from(0.25f, 0.25f, 1.0f));
  EXPECT_EQ(on_four.any.node_width, 4u);
  EXPECT_EQ(on_four.any.nodes, 2u);
}

// Any hit visits the children a ray enters from outside before those holding its start
// (traverse.hpp). A ceiling of 14×14 unit quads at z = 8 above a floor at z = 0, far enough
// apart for the SAH to split them at the root (no box holds both): a ray leaving a floor vertex
// upwards (skipping it) starts inside the floor's boxes and is occluded by the ceiling. Those
// boxes go to the stack under the ceiling's, and the hit ends the ray before they are popped:
// its work is exactly that of the same ray started at z = 4, which enters no floor box.
// - A floor of 12×12 quads: its boxes are inner nodes. Also rays leaving the ceiling's
//   vertices downwards (the ceiling's grid is shifted by a fraction of a cell, so no ray meets
//   an edge): in lane order, whichever plate's subtree comes first would be walked first by
//   one of the two directions.
// - A floor of one quad: a leaf beside the ceiling's inner nodes, which a ray visiting leaves
//   first (whether or not they hold its start) would test first.
TEST(TraversalCounts, AnyHitVisitsWhatLiesAheadBeforeTheBoxesHoldingTheRaysStart) {
  constexpr unsigned n = 12;
  for (const unsigned floor_cells : {n, 1u}) {
    std::vector<Vec3f> positions;
    std::vector<Triangle> triangles;
    const auto plate = [&](unsigned cells, float x0, float y0, float z) {
      const auto first = std::uint32_t(positions.size());
      for (unsigned j = 0; j <= cells; ++j)
        for (unsigned i = 0; i <= cells; ++i) positions.push_back({x0 + float(i), y0 + float(j), z});
      for (unsigned j = 0; j < cells; ++j)
        for (unsigned i = 0; i < cells; ++i) {
          const std::uint32_t a = first + j * (cells + 1) + i, b = a + 1, c = a + cells + 1, d = c + 1;
          triangles.push_back({a, b, d});
          triangles.push_back({a, d, c});
        }
      return first;
    };
    const std::uint32_t floor = plate(floor_cells, 0.0f, 0.0f, 0.0f);
    const std::uint32_t ceiling = plate(n + 2, -1.3f, -1.6f, 8.0f);
    const Mesh mesh = test::make_mesh(positions, triangles);

    // Rays from the vertices (i, j), lo <= i, j <= hi, of a plate (`row` vertices a row)
    // towards the other one, and the same rays from z = 4.
    std::vector<Ray> from_vertices, from_between;
    const auto add = [&](std::uint32_t first, unsigned row, unsigned lo, unsigned hi, float dz) {
      for (unsigned j = lo; j <= hi; ++j)
        for (unsigned i = lo; i <= hi; ++i) {
          Ray r;
          r.skip_vertex = first + j * row + i;
          r.origin = positions[r.skip_vertex];
          r.dir = {0, 0, dz};
          from_vertices.push_back(r);
          r.skip_vertex = kInvalid;
          r.origin.z = 4.0f;
          from_between.push_back(r);
        }
    };
    if (floor_cells == n) {
      add(floor, n + 1, 1, n - 1, 1.0f);  // the floor's inner vertices
      // The ceiling's vertices (i + 1, j + 1) at (i - 0.3, j - 0.6): over the floor's inside.
      add(ceiling + (n + 3) + 1, n + 3, 1, n - 1, -1.0f);
    } else {
      add(floor, 2, 0, 1, 1.0f);  // the quad's four corners
    }
    for (Isa isa : available_isas()) {
      const auto bvh = Qbvh::build(mesh, {}, isa);
      const std::string scene = "floor of " + std::to_string(floor_cells) + "² quads, " + bvh->name();
      ASSERT_GT(bvh->stats().inner_nodes, 8u) << scene << ": the ceiling should be a subtree of inner nodes";
      for (std::size_t k = 0; k < from_vertices.size(); ++k) {
        const Counted v = count(*bvh, from_vertices[k]), b = count(*bvh, from_between[k]);
        const std::string what = scene + ", ray " + std::to_string(k);
        ASSERT_EQ(v.occluded, 1) << what;
        ASSERT_EQ(b.occluded, 1) << what;
        EXPECT_EQ(v.any.nodes, b.any.nodes) << what;
        EXPECT_EQ(v.any.blocks, b.any.blocks) << what;
        // Closest hit goes near to far: it opens the boxes holding the start first.
        EXPECT_GT(v.closest.blocks, b.closest.blocks) << what;
      }
    }
  }
}

TEST(TraversalCounts, EmptyBatchIsZeroAndMismatchedOutputThrows) {
  const auto bvh = Qbvh::build(scenes::icosphere(1));
  const TraversalCounts none = bvh->count_occluded({}, {});
  EXPECT_EQ(none.rays, 0u);
  EXPECT_EQ(none.nodes_per_ray(), 0.0);
  std::vector<Ray> rays(2, down_from(0, 0, 2));
  std::vector<std::uint8_t> occ(1);
  std::vector<Hit> hit(3);
  EXPECT_THROW((void)bvh->count_occluded(rays, occ), std::invalid_argument);
  EXPECT_THROW((void)bvh->count_intersect(rays, hit), std::invalid_argument);
}

}  // namespace
}  // namespace quadvis
