// The AVX2 kernels' 8-wide nodes (bvh/widen_to_8.hpp): on hand-built quad-BVHs the greedy choice
// is checked slot by slot, and nodes of one child (which a .qbvh may hold) are not opened; on built
// trees every leaf slot of the quad-BVH (block, block count, box) is there once and nothing else
// is, and narrowing gives the quad-BVH back bit for bit (what a tree built on avx2 saves); and
// every kernel path answers as brute force on a deep, unbalanced tree, where the stacks hold the
// most.
#include "bvh/build_binned_sah.hpp"
#include "bvh/collapse_to_wide.hpp"
#include "bvh/primitives.hpp"
#include "bvh/qbvh_impl.hpp"
#include "bvh/widen_to_8.hpp"
#include "support/brute_force.hpp"
#include "support/meshes.hpp"
#include "support/rays.hpp"
#include "support/real_meshes.hpp"
#include "support/run.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/bvh_file.hpp>
#include <quadvis/io.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <tuple>
#include <vector>

namespace quadvis {
namespace {

using bvh::kEmptySlot;
using bvh::kLeafBit;
using bvh::WideNode4;
using bvh::WideNode8;

/// A cube of side `side` with its low corner at (x, 0, 0): half area 3 side².
struct Kid {
  float x, side;
  std::uint32_t child;  // a node index, or kLeafBit | block
};

WideNode4 node4(const std::vector<Kid>& kids) {
  WideNode4 n = bvh::empty_node<WideNode4>();
  for (std::size_t i = 0; i < kids.size(); ++i) {
    n.lo_x[i] = kids[i].x, n.lo_y[i] = 0, n.lo_z[i] = 0;
    n.hi_x[i] = kids[i].x + kids[i].side, n.hi_y[i] = kids[i].side, n.hi_z[i] = kids[i].side;
    n.child[i] = kids[i].child;
    n.blocks[i] = (kids[i].child & kLeafBit) ? 1 : 0;
  }
  return n;
}

/// n leaf children of blocks first, first + 1, …, small cubes side by side from x.
std::vector<Kid> leaves(int n, std::uint32_t first, float x) {
  std::vector<Kid> k;
  for (int i = 0; i < n; ++i) k.push_back({x + float(i), 0.5f, kLeafBit | (first + std::uint32_t(i))});
  return k;
}

/// Slot i of an 8-wide node: its child reference and the low x of its box.
void expect_slot(const WideNode8& n, int i, std::uint32_t child, float lo_x) {
  EXPECT_EQ(n.child[i], child) << "slot " << i;
  EXPECT_EQ(n.lo_x[i], lo_x) << "slot " << i;
  EXPECT_EQ(n.blocks[i], (child & kLeafBit) ? 1 : 0) << "slot " << i;
}

void expect_empty_from(const WideNode8& n, int first) {
  for (int i = first; i < 8; ++i) {
    EXPECT_EQ(n.child[i], kEmptySlot) << "slot " << i;
    EXPECT_EQ(n.blocks[i], 0) << "slot " << i;
    EXPECT_EQ(n.lo_x[i], INFINITY) << "slot " << i;
    EXPECT_EQ(n.hi_z[i], -INFINITY) << "slot " << i;
  }
}

TEST(WidenTo8, OpensTheLargestInnerChildrenWhileTheirChildrenFitInPlaceOfThem) {
  // Root: inner children C, A, D, B (A largest, then B, C, D), three leaves each. A opens
  // (4 - 1 + 3 = 6 slots), then B (8); C would make 10. A's leaves take A's slot, B's leaves B's.
  const std::vector<WideNode4> tree{
      node4({{20, 2, 3}, {0, 4, 1}, {30, 1, 4}, {10, 3, 2}}),
      node4(leaves(3, 0, 100)), node4(leaves(3, 3, 200)), node4(leaves(3, 6, 300)), node4(leaves(3, 9, 400))};
  const bvh::BigVector<WideNode8> w = bvh::widen_to_8(tree);
  ASSERT_EQ(w.size(), 3u);  // the root, C, D: depth first
  expect_slot(w[0], 0, 1, 20);
  for (int i = 0; i < 3; ++i) expect_slot(w[0], 1 + i, kLeafBit | std::uint32_t(i), 100 + float(i));
  expect_slot(w[0], 4, 2, 30);
  for (int i = 0; i < 3; ++i) expect_slot(w[0], 5 + i, kLeafBit | std::uint32_t(3 + i), 200 + float(i));
  EXPECT_EQ(w[0].hi_x[0], 22);  // C's box, as the quad-BVH had it
  for (int c = 1; c <= 2; ++c) {
    const std::uint32_t first = c == 1 ? 6 : 9;
    for (int i = 0; i < 3; ++i) expect_slot(w[c], i, kLeafBit | (first + std::uint32_t(i)), (c == 1 ? 300 : 400) + float(i));
    expect_empty_from(w[c], 3);
  }
}

TEST(WidenTo8, OpensASmallerChildWhenTheLargestNoLongerFits) {
  // Root: B (four leaves), a leaf, A (four leaves, largest), C (two leaves). A opens (7 slots);
  // B would make 10, so C, smaller, opens (8); B stays a node of its own.
  const std::vector<WideNode4> tree{node4({{10, 3, 2}, {30, 1, kLeafBit | 10}, {0, 4, 1}, {20, 2, 3}}),
                                    node4(leaves(4, 0, 100)), node4(leaves(4, 4, 200)), node4(leaves(2, 8, 300))};
  const bvh::BigVector<WideNode8> w = bvh::widen_to_8(tree);
  ASSERT_EQ(w.size(), 2u);
  expect_slot(w[0], 0, 1, 10);  // B, as node 1
  expect_slot(w[0], 1, kLeafBit | 10, 30);
  for (int i = 0; i < 4; ++i) expect_slot(w[0], 2 + i, kLeafBit | std::uint32_t(i), 100 + float(i));
  expect_slot(w[0], 6, kLeafBit | 8, 300);
  expect_slot(w[0], 7, kLeafBit | 9, 301);
  for (int i = 0; i < 4; ++i) expect_slot(w[1], i, kLeafBit | (4 + std::uint32_t(i)), 200 + float(i));
  expect_empty_from(w[1], 4);
}

TEST(WidenTo8, ATreeThatIsOneLeafAndAnEmptyTree) {
  const std::vector<WideNode4> one{node4({{0, 1, kLeafBit | 0}})};
  const bvh::BigVector<WideNode8> w = bvh::widen_to_8(one);
  ASSERT_EQ(w.size(), 1u);
  expect_slot(w[0], 0, kLeafBit | 0, 0);
  expect_empty_from(w[0], 1);
  EXPECT_TRUE(bvh::widen_to_8({}).empty());
}

TEST(WidenTo8, NodesOfOneChildAsAFileMayHoldThemAreNotOpened) {
  // A chain of 30 inner nodes of one child each (the .qbvh check allows them; the builder makes
  // none) ending in a node of two leaves: opening a node of one child would add no slot, and
  // opening one after another would number more treelet nodes than a WideNode8 records. Each
  // stays a node of its own; the last of them opens the node of two leaves.
  std::vector<WideNode4> chain;
  for (std::uint32_t i = 0; i < 30; ++i) chain.push_back(node4({{0, 100.0f - float(i), i + 1}}));
  chain.push_back(node4(leaves(2, 0, 0)));
  const bvh::BigVector<WideNode8> w = bvh::widen_to_8(chain);
  ASSERT_EQ(w.size(), 30u);
  for (std::uint32_t i = 0; i < 29; ++i) {
    expect_slot(w[i], 0, i + 1, 0);
    expect_empty_from(w[i], 1);
  }
  expect_slot(w[29], 0, kLeafBit | 0, 0);
  expect_slot(w[29], 1, kLeafBit | 1, 1);
  expect_empty_from(w[29], 2);
  for (const WideNode8& n : w)
    for (int k = 0; k < 8; ++k) EXPECT_LT(n.treelet_parent[k], 8);
}

/// A slot's box and what it refers to, to compare the two trees' slots as multisets.
using SlotKey = std::tuple<std::uint32_t, int, std::array<float, 6>>;  // leaf ref (or 0), blocks, box

template <class Node, int W>
void collect(const Node* nodes, std::uint32_t index, std::size_t depth, std::vector<SlotKey>& leaf_slots,
             std::vector<std::array<float, 6>>& inner_boxes, std::size_t& max_depth, std::size_t& visited) {
  ++visited;
  const Node& n = nodes[index];
  bool empty_seen = false;
  for (int i = 0; i < W; ++i) {
    if (n.child[i] == kEmptySlot) {
      empty_seen = true;
      EXPECT_EQ(n.blocks[i], 0);
      EXPECT_EQ(n.lo_y[i], INFINITY);
      EXPECT_EQ(n.hi_y[i], -INFINITY);
      continue;
    }
    EXPECT_FALSE(empty_seen) << "node " << index << ": slot " << i << " after an empty one";
    const std::array<float, 6> box{n.lo_x[i], n.lo_y[i], n.lo_z[i], n.hi_x[i], n.hi_y[i], n.hi_z[i]};
    if (n.child[i] & kLeafBit) {
      leaf_slots.push_back(SlotKey{n.child[i], n.blocks[i], box});
      max_depth = std::max(max_depth, depth + 1);
    } else {
      EXPECT_EQ(n.blocks[i], 0);
      inner_boxes.push_back(box);
      collect<Node, W>(nodes, n.child[i], depth + 1, leaf_slots, inner_boxes, max_depth, visited);
    }
  }
}

TEST(WidenTo8, KeepsEveryLeafSlotOfTheQuadBvhOnceWithItsBoxAndUsesFewerNodes) {
  for (const unsigned leaf : {1u, 4u, 16u}) {
    SCOPED_TRACE(leaf);
    const Mesh mesh = test::random_soup(6000, 3);
    const bvh::BinaryBvh b = bvh::build_binned_sah(bvh::gather_primitives(mesh), {leaf, 16}, 4);
    const bvh::WideBvh4 tree = bvh::collapse_to_wide(b, mesh.positions, mesh.triangles);
    const bvh::BigVector<WideNode8> w = bvh::widen_to_8(tree.nodes);

    std::vector<SlotKey> l4, l8;
    std::vector<std::array<float, 6>> inner4, inner8;
    std::size_t depth4 = 0, depth8 = 0, visited4 = 0, visited8 = 0;
    collect<WideNode4, 4>(tree.nodes.data(), 0, 0, l4, inner4, depth4, visited4);
    collect<WideNode8, 8>(w.data(), 0, 0, l8, inner8, depth8, visited8);
    EXPECT_EQ(visited8, w.size()) << "every 8-wide node is reached once";
    std::sort(l4.begin(), l4.end());
    std::sort(l8.begin(), l8.end());
    EXPECT_EQ(l8, l4) << "the same leaf slots: blocks, block counts, boxes";
    // Each 8-wide inner child is a 4-wide node that was not opened, in its parent's box.
    std::sort(inner4.begin(), inner4.end());
    std::sort(inner8.begin(), inner8.end());
    EXPECT_TRUE(std::includes(inner4.begin(), inner4.end(), inner8.begin(), inner8.end()));
    EXPECT_LE(depth8, depth4);
    EXPECT_LT(double(w.size()), 0.7 * double(tree.nodes.size())) << "widening should open most nodes";
  }
}

std::string file_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// The quad-BVH of `mesh` as Qbvh::build makes it.
bvh::WideBvh4 quad_bvh(const Mesh& mesh, const BuildOptions& options = {}) {
  return bvh::collapse_to_wide(bvh::build_binned_sah(bvh::gather_primitives(mesh), options, 4), mesh.positions,
                               mesh.triangles);
}

TEST(WidenTo8, NarrowingGivesTheQuadBvhBackBitForBit) {
  std::vector<Mesh> meshes;
  for (const std::size_t n : {1ul, 2ul, 5ul, 37ul, 700ul, 9000ul}) meshes.push_back(test::random_soup(n, n + 1));
  meshes.push_back(test::seam_scene(12).mesh);
  {  // boxes wider than FLT_MAX along x and flat in z: their half areas are inf·0 = NaN
    std::vector<Vec3f> p;
    std::vector<Triangle> t;
    for (std::uint32_t i = 0; i < 300; ++i) {
      const float y = float(i % 60), z = float(i / 60);
      p.insert(p.end(), {{-3e38f, y, z}, {3e38f, y, z}, {0.0f, y + 0.5f, z}});
      t.push_back({3 * i, 3 * i + 1, 3 * i + 2});
    }
    meshes.push_back(test::make_mesh(p, t));
  }
  int nested = 0;  // 8-wide nodes in which a child of an opened child was opened too
  for (const Mesh& mesh : meshes)
    for (const unsigned leaf : {1u, 4u, 7u, 16u}) {
      SCOPED_TRACE(::testing::Message() << mesh.triangles.size() << " triangles, leaf size " << leaf);
      const bvh::WideBvh4 tree = quad_bvh(mesh, {leaf, 16});
      const bvh::BigVector<WideNode8> w = bvh::widen_to_8(tree.nodes);
      for (const WideNode8& n : w)
        for (int k = 1; k < 8; ++k) nested += n.treelet_parent[k] != 0;
      const bvh::BigVector<WideNode4> back = bvh::narrow_to_4(w);
      ASSERT_EQ(back.size(), tree.nodes.size());
      for (std::size_t i = 0; i < back.size(); ++i)
        ASSERT_EQ(std::memcmp(&back[i], &tree.nodes[i], sizeof(WideNode4)), 0) << "node " << i;
    }
  EXPECT_GT(nested, 0) << "the round trip should also cover opened grandchildren";
}

TEST(WidenTo8, NarrowingGivesTheQuadBvhBackBitForBitOnARealMesh) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  const Mesh mesh = io::read_mesh(path);
  const bvh::WideBvh4 tree = quad_bvh(mesh);
  const bvh::BigVector<WideNode4> back = bvh::narrow_to_4(bvh::widen_to_8(tree.nodes));
  ASSERT_EQ(back.size(), tree.nodes.size());
  EXPECT_EQ(std::memcmp(back.data(), tree.nodes.data(), back.size() * sizeof(WideNode4)), 0);
}

TEST(WidenTo8, QbvhBuiltOnAvx2HoldsOnlyTheEightWideNodesSavesAsTheQuadBvhAndCountsItsOwnLoop) {
  const Mesh mesh = test::random_soup(2000, 8);
  const auto sse = Qbvh::build(mesh, {}, Isa::sse41);
  EXPECT_EQ(sse->stats().wide8_node_bytes, 0u);
  EXPECT_TRUE(sse->stats().holds_nodes);
  EXPECT_EQ(sse->stats().tracer_bytes(), sse->stats().node_bytes + sse->stats().triangle_bytes);
  if (!isa_available(Isa::avx2)) GTEST_SKIP() << "this CPU has no AVX2";
  const auto avx = Qbvh::build(mesh, {}, Isa::avx2);
  EXPECT_EQ(avx->stats().wide8_node_bytes, bvh::widen_to_8(quad_bvh(mesh).nodes).size() * sizeof(WideNode8));
  EXPECT_EQ(avx->stats().node_bytes, sse->stats().node_bytes);  // the quad-BVH's shape, as on sse41
  EXPECT_EQ(avx->stats().sah_cost, sse->stats().sah_cost);
  EXPECT_FALSE(avx->stats().holds_nodes);
  EXPECT_EQ(avx->stats().tracer_bytes(), avx->stats().wide8_node_bytes + avx->stats().triangle_bytes);
  EXPECT_EQ(QbvhAccess::impl(*avx).tree.nodes.capacity(), 0u) << "the 4-wide nodes' memory is kept, not freed";

  // Saved, it is the same file as the sse41 tree's (its 4-wide nodes made back bit for bit).
  const test::TempDir dir;
  save_qbvh(*sse, dir / "sse.qbvh");
  save_qbvh(*avx, dir / "avx.qbvh");
  EXPECT_EQ(file_bytes(dir / "avx.qbvh"), file_bytes(dir / "sse.qbvh"));
  // Counted, it walks its 8-wide nodes: the same answers in fewer node visits (measured on these
  // seeded rays; any hit visits in another order, so it is no law); and that file,
  // loaded on avx2 (widened from the mapped 4-wide nodes), does the very same work.
  const auto loaded = load_qbvh(mesh, dir / "sse.qbvh", Isa::avx2);
  const std::vector<Ray> rays = test::random_rays(mesh, 3000, 4);
  std::vector<std::uint8_t> a(rays.size()), b(rays.size()), c(rays.size());
  std::vector<Hit> ha(rays.size()), hb(rays.size()), hc(rays.size());
  const TraversalCounts ca = avx->count_occluded(rays, a), cb = sse->count_occluded(rays, b),
                        cc = loaded->count_occluded(rays, c);
  EXPECT_EQ(a, b);
  EXPECT_EQ(c, b);
  EXPECT_EQ(ca.node_width, 8u);
  EXPECT_EQ(cb.node_width, 4u);
  EXPECT_LT(ca.nodes, cb.nodes);
  EXPECT_EQ(cc.nodes, ca.nodes);
  EXPECT_EQ(cc.blocks, ca.blocks);
  EXPECT_EQ(cc.candidates, ca.candidates);
  const TraversalCounts ia = avx->count_intersect(rays, ha), ib = sse->count_intersect(rays, hb),
                        ic = loaded->count_intersect(rays, hc);
  EXPECT_LT(ia.nodes, ib.nodes);
  EXPECT_EQ(ic.nodes, ia.nodes);
  EXPECT_EQ(ic.blocks, ia.blocks);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(ha[i].triangle, hb[i].triangle) << "ray " << i;
    ASSERT_EQ(ha[i].t, hb[i].t) << "ray " << i;
    ASSERT_EQ(hc[i].triangle, hb[i].triangle) << "ray " << i;
    ASSERT_EQ(hc[i].t, hb[i].t) << "ray " << i;
  }
  EXPECT_EQ(ia.hits, ib.hits);
  EXPECT_EQ(ic.hits, ib.hits);
  EXPECT_GT(ib.hits, 100u);
}

TEST(WidenTo8, EveryKernelPathMatchesBruteForceOnADeepUnbalancedTree) {
  // Triangles at 2^-i along x, each half as wide as the one before and all as tall in y (so their
  // float areas stay nonzero): the SAH peels a few a level; rays along the series meet nearly every box on the way: the deepest paths and the most
  // children pushed at each level.
  std::vector<Vec3f> pos;
  std::vector<Triangle> tris;
  for (int i = 0; i < 120; ++i) {
    const float x = std::ldexp(1.0f, -i), s = 0.25f * x;
    const std::uint32_t v = std::uint32_t(pos.size());
    pos.insert(pos.end(), {{x, 0, 0}, {x + s, 1, 0}, {x, 1, s}});
    tris.push_back({v, v + 1, v + 2});
  }
  const Mesh mesh = test::make_mesh(pos, tris);
  std::vector<Ray> rays;
  for (int i = 0; i < 400; ++i) {
    Ray r;
    const float x = std::ldexp(1.0f, -(i % 120)) * 1.03f;
    r.origin = {2.0f, 0.5f + 0.001f * float(i), 0.1f * x};
    r.dir = {-1.0f, -0.001f * float(i % 7), 0.0005f * float(i % 5)};
    rays.push_back(r);
    r.origin = {0, 0.25f + 0.001f * float(i), 0.05f * x};
    r.dir = {1.0f, 0.01f * float(i % 3), 0.0002f};
    rays.push_back(r);
  }
  const test::BruteForceTracer brute(mesh);
  std::vector<std::uint8_t> occ_ref(rays.size());
  std::vector<Hit> hit_ref(rays.size());
  brute.occluded(rays, occ_ref);
  brute.intersect(rays, hit_ref);
  ASSERT_GT(std::count(occ_ref.begin(), occ_ref.end(), 1), 100);
  for (const unsigned leaf : {1u, 4u}) {
    for (const Isa isa : available_isas()) {
      SCOPED_TRACE(isa_name(isa));
      const auto q = Qbvh::build(mesh, {leaf, 16}, isa);
      ASSERT_EQ(q->stats().triangles, 120u);
      ASSERT_GE(q->stats().max_leaf_depth, 10u) << "a deep tree (a balanced one over 120 triangles: 4)";
      std::vector<std::uint8_t> occ(rays.size()), from_origin(rays.size());
      std::vector<Hit> hit(rays.size());
      q->occluded(rays, occ);
      q->occluded_from_origin(rays, from_origin);
      q->intersect(rays, hit);
      for (std::size_t i = 0; i < rays.size(); ++i) {
        ASSERT_EQ(occ[i], occ_ref[i]) << "ray " << i;
        ASSERT_EQ(from_origin[i], occ_ref[i]) << "ray " << i;
        ASSERT_EQ(hit[i].triangle, hit_ref[i].triangle) << "ray " << i;
        ASSERT_EQ(hit[i].t, hit_ref[i].t) << "ray " << i;
      }
    }
  }
}

}  // namespace
}  // namespace quadvis
