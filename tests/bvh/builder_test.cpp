// The binned-SAH builder: tree validity on ordinary and degenerate inputs, the exact sweep of
// small ranges against brute force, SAH against the previous builder (kept here as a
// reference), determinism across thread counts, the depth cap; the collapse's parallel packing
// and its depth limit;
// the memory the build's arrays come from (big_array.hpp).
#include "bvh/big_array.hpp"
#include "bvh/build_binned_sah.hpp"
#include "bvh/collapse_to_wide.hpp"
#include "bvh/primitives.hpp"
#include "bvh/qbvh_impl.hpp"
#include "support/meshes.hpp"
#include "support/primitive_arrays.hpp"
#include "support/real_meshes.hpp"

#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <sys/mman.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>
#include <string>

namespace quadvis {
namespace {

using bvh::BinaryBvh;
using bvh::BinaryNode;

// ---------------------------------------------------------------------------------------------
// The builder before the exact sweep and the finer top bins: 16 bins on every range, costs in
// double, sequential. What "SAH no worse than our own full build" is measured against.
namespace reference {

struct Ctx {
  std::span<const Aabb> boxes;
  std::span<const Vec3f> centroids;
  bvh::BigVector<std::uint32_t>& prims;
  unsigned max_leaf, bins, packing;
  double tests(std::uint32_t n) const { return double((n + packing - 1) / packing); }
};

Aabb bounds_of(const Ctx& c, std::uint32_t b, std::uint32_t e, bool centroids) {
  Aabb r;
  for (std::uint32_t i = b; i < e; ++i) {
    if (centroids) r.extend(c.centroids[c.prims[i]]);
    else r.extend(c.boxes[c.prims[i]]);
  }
  return r;
}

unsigned bin_of(float c, float lo, float scale, unsigned bins) {
  const float f = (c - lo) * scale;
  if (!(f > 0.0f)) return 0;
  if (f >= float(bins - 1)) return bins - 1;
  return unsigned(f);
}

void build(const Ctx& c, std::uint32_t b, std::uint32_t e, int depth, bvh::BigVector<BinaryNode>& out) {
  const std::size_t self = out.size();
  const Aabb box = bounds_of(c, b, e, false);
  out.push_back({box, b, e - b});
  const std::uint32_t n = e - b;
  if (n <= 1) return;
  const Aabb cb = bounds_of(c, b, e, true);
  std::uint32_t mid = b;
  bool split = false;
  if (depth < bvh::kMaxBinaryDepth - 33) {
    int best_axis = -1;
    unsigned best_bin = 0;
    double best = std::numeric_limits<double>::infinity();
    float scale[3];
    for (int a = 0; a < 3; ++a) {
      const float ext = cb.hi[a] - cb.lo[a];
      scale[a] = ext > 0 ? float(c.bins) * (1.0f - 1e-6f) / ext : 0.0f;
      if (!(ext > 0)) continue;
      std::vector<Aabb> bin_box(c.bins);
      std::vector<std::uint32_t> bin_n(c.bins, 0);
      for (std::uint32_t i = b; i < e; ++i) {
        const unsigned k = bin_of(c.centroids[c.prims[i]][a], cb.lo[a], scale[a], c.bins);
        bin_box[k].extend(c.boxes[c.prims[i]]);
        ++bin_n[k];
      }
      for (unsigned k = 1; k < c.bins; ++k) {
        Aabb l, r;
        std::uint32_t nl = 0, nr = 0;
        for (unsigned j = 0; j < c.bins; ++j) {
          (j < k ? l : r).extend(bin_box[j]);
          (j < k ? nl : nr) += bin_n[j];
        }
        if (nl == 0 || nr == 0) continue;
        const double cost = double(l.half_area()) * c.tests(nl) + double(r.half_area()) * c.tests(nr);
        if (cost < best) best = cost, best_axis = a, best_bin = k;
      }
    }
    if (best_axis >= 0) {
      const double area = box.half_area();
      if (n <= c.max_leaf && area * c.tests(n) <= area + best) return;
      const auto it = std::partition(c.prims.begin() + b, c.prims.begin() + e, [&](std::uint32_t p) {
        return bin_of(c.centroids[p][best_axis], cb.lo[best_axis], scale[best_axis], c.bins) < best_bin;
      });
      mid = std::uint32_t(it - c.prims.begin());
      split = mid != b && mid != e;
    }
  }
  if (!split) {
    if (n <= c.max_leaf) return;
    mid = b + n / 2;
    const Vec3f ext = cb.extent();
    const int a = (ext.x >= ext.y && ext.x >= ext.z) ? 0 : (ext.y >= ext.z ? 1 : 2);
    if (ext[a] > 0)
      std::nth_element(c.prims.begin() + b, c.prims.begin() + mid, c.prims.begin() + e,
                       [&](std::uint32_t p, std::uint32_t q) {
                         const float cp = c.centroids[p][a], cq = c.centroids[q][a];
                         return cp < cq || (cp == cq && p < q);
                       });
  }
  out[self].count = 0;
  build(c, b, mid, depth + 1, out);
  out[self].index = std::uint32_t(out.size());
  build(c, mid, e, depth + 1, out);
}

BinaryBvh build_binned_sah(const test::PrimitiveArrays& p, unsigned max_leaf, unsigned packing) {
  BinaryBvh bvh;
  bvh.prim_index.resize(p.boxes.size());
  std::iota(bvh.prim_index.begin(), bvh.prim_index.end(), 0u);
  if (p.boxes.empty()) return bvh;
  const Ctx c{p.boxes, p.centroids, bvh.prim_index, max_leaf, 16, packing};
  build(c, 0, std::uint32_t(p.boxes.size()), 0, bvh.nodes);
  return bvh;
}

}  // namespace reference
// ---------------------------------------------------------------------------------------------

test::PrimitiveArrays primitives_of(std::vector<Aabb> boxes) {
  test::PrimitiveArrays p;
  p.boxes.assign(boxes.begin(), boxes.end());
  for (std::uint32_t i = 0; i < p.boxes.size(); ++i) {
    p.centroids.push_back(p.boxes[i].center());
    p.triangle.push_back(i);
  }
  return p;
}

bool contains(const Aabb& outer, const Aabb& inner) {
  for (int a = 0; a < 3; ++a)
    if (inner.lo[a] < outer.lo[a] || inner.hi[a] > outer.hi[a]) return false;
  return true;
}

bool same_box(const Aabb& a, const Aabb& b) { return std::memcmp(&a, &b, sizeof(Aabb)) == 0; }

/// Every structural promise of build_binned_sah, checked on `b` built over `p`: the leaves
/// hold every primitive exactly once and at most max_leaf each, each node's box is exactly the
/// union of its children's (so boxes nest), each leaf's box that of its primitives, the index
/// links are depth-first and in range, the depth is within kMaxBinaryDepth. Returns the depth.
std::size_t expect_valid_tree(const BinaryBvh& b, const test::PrimitiveArrays& p, unsigned max_leaf) {
  const std::size_t n = p.boxes.size();
  EXPECT_EQ(b.prim_index.size(), n);
  if (n == 0) {
    EXPECT_TRUE(b.nodes.empty());
    return 0;
  }
  std::vector<int> seen(n, 0);
  std::size_t max_depth = 0;
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 0u}};
  std::size_t visited = 0;
  while (!stack.empty()) {
    const auto [i, depth] = stack.back();
    stack.pop_back();
    ++visited;
    EXPECT_LT(i, b.nodes.size());
    if (i >= b.nodes.size()) return max_depth;
    const BinaryNode& node = b.nodes[i];
    max_depth = std::max(max_depth, depth);
    if (node.leaf()) {
      EXPECT_LE(node.count, max_leaf);
      EXPECT_LE(std::size_t(node.index) + node.count, n);
      Aabb box;
      for (std::uint32_t k = node.index; k < node.index + node.count && k < n; ++k) {
        ++seen[b.prim_index[k]];
        box.extend(p.boxes[b.prim_index[k]]);
      }
      EXPECT_TRUE(same_box(box, node.bounds)) << "leaf " << i;
      continue;
    }
    const std::uint32_t l = i + 1, r = node.index;
    EXPECT_GT(r, l);
    if (r <= l || r >= b.nodes.size()) return max_depth;
    Aabb u = b.nodes[l].bounds;
    u.extend(b.nodes[r].bounds);
    EXPECT_TRUE(same_box(u, node.bounds)) << "node " << i;
    EXPECT_TRUE(contains(node.bounds, b.nodes[l].bounds) && contains(node.bounds, b.nodes[r].bounds));
    stack.push_back({r, depth + 1});
    stack.push_back({l, depth + 1});
  }
  EXPECT_EQ(visited, b.nodes.size());  // no node unreachable
  for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(seen[i], 1) << "primitive " << i;
  EXPECT_LE(max_depth, std::size_t(bvh::kMaxBinaryDepth));
  return max_depth;
}

/// The SAH (BvhStats::sah_cost) of the quad-BVH made from a binary tree: what `quadvis info` prints.
double wide_sah(const BinaryBvh& b, const Mesh& mesh, const test::PrimitiveArrays& p) {
  const bvh::WideBvh4 w = bvh::collapse_to_wide(test::with_mesh_triangles(b, p), mesh.positions, mesh.triangles);
  return bvh::wide_stats(w.nodes, w.blocks.size(), p.triangle.size()).sah_cost;
}

TEST(BinnedSah, ValidTreeForEveryLeafSizeAndPackingOnMeshesAndSoups) {
  // open_box(80) (64k triangles, in rows): ranges from 16k are partitioned in 4k pieces in
  // parallel, and some of its pieces fall wholly on one side of the split.
  const std::vector<Mesh> meshes = {test::random_soup(20'000, 5), scenes::city_block(3), scenes::icosphere(4),
                                    scenes::floor_with_wall(40), scenes::open_box(80)};
  for (const Mesh& mesh : meshes) {
    const test::PrimitiveArrays p = test::primitive_arrays(mesh);
    for (unsigned packing : {1u, 4u})
      for (unsigned leaf : {1u, 2u, 4u, 8u, 16u}) {
        SCOPED_TRACE("triangles " + std::to_string(p.boxes.size()) + " packing " + std::to_string(packing) +
                     " leaf " + std::to_string(leaf));
        expect_valid_tree(bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, packing), p, leaf);
      }
  }
}

TEST(BinnedSah, TinyInputsZeroOneAndTwoPrimitives) {
  for (std::size_t n : {0u, 1u, 2u, 3u, 5u})
    for (unsigned leaf : {1u, 16u})
      for (unsigned packing : {1u, 4u}) {
        std::vector<Aabb> boxes;
        for (std::size_t i = 0; i < n; ++i) boxes.push_back({{float(2 * i), 0, 0}, {float(2 * i) + 0.5f, 1, 1}});
        const test::PrimitiveArrays p = primitives_of(boxes);
        const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, packing);
        SCOPED_TRACE("n " + std::to_string(n) + " leaf " + std::to_string(leaf));
        expect_valid_tree(b, p, leaf);
        if (n == 1) {
          EXPECT_EQ(b.nodes.size(), 1u);
        }
        // Two boxes far apart, one test each: with packing 1 a leaf of both (area 6 x 2 tests)
        // costs more than the split (6 + 2 + 2), so the SAH splits them.
        if (n == 2 && packing == 1) {
          EXPECT_EQ(b.nodes.size(), 3u);
        }
        // With packing 4 a leaf of both is one test, less than any split, unless it may not hold two.
        if (n == 2 && packing == 4) {
          EXPECT_EQ(b.nodes.size(), leaf == 16 ? 1u : 3u);
        }
      }
}

TEST(BinnedSah, CoincidentCentroidsSplitByMedianIntoFullLeaves) {
  // All centroids equal: no SAH split exists, in the exact sweep (n <= 16) or the bins; the
  // median fallback must still make leaves of at most max_leaf.
  for (std::size_t n : {7u, 16u, 17u, 1000u})
    for (unsigned leaf : {1u, 4u, 16u}) {
      std::vector<Aabb> boxes(n, Aabb{{0, 0, 0}, {1, 1, 1}});
      for (std::size_t i = 0; i < n; i += 2) boxes[i] = {{-1, -1, -1}, {2, 2, 2}};  // same centre
      const test::PrimitiveArrays p = primitives_of(boxes);
      const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, 4);
      SCOPED_TRACE("n " + std::to_string(n) + " leaf " + std::to_string(leaf));
      expect_valid_tree(b, p, leaf);
      // Median halving: every leaf at least half full (one leaf when all fit).
      const BvhStats s = bvh::binary_stats(b);
      if (n <= leaf) {
        EXPECT_EQ(s.leaves, 1u);
      }
      EXPECT_GE(s.mean_leaf_size, std::min<double>(leaf, double(n)) / 2.0);
    }
}

TEST(BinnedSah, CentroidsOnALineAreSortedAlongIt) {
  // Centroids differ only in y; ties in x and z. 12 boxes (exact sweep), packing 1, leaf 1:
  // every leaf one primitive, and the leaf order is the y order.
  std::vector<Aabb> boxes;
  for (int i = 0; i < 12; ++i) {
    const float y = float((i * 7) % 12);  // a permutation of 0..11
    boxes.push_back({{0, y, 0}, {1, y + 0.5f, 1}});
  }
  const test::PrimitiveArrays p = primitives_of(boxes);
  const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {1, 16}, 1);
  expect_valid_tree(b, p, 1);
  for (std::size_t k = 1; k < b.prim_index.size(); ++k)
    EXPECT_LT(p.centroids[b.prim_index[k - 1]].y, p.centroids[b.prim_index[k]].y);
}

TEST(BinnedSah, TiedCentroidsOnALineKeepTheirInputOrder) {
  // As above, but 15 boxes on 5 values of y, three each, and tied boxes equal: every split
  // between two of them costs the same, and the first cheapest (in the sorted order, ties by
  // position) is taken, so the leaves are in y order and, among equal y, in input order.
  std::vector<Aabb> boxes;
  for (int i = 0; i < 15; ++i) {
    const float y = float((i * 2) % 5);
    boxes.push_back({{0, y, 0}, {1, y + 0.5f, 1}});
  }
  const test::PrimitiveArrays p = primitives_of(boxes);
  const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {1, 16}, 1);
  expect_valid_tree(b, p, 1);
  ASSERT_EQ(b.prim_index.size(), 15u);
  for (std::size_t k = 1; k < b.prim_index.size(); ++k) {
    const std::uint32_t before = b.prim_index[k - 1], after = b.prim_index[k];
    const float y0 = p.centroids[before].y, y1 = p.centroids[after].y;
    EXPECT_TRUE(y0 < y1 || (y0 == y1 && before < after)) << "leaves " << k - 1 << " and " << k;
  }
}

/// Leaf-test count for n primitives packed `packing` to a test.
double tests(std::uint32_t n, unsigned packing) { return double((n + packing - 1) / packing); }

std::uint32_t subtree_count(const BinaryBvh& b, std::uint32_t i) {
  const BinaryNode& n = b.nodes[i];
  return n.leaf() ? n.count : subtree_count(b, i + 1) + subtree_count(b, n.index);
}

/// The primitives (input indices) of the subtree at node i.
void subtree_prims(const BinaryBvh& b, std::uint32_t i, std::vector<std::uint32_t>& out) {
  const BinaryNode& n = b.nodes[i];
  if (n.leaf()) {
    for (std::uint32_t k = 0; k < n.count; ++k) out.push_back(b.prim_index[n.index + k]);
    return;
  }
  subtree_prims(b, i + 1, out);
  subtree_prims(b, n.index, out);
}

/// The cheapest of the 3 x (m - 1) splits of `prims` in centroid order (ties by input index).
double brute_force_split(const test::PrimitiveArrays& p, std::vector<std::uint32_t> prims, unsigned packing) {
  double best = std::numeric_limits<double>::infinity();
  const std::size_t m = prims.size();
  for (int a = 0; a < 3; ++a) {
    std::sort(prims.begin(), prims.end(), [&](std::uint32_t x, std::uint32_t y) {
      return p.centroids[x][a] < p.centroids[y][a] || (p.centroids[x][a] == p.centroids[y][a] && x < y);
    });
    for (std::size_t k = 1; k < m; ++k) {
      Aabb lb, rb;
      for (std::size_t i = 0; i < m; ++i) (i < k ? lb : rb).extend(p.boxes[prims[i]]);
      best = std::min(best, double(lb.half_area()) * tests(std::uint32_t(k), packing) +
                                double(rb.half_area()) * tests(std::uint32_t(m - k), packing));
    }
  }
  return best;
}

/// n random boxes in [0, 10]^3, sides 0.01..3: the inputs of the small-range tests.
std::vector<Aabb> random_boxes(std::mt19937& rng, std::uint32_t n) {
  std::uniform_real_distribution<float> pos(0.0f, 10.0f), size(0.01f, 3.0f);
  std::vector<Aabb> boxes;
  for (std::uint32_t i = 0; i < n; ++i) {
    const Vec3f lo{pos(rng), pos(rng), pos(rng)};
    boxes.push_back({lo, lo + Vec3f{size(rng), size(rng), size(rng)}});
  }
  return boxes;
}

/// n random boxes on a coarse grid (corners at 0..3, sides 1 or 2, on each axis): most
/// centroids tie with another on every axis.
std::vector<Aabb> grid_boxes(std::mt19937& rng, std::uint32_t n) {
  std::uniform_int_distribution<int> pos(0, 3), size(1, 2);
  std::vector<Aabb> boxes;
  for (std::uint32_t i = 0; i < n; ++i) {
    const Vec3f lo{float(pos(rng)), float(pos(rng)), float(pos(rng))};
    boxes.push_back({lo, lo + Vec3f{float(size(rng)), float(size(rng)), float(size(rng))}});
  }
  return boxes;
}

TEST(BinnedSah, ExactSweepOfSmallRangesFindsTheCheapestSplitByBruteForce) {
  // For 5..16 random boxes (more than a leaf holds, so the root must split), the root's split
  // costs what the cheapest of all 3 x (n - 1) splits of the centroid orders costs, computed
  // here by brute force.
  std::mt19937 rng(7);
  int checked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const std::uint32_t n = 5 + std::uint32_t(trial % 12);
    const unsigned packing = trial % 2 ? 4 : 1;
    const test::PrimitiveArrays p = primitives_of(random_boxes(rng, n));
    const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {4, 16}, packing);
    expect_valid_tree(b, p, 4);
    ASSERT_FALSE(b.nodes[0].leaf());
    const std::uint32_t l = 1, r = b.nodes[0].index;
    const double got = double(b.nodes[l].bounds.half_area()) * tests(subtree_count(b, l), packing) +
                       double(b.nodes[r].bounds.half_area()) * tests(subtree_count(b, r), packing);
    std::vector<std::uint32_t> all(n);
    std::iota(all.begin(), all.end(), 0u);
    const double best = brute_force_split(p, all, packing);
    EXPECT_NEAR(got, best, 1e-5 * best) << "trial " << trial << " n " << n;
    ++checked;
  }
  EXPECT_EQ(checked, 300);
}

/// Every node of 200 small ranges made by `boxes` (rng, n) is the cheapest split of its own
/// primitives by brute force, or a leaf the SAH prefers; the counts of the nodes checked.
template <class Boxes>
void expect_every_small_node_cheapest(std::mt19937& rng, Boxes boxes, int& inner, int& leaves) {
  for (int trial = 0; trial < 200; ++trial) {
    const std::uint32_t n = 5 + std::uint32_t(trial % 12);
    const unsigned packing = trial % 2 ? 4 : 1;
    const unsigned max_leaf = trial % 3 ? 4 : 2;
    const test::PrimitiveArrays p = primitives_of(boxes(rng, n));
    const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {max_leaf, 16}, packing);
    expect_valid_tree(b, p, max_leaf);
    for (std::uint32_t i = 0; i < b.nodes.size(); ++i) {
      std::vector<std::uint32_t> prims;
      subtree_prims(b, i, prims);
      const auto m = std::uint32_t(prims.size());
      if (m <= 1 || (m <= max_leaf && m <= packing)) continue;  // a leaf without a sweep
      const double best = brute_force_split(p, prims, packing);
      const BinaryNode& node = b.nodes[i];
      if (node.leaf()) {
        const double area = double(node.bounds.half_area());
        EXPECT_LE(m, max_leaf);
        EXPECT_LE(area * tests(m, packing), area + best * (1 + 1e-6)) << "trial " << trial << " node " << i;
        ++leaves;
        continue;
      }
      const std::uint32_t l = i + 1, r = node.index;
      const double got = double(b.nodes[l].bounds.half_area()) * tests(subtree_count(b, l), packing) +
                         double(b.nodes[r].bounds.half_area()) * tests(subtree_count(b, r), packing);
      EXPECT_NEAR(got, best, 1e-5 * best) << "trial " << trial << " node " << i << " of " << m;
      ++inner;
    }
  }
}

TEST(BinnedSah, EveryNodeOfASmallRangeIsItsCheapestSplitOrALeafTheSahPrefers) {
  // Below the root too: the small-range builder sorts once and hands each child its own
  // sub-sequences of the sorted orders; a child given a wrong order (unsorted, or someone
  // else's primitives) splits worse than the brute force of its own primitives.
  std::mt19937 rng(11);
  int inner = 0, leaves = 0;
  expect_every_small_node_cheapest(rng, random_boxes, inner, leaves);
  EXPECT_GT(inner, 400);  // most nodes below the roots too
  EXPECT_GT(leaves, 10);
}

TEST(BinnedSah, EveryNodeOfASmallRangeWithTiedCentroidsIsItsCheapestSplit) {
  // The same with centroids tied on every axis: the sorted orders put equal centroids in input
  // order (as the brute force does), each primitive exactly once.
  std::mt19937 rng(13);
  int inner = 0, leaves = 0;
  expect_every_small_node_cheapest(rng, grid_boxes, inner, leaves);
  EXPECT_GT(inner, 400);
  EXPECT_GT(leaves, 10);
}

TEST(BinnedSah, SubtreesFitTheNodesTheyReserve) {
  // The subtrees built on one thread reserve their nodes in the arena first; one that outgrows
  // its reservation leaves it unused there. With m / 2 + 1 as the reservation (a tree of full
  // 4-primitive leaves, at packing 4, where trees have 0.50-0.54 m nodes) nearly every one
  // did: the arena held 2.0-4.0 times the nodes it was for on these meshes (3.8 on the dining
  // room: 16.5 MiB), which also pushed the freed-mapping cache past its limit in repeated
  // builds. Now 5/8 m: 1.25 times what a tree of m / 2 nodes needs, and the chunk's rounding —
  // so this checks that no subtree outgrew its reservation on these meshes (one that did would
  // start a second chunk: about twice the bytes). The quad-BVH's options, on 117k-328k triangles
  // (many subtrees, one chunk), regular and scattered.
  const std::vector<Mesh> meshes = {scenes::open_box(130), scenes::subdivide(scenes::city_block(6, 10.0f, 60), 1),
                                    scenes::subdivide(scenes::icosphere(5), 2), test::random_soup(150'000, 11)};
  for (const Mesh& mesh : meshes) {
    const test::PrimitiveArrays p = test::primitive_arrays(mesh);
    ASSERT_GE(p.boxes.size(), 100'000u);
    const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, BuildOptions{}, 4);
    const double nodes = double(b.nodes.size() * sizeof(BinaryNode));
    EXPECT_GT(double(b.scratch_bytes), nodes) << p.boxes.size() << " triangles";
    EXPECT_LT(double(b.scratch_bytes), 1.35 * nodes) << p.boxes.size() << " triangles, " << b.nodes.size() << " nodes";
  }
}

TEST(BinnedSah, SahNoWorseThanTheFullBinnedReferenceBuild) {
  // The quad-BVH's SAH (what `quadvis info` prints) from this builder against the previous one,
  // on curved, scattered and architectural geometry: never worse (today 0.3 to 2.3 % better).
  const auto check = [](const std::string& name, const Mesh& mesh) {
    const test::PrimitiveArrays p = test::primitive_arrays(mesh);
    const BinaryBvh tree = bvh::build_binned_sah(p.boxes, p.centroids, {}, 4);
    expect_valid_tree(tree, p, 4);
    const double now = wide_sah(tree, mesh, p);
    const BinaryBvh ref_tree = reference::build_binned_sah(p, 4, 4);
    expect_valid_tree(ref_tree, p, 4);  // the reference itself is a valid tree
    const double ref = wide_sah(ref_tree, mesh, p);
    EXPECT_LE(now, ref) << name;
    EXPECT_GT(now, 0.5 * ref) << name;  // same metric, same scale: a sanity bound on the comparison
  };
  check("city_block", scenes::city_block(4));
  check("subdivided torus", scenes::subdivide(scenes::torus(2.0f, 0.5f, 64, 32), 1));
  check("icosphere", scenes::icosphere(5));
  check("open_box", scenes::open_box(60));
  check("random soup", test::random_soup(20'000, 3));
  for (const char* name : {"armadillo.off", "cow.off", "elephant.off"})
    if (const auto path = test::real_mesh(name)) check(name, io::read_mesh(*path));
}

TEST(BinnedSah, SahOnRegularGridsWithinATenthOfAPercentOfTheReference) {
  // Regular grids are where the greedy choice of the finer top bins, though each split is at
  // least as cheap, can add up to a slightly worse tree (0.01 to 0.08 % on these): bounded.
  const auto check = [](const std::string& name, const Mesh& mesh) {
    const test::PrimitiveArrays p = test::primitive_arrays(mesh);
    const BinaryBvh tree = bvh::build_binned_sah(p.boxes, p.centroids, {}, 4);
    expect_valid_tree(tree, p, 4);
    const double now = wide_sah(tree, mesh, p);
    const double ref = wide_sah(reference::build_binned_sah(p, 4, 4), mesh, p);
    EXPECT_LE(now, 1.001 * ref) << name;
  };
  check("floor_with_wall", scenes::floor_with_wall(100));
  check("grid_plane", scenes::grid_plane(150));
  check("well", scenes::well(1.0f, 3.0f, 200));
}

TEST(BinnedSah, LargeRangesWithPiecesWhollyOnOneSideOfTheSplitPartitionCompletely) {
  // 32,768 boxes along x, so the root splits near the middle of x: ranges from 16k are
  // partitioned in parallel in pieces of 4096 (8 here), and each piece's misplaced primitives
  // are swapped with another's. Pieces 1 and 6 are wholly on the side they end up on (the
  // leftmost and the rightmost eighth of x), the others mixed at random: a piece with nothing
  // to give must not stall the swaps (each node's box must hold all of its subtree's primitives).
  std::mt19937 rng(5);
  constexpr std::uint32_t kPiece = 4096, kPieces = 8;
  std::vector<std::uint32_t> order(kPiece * kPieces);
  std::iota(order.begin(), order.end(), 0u);
  // Slot k of the x order: 0..4095 to piece 1, the last 4096 to piece 6, the rest shuffled over
  // the other six pieces.
  std::vector<std::uint32_t> mixed(order.begin() + kPiece, order.end() - kPiece);
  std::shuffle(mixed.begin(), mixed.end(), rng);
  std::vector<Aabb> boxes(order.size());
  std::size_t next = 0;
  for (std::uint32_t piece = 0; piece < kPieces; ++piece)
    for (std::uint32_t i = 0; i < kPiece; ++i) {
      const std::uint32_t slot = piece == 1 ? i : piece == 6 ? std::uint32_t(order.size()) - kPiece + i : mixed[next++];
      const float x = float(slot);
      boxes[piece * kPiece + i] = {{x, 0, 0}, {x + 0.5f, 1, 1}};
    }
  const test::PrimitiveArrays p = primitives_of(boxes);
  for (unsigned leaf : {1u, 4u}) {
    SCOPED_TRACE("leaf " + std::to_string(leaf));
    expect_valid_tree(bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, leaf), p, leaf);
  }
}

TEST(BinnedSah, LargeRangesHandTheirChildrenTheirWholeCentroidBounds) {
  // The children's centroid bounds come out of the partition (in parallel from 16k), and they
  // set the children's bins. 32,768 boxes: L at x in [0, 1], R at x in [1000, 1001], both at y
  // in [0, 1], but for S, 2,000 of R's at y in [50, 51] and first in the input (all in the first
  // piece of the root's parallel partition). The root splits L from R (on x); R's cheapest split
  // then cuts S off on y, which R's bins can only see if R's centroid bounds include S's: were
  // they R's other primitives' alone, S would share its bin with some of them.
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  constexpr std::uint32_t kS = 2000, kL = 16384, kAll = 32768;
  std::vector<Aabb> boxes;
  for (std::uint32_t i = 0; i < kAll; ++i) {
    // Input order: S, then L, then the rest of R.
    const float x = (i >= kS && i < kS + kL) ? 0.0f : 1000.0f, y = i < kS ? 50.0f : 0.0f;
    const Vec3f lo{x + 0.5f * unit(rng), y + 0.5f * unit(rng), 0.5f * unit(rng)};
    boxes.push_back({lo, lo + Vec3f{0.5f, 0.5f, 0.5f}});
  }
  const test::PrimitiveArrays p = primitives_of(boxes);
  const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {4, 16}, 4);
  expect_valid_tree(b, p, 4);
  ASSERT_FALSE(b.nodes[0].leaf());
  std::vector<std::uint32_t> s_prims(kS);
  std::iota(s_prims.begin(), s_prims.end(), 0u);
  // R: the root's child without L's first primitive; S: one of R's children.
  std::vector<std::uint32_t> left;
  subtree_prims(b, 1, left);
  const std::uint32_t r = std::find(left.begin(), left.end(), kS) != left.end() ? b.nodes[0].index : 1;
  ASSERT_FALSE(b.nodes[r].leaf());
  bool found = false;
  for (const std::uint32_t child : {r + 1, b.nodes[r].index}) {
    std::vector<std::uint32_t> prims;
    subtree_prims(b, child, prims);
    std::sort(prims.begin(), prims.end());
    found = found || prims == s_prims;
  }
  EXPECT_TRUE(found) << "no child of R holds exactly S";
}

TEST(BinnedSah, SameTreeForOneAndManyThreadsWithParallelBinningAtTheRoot) {
  // 60k primitives: the root and its children are binned in parallel and the subtrees built
  // in parallel; the tree must not depend on how the work was split. 200k: the records (9.6
  // MB), the primitives' arrays and the trees are huge-page mappings of their own
  // (big_array.hpp), and with leaves of 1 the subtrees reserve about 400,000 nodes (12.8 MB)
  // from arena chunks of at most 8 MiB: a chunk that fills starts the next. open_box(80): a
  // mesh in rows, where the parallel partition has pieces wholly on one side of a split.
  for (const Mesh& mesh : {test::random_soup(60'000, 17), test::random_soup(200'000, 17), scenes::open_box(80)}) {
    const std::size_t triangles = mesh.triangles.size();
    const test::PrimitiveArrays p = test::primitive_arrays(mesh);
    for (unsigned packing : {1u, 4u})
      for (unsigned leaf : {1u, 16u}) {
        BinaryBvh one, many;
        {
          tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
          one = bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, packing);
        }
        {
          tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 4);
          many = bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, packing);
        }
        expect_valid_tree(one, p, leaf);
        ASSERT_EQ(one.nodes.size(), many.nodes.size()) << triangles;
        EXPECT_EQ(std::memcmp(one.nodes.data(), many.nodes.data(), one.nodes.size() * sizeof(BinaryNode)), 0)
            << triangles;
        EXPECT_EQ(one.prim_index, many.prim_index) << triangles;
      }
  }
}

TEST(CollapseToWide, RefusesATreeWhosePackingWouldOverrunItsArrays) {
  // The blocks are sized before the walk and packed by other threads while it goes on, each
  // leaf's slots through a fixed array: a tree build_binned_sah cannot make — a leaf of more than
  // kMaxLeafSize primitives, a leaf reached twice so that its blocks outnumber the tree's — is
  // refused before anything is packed out of bounds.
  constexpr unsigned kMaxLeafSize = bvh::kMaxLeafSize;
  const Mesh mesh = test::random_soup(kMaxLeafSize + 1, 3);
  const auto tree = [&](std::uint32_t root_right, std::uint32_t left_count) {
    BinaryBvh b;
    b.prim_index.resize(mesh.triangles.size());
    std::iota(b.prim_index.begin(), b.prim_index.end(), 0u);
    const Aabb box{{0, 0, 0}, {1, 1, 1}};
    b.nodes.push_back({box, root_right, 0});
    b.nodes.push_back({box, 0, left_count});
    b.nodes.push_back({box, left_count, 1});
    return b;
  };
  EXPECT_NO_THROW(bvh::collapse_to_wide(tree(2, 5), mesh.positions, mesh.triangles));
  EXPECT_THROW(bvh::collapse_to_wide(tree(2, kMaxLeafSize + 1), mesh.positions, mesh.triangles), std::logic_error);
  // The root's two children both the 5-triangle leaf: 2 + 2 blocks where the tree has 2 + 1.
  EXPECT_THROW(bvh::collapse_to_wide(tree(1, 5), mesh.positions, mesh.triangles), std::logic_error);
}

TEST(CollapseToWide, SameNodesAndBlocksForOneAndManyThreadsAndEveryTriangleInOneLane) {
  // The leaves' blocks are packed on any thread, while the serial walk goes on, into places
  // the walk fixed: the arrays must not depend on the thread count, and each triangle must sit
  // in the blocks once (lanes past a leaf's count repeat its block's first triangle, so count
  // distinct ids per block).
  // (40,000 triangles: a binary tree of more than 16k nodes, whose levels for the depth limit are
  // computed in parallel.)
  const Mesh mesh = test::random_soup(40'000, 23);
  const test::PrimitiveArrays p = test::primitive_arrays(mesh);
  const BinaryBvh b = bvh::build_binned_sah(bvh::gather_primitives(mesh), {}, 4);
  ASSERT_GT(b.nodes.size(), std::size_t(1) << 14);
  bvh::WideBvh4 one, many;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = bvh::collapse_to_wide(b, mesh.positions, mesh.triangles);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 4);
    many = bvh::collapse_to_wide(b, mesh.positions, mesh.triangles);
  }
  ASSERT_EQ(one.nodes.size(), many.nodes.size());
  ASSERT_EQ(one.blocks.size(), many.blocks.size());
  EXPECT_EQ(std::memcmp(one.nodes.data(), many.nodes.data(), one.nodes.size() * sizeof(bvh::WideNode4)), 0);
  EXPECT_EQ(std::memcmp(one.blocks.data(), many.blocks.data(), one.blocks.size() * sizeof(bvh::Tri4)), 0);
  std::vector<int> seen(mesh.triangles.size(), 0);
  for (const bvh::Tri4& block : many.blocks)
    for (int lane = 0; lane < 4; ++lane) {
      bool repeat = false;
      for (int k = 0; k < lane; ++k) repeat |= block.id[k] == block.id[lane];
      if (!repeat) ++seen[block.id[lane]];
    }
  for (std::uint32_t t : p.triangle) ASSERT_EQ(seen[t], 1) << "triangle " << t;
}

// ---------------------------------------------------------------------------------------------
// The collapse's depth limit, against brute force on binary trees built by hand.

/// A binary tree in the builder's layout (depth first, left child next) with one triangle a
/// leaf, whose box is the leaf's: a fixture for collapse_to_wide alone.
struct HandTree {
  BinaryBvh bvh;  ///< prim_index: the mesh's triangles, as collapse_to_wide takes it
  Mesh mesh;

  std::uint32_t leaf(Vec3f lo, Vec3f hi) {
    const std::uint32_t v = std::uint32_t(mesh.positions.size());
    mesh.positions.insert(mesh.positions.end(), {lo, hi, {lo.x, hi.y, hi.z}});
    const std::uint32_t prim = std::uint32_t(mesh.triangles.size());
    mesh.triangles.push_back({v, v + 1, v + 2});
    bvh.prim_index.push_back(prim);
    const std::uint32_t self = std::uint32_t(bvh.nodes.size());
    BinaryNode n;
    n.bounds.extend(lo);
    n.bounds.extend(hi);
    n.index = prim;
    n.count = 1;
    bvh.nodes.push_back(n);
    return self;
  }
  /// An inner node over two subtrees made by `left` and `right` (called in that order).
  template <class L, class R>
  std::uint32_t inner(L left, R right) {
    const std::uint32_t self = std::uint32_t(bvh.nodes.size());
    bvh.nodes.push_back({});
    const std::uint32_t l = left();
    const std::uint32_t r = right();
    BinaryNode n;
    n.bounds = bvh.nodes[l].bounds;
    n.bounds.extend(bvh.nodes[r].bounds);
    n.index = r;
    bvh.nodes[self] = n;
    return self;
  }
};

/// Four leaves in a balanced subtree spanning [o, o + s]^3, the quarters along x.
std::uint32_t balanced_four(HandTree& t, Vec3f o, float s) {
  const auto quarter = [&](int q) {
    return [&t, o, s, q] {
      return t.leaf({o.x + s * 0.25f * float(q), o.y, o.z}, {o.x + s * 0.25f * float(q + 1), o.y + s, o.z + s});
    };
  };
  return t.inner([&] { return t.inner(quarter(0), quarter(1)); }, [&] { return t.inner(quarter(2), quarter(3)); });
}

/// Level k of a chain: a wide balanced subtree beside the (much smaller) rest of the chain,
/// nested in a corner of it — the shape that leads the area-greedy collapse one wide level down
/// per binary level: the balanced side is always wider, so it is opened, and the rest stays a slot.
std::uint32_t nested_chain(HandTree& t, int k, int levels) {
  const float s = std::ldexp(1.0f, -2 * k);
  if (k == levels) return t.leaf({0, 0, 0}, {s, s, s});
  return t.inner([&] { return balanced_four(t, {s * 0.25f, 0, 0}, s * 0.75f); },
                 [&] { return nested_chain(t, k + 1, levels); });
}

/// Levels of the wide node made from inner node i at the fewest, by trying every set of at most
/// four slots reachable from its two children by opening inner ones (a leaf slot counts 1, an
/// inner slot 1 + its own fewest).
int fewest_levels(const BinaryBvh& b, std::uint32_t i, std::vector<int>& memo) {
  if (memo[i] >= 0) return memo[i];
  const auto below_slot = [&](std::uint32_t s) { return b.nodes[s].leaf() ? 1 : 1 + fewest_levels(b, s, memo); };
  std::vector<std::vector<std::uint32_t>> todo{{i + 1, b.nodes[i].index}};
  int best = std::numeric_limits<int>::max();
  while (!todo.empty()) {
    const std::vector<std::uint32_t> cut = todo.back();
    todo.pop_back();
    int worst = 0;
    for (std::uint32_t s : cut) worst = std::max(worst, below_slot(s));
    best = std::min(best, worst);
    if (cut.size() == 4) continue;
    for (std::size_t k = 0; k < cut.size(); ++k) {
      if (b.nodes[cut[k]].leaf()) continue;
      std::vector<std::uint32_t> next = cut;
      next[k] = cut[k] + 1;
      next.push_back(b.nodes[cut[k]].index);
      todo.push_back(next);
    }
  }
  return memo[i] = best;
}

/// The collapse by area alone (opening the widest inner slot while there are fewer than four):
/// its depth (root = 0, as BvhStats) and wide nodes.
std::pair<int, std::size_t> greedy_collapse(const BinaryBvh& b, std::uint32_t i) {
  std::vector<std::uint32_t> kids{i + 1, b.nodes[i].index};
  while (kids.size() < 4) {
    int widest = -1;
    float area = -1.0f;
    for (std::size_t k = 0; k < kids.size(); ++k)
      if (!b.nodes[kids[k]].leaf() && b.nodes[kids[k]].bounds.half_area() > area) {
        widest = int(k);
        area = b.nodes[kids[k]].bounds.half_area();
      }
    if (widest < 0) break;
    const std::uint32_t open = kids[std::size_t(widest)];
    kids[std::size_t(widest)] = open + 1;
    kids.push_back(b.nodes[open].index);
  }
  int depth = 0;
  std::size_t nodes = 1;
  for (std::uint32_t k : kids) {
    if (b.nodes[k].leaf()) {
      depth = std::max(depth, 1);
      continue;
    }
    const auto [d, n] = greedy_collapse(b, k);
    depth = std::max(depth, 1 + d);
    nodes += n;
  }
  return {depth, nodes};
}

TEST(CollapseToWide, NoDeeperThanTwoLevelsBelowTheShallowestCollapseOnANestedChain) {
  for (int levels : {6, 12, 20}) {
    SCOPED_TRACE("levels " + std::to_string(levels));
    HandTree t;
    nested_chain(t, 0, levels);
    std::vector<int> memo(t.bvh.nodes.size(), -1);
    const int fewest = fewest_levels(t.bvh, 0, memo);
    const int greedy = greedy_collapse(t.bvh, 0).first;
    const bvh::WideBvh4 w = bvh::collapse_to_wide(t.bvh, t.mesh.positions, t.mesh.triangles);
    const BvhStats s = bvh::wide_stats(w.nodes, w.blocks.size(), t.mesh.triangles.size());
    // By area alone it would go deeper than the limit, and it goes as deep as the limit lets it:
    // exactly two levels below the fewest (which pins the slack and the limit's boundary).
    EXPECT_GT(greedy, fewest + 2);
    EXPECT_EQ(int(s.max_leaf_depth), fewest + 2);
    // Every triangle in one leaf slot, once.
    std::vector<int> seen(t.mesh.triangles.size(), 0);
    for (const bvh::Tri4& block : w.blocks) ++seen[block.id[0]];
    for (std::size_t k = 0; k < seen.size(); ++k) EXPECT_EQ(seen[k], 1) << "triangle " << k;
  }
}

TEST(CollapseToWide, TheAreaGreedyChoiceWhereverItStaysWithinTheDepthLimit) {
  // On the builder's trees of these meshes the area-greedy collapse is within two levels of the
  // shallowest, so the limit never overrules it: the same depth and the same nodes. (open_box(80):
  // 64k triangles, a binary tree large enough for the levels to be computed in parallel.)
  const std::vector<Mesh> meshes = {test::random_soup(20'000, 5), scenes::city_block(3), scenes::icosphere(4),
                                    scenes::floor_with_wall(40), scenes::open_box(80)};
  for (const Mesh& mesh : meshes) {
    const test::PrimitiveArrays p = test::primitive_arrays(mesh);
    const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {}, 4);
    std::vector<int> memo(b.nodes.size(), -1);
    const int fewest = fewest_levels(b, 0, memo);
    const auto [greedy_depth, greedy_nodes] = greedy_collapse(b, 0);
    SCOPED_TRACE("triangles " + std::to_string(p.triangle.size()) + " fewest " + std::to_string(fewest));
    ASSERT_LE(greedy_depth, fewest + 2);
    const bvh::WideBvh4 w = bvh::collapse_to_wide(test::with_mesh_triangles(b, p), mesh.positions, mesh.triangles);
    const BvhStats s = bvh::wide_stats(w.nodes, w.blocks.size(), p.triangle.size());
    EXPECT_EQ(int(s.max_leaf_depth), greedy_depth);
    EXPECT_EQ(w.nodes.size(), greedy_nodes);
  }
}

TEST(GatherPrimitives, BoxesAndCentroidsBitForBitThoseOfAabbExtendEvenForSignedZeros) {
  // gather_primitives computes the boxes three lanes at once; the tree depends on their bits,
  // so they must be Aabb::extend's and Aabb::center's exactly, -0 against +0 included.
  Mesh mesh = test::random_soup(2'000, 29);
  const float zeros[] = {0.0f, -0.0f};
  for (std::size_t v = 0; v < mesh.positions.size(); v += 3) mesh.positions[v].y = zeros[(v / 3) % 2];
  for (std::size_t v = 1; v < mesh.positions.size(); v += 5) mesh.positions[v].y = zeros[(v / 5) % 2];
  const test::PrimitiveArrays p = test::primitive_arrays(mesh);
  ASSERT_GT(p.triangle.size(), 1'900u);
  for (std::size_t i = 0; i < p.triangle.size(); ++i) {
    Aabb b;
    for (std::uint32_t v : mesh.triangles[p.triangle[i]]) b.extend(mesh.positions[v]);
    const Vec3f c = b.center();
    ASSERT_TRUE(same_box(p.boxes[i], b)) << "primitive " << i;
    ASSERT_EQ(std::memcmp(&p.centroids[i], &c, sizeof(Vec3f)), 0) << "primitive " << i;
  }
}

TEST(GatherPrimitives, SkipsZeroAreaTrianglesInEveryChunkAndKeepsMeshOrder) {
  // The records are written in parallel, chunk by chunk of the mesh, each chunk from where the
  // counts before it end: zero-area triangles at the first and last triangle, on both sides of
  // chunk borders, a whole chunk of them and a run across a border must leave every other
  // triangle once, in mesh order, each record with its triangle's index as id and its box and
  // centroid.
  Mesh mesh = test::random_soup(70'000, 31);
  const std::size_t n = mesh.triangles.size();
  const auto flatten_triangle = [&](std::size_t t) { mesh.triangles[t][2] = mesh.triangles[t][1]; };
  for (const std::size_t t : {std::size_t(0), std::size_t(1), std::size_t(16'383), std::size_t(16'384), n - 1})
    flatten_triangle(t);
  for (std::size_t t = 2 * 16'384; t < 3 * 16'384; ++t) flatten_triangle(t);  // the third chunk, all of it
  for (std::size_t t = 4 * 16'384 - 7; t < 4 * 16'384 + 5; ++t) flatten_triangle(t);
  std::vector<std::uint32_t> expected;
  for (std::size_t t = 0; t < n; ++t)
    if (!is_degenerate(mesh, t)) expected.push_back(std::uint32_t(t));
  ASSERT_EQ(expected.size(), n - 5 - 16'384 - 12);
  const bvh::PrimRefs refs = bvh::gather_primitives(mesh);
  ASSERT_EQ(refs.size(), expected.size());
  for (std::size_t i = 0; i < refs.size(); ++i) {
    const bvh::PrimRef& r = refs[i];
    Aabb b;
    for (std::uint32_t v : mesh.triangles[expected[i]]) b.extend(mesh.positions[v]);
    const Vec3f c = b.center();
    const float lo[4] = {b.lo.x, b.lo.y, b.lo.z, 0.0f}, hi[4] = {b.hi.x, b.hi.y, b.hi.z, 0.0f}, cen[3] = {c.x, c.y, c.z};
    ASSERT_EQ(r.id, expected[i]) << "primitive " << i;
    ASSERT_EQ(std::memcmp(r.lo, lo, sizeof lo), 0) << "primitive " << i;
    ASSERT_EQ(std::memcmp(r.hi, hi, sizeof hi), 0) << "primitive " << i;
    ASSERT_EQ(std::memcmp(r.c, cen, sizeof cen), 0) << "primitive " << i;
  }
}

TEST(BinnedSah, TheRecordsBuildTheTreeTheirBoxesAndCentroidsBuild) {
  // Qbvh::build and Bvh2::build hand gather_primitives' records to the builder; the tests build
  // from boxes and centroids. Both entries must make the same tree, bit for bit, at both packings
  // (and so every test of the one holds for the other), the records' prim_index naming the mesh's
  // triangles where the arrays' names positions in them: on meshes with coincident centroids
  // (ties broken by id), zero-area triangles and enough triangles for the parallel top.
  Mesh degenerate = test::random_soup(30'000, 37);
  for (std::size_t t = 0; t < degenerate.triangles.size(); t += 7) degenerate.triangles[t][2] = degenerate.triangles[t][0];
  const std::vector<Mesh> meshes = {scenes::open_box(90), scenes::floor_with_wall(60), std::move(degenerate)};
  for (const Mesh& mesh : meshes)
    for (const unsigned packing : {1u, 4u}) {
      const test::PrimitiveArrays a = test::primitive_arrays(mesh);
      SCOPED_TRACE(std::to_string(a.triangle.size()) + " triangles, packing " + std::to_string(packing));
      const BinaryBvh from_arrays = bvh::build_binned_sah(a.boxes, a.centroids, {}, packing);
      const BinaryBvh from_records = bvh::build_binned_sah(bvh::gather_primitives(mesh), {}, packing);
      ASSERT_EQ(from_records.nodes.size(), from_arrays.nodes.size());
      EXPECT_EQ(std::memcmp(from_records.nodes.data(), from_arrays.nodes.data(),
                            from_arrays.nodes.size() * sizeof(BinaryNode)),
                0);
      EXPECT_EQ(from_records.prim_index, test::with_mesh_triangles(from_arrays, a).prim_index);
      EXPECT_GT(from_arrays.nodes.size(), 1000u);
    }
}

TEST(BinnedSah, DepthStaysWithinTheCapOnAGeometricSeries) {
  // Boxes at 2^-i, each half the size of the one before: the SAH peels one box per level, so
  // without the cap the tree would be about 120 deep.
  std::vector<Aabb> boxes;
  for (int i = 0; i < 120; ++i) {
    const float x = std::ldexp(1.0f, -i);
    boxes.push_back({{x, 0, 0}, {x + 0.25f * x, 0.25f * x, 0.25f * x}});
  }
  const test::PrimitiveArrays p = primitives_of(boxes);
  for (unsigned leaf : {1u, 4u}) {
    const BinaryBvh b = bvh::build_binned_sah(p.boxes, p.centroids, {leaf, 16}, 1);
    const std::size_t depth = expect_valid_tree(b, p, leaf);
    EXPECT_GT(depth, std::size_t(bvh::kMaxBinaryDepth - 33));  // the SAH went deep: the cap was needed
    EXPECT_LE(depth, std::size_t(bvh::kMaxBinaryDepth));
  }
}

/// Fills [p, p + bytes) with a pattern of `seed` and checks it is still there.
void fill(unsigned char* p, std::size_t bytes, unsigned seed) {
  for (std::size_t i = 0; i < bytes; ++i) p[i] = static_cast<unsigned char>(seed * 31 + i);
}
bool intact(const unsigned char* p, std::size_t bytes, unsigned seed) {
  for (std::size_t i = 0; i < bytes; ++i)
    if (p[i] != static_cast<unsigned char>(seed * 31 + i)) return false;
  return true;
}

TEST(BigArray, FreedMappingsAreReusedUpToTheCachesBoundsOldestLeavingFirst) {
  if (!bvh::kOwnMappings) GTEST_SKIP() << "arrays come from malloc here (AddressSanitizer, or not Linux)";
  const std::size_t mib = std::size_t(1) << 20;
  release_build_memory();  // what earlier tests left
  EXPECT_EQ(bvh::take_kept_mapping(bvh::kHugeArrayMin), nullptr);
  void* a = bvh::allocate_big(4 * mib, 64);
  static_cast<unsigned char*>(a)[4 * mib - 1] = 7;
  bvh::free_big(a, 4 * mib);
  void* b = bvh::allocate_big(3 * mib + 5, 64);  // the kept 4 MiB mapping, cut to 3 MiB + 1 page
  EXPECT_EQ(b, a);
  static_cast<unsigned char*>(b)[3 * mib + 4] = 1;
  bvh::free_big(b, 3 * mib + 5);
  void* c = bvh::allocate_big(5 * mib, 64);  // larger than anything kept: a new mapping
  EXPECT_NE(c, a);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(c) % bvh::kHugePage, 0u);
  bvh::free_big(c, 5 * mib);
  EXPECT_FALSE(bvh::keep_mapping(nullptr, bvh::kCachedMappingMax + 4096)) << "too long to keep";
  // Filling the cache with 30 MiB arrays: once over kMappingCacheMax, the oldest go.
  std::vector<void*> big;
  for (int i = 0; i < 4; ++i) big.push_back(bvh::allocate_big(30 * mib, 64));
  for (void* p : big) bvh::free_big(p, 30 * mib);
  std::vector<void*> again;
  while (void* p = bvh::take_kept_mapping(30 * mib)) again.push_back(p);
  EXPECT_EQ(again.size(), bvh::kMappingCacheMax / (30 * mib));
  for (std::size_t i = 0; i < again.size(); ++i)
    EXPECT_EQ(again[i] == big[3] || again[i] == big[2], true) << "the newest are kept";
  for (void* p : again) munmap(p, 30 * mib);
  // What release_build_memory (bvh.hpp) lets go.
  bvh::free_big(bvh::allocate_big(3 * mib, 64), 3 * mib);
  release_build_memory();
  EXPECT_EQ(bvh::take_kept_mapping(bvh::kHugeArrayMin), nullptr);
}

TEST(BigArray, SmallAndLargeArraysAreAlignedWritableAndKeepTheirContents) {
  const std::size_t mib = std::size_t(1) << 20;
  const std::vector<std::size_t> sizes{0, 1, 100, 4096, 2 * mib - 1, 2 * mib, 2 * mib + 1, 8 * mib, 21 * mib + 123};
  std::vector<unsigned char*> arrays;
  for (unsigned i = 0; i < sizes.size(); ++i) {
    auto* a = static_cast<unsigned char*>(bvh::allocate_big(sizes[i], 64));
    ASSERT_NE(a, nullptr);
    const std::uintptr_t align = bvh::kOwnMappings && sizes[i] >= bvh::kHugeArrayMin ? bvh::kHugePage : 64;
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(a) % align, 0u) << sizes[i] << " bytes";
    fill(a, sizes[i], i);
    arrays.push_back(a);
  }
  for (unsigned i = 0; i < sizes.size(); ++i) {
    EXPECT_TRUE(intact(arrays[i], sizes[i], i)) << sizes[i] << " bytes";
    bvh::free_big(arrays[i], sizes[i]);
  }
  bvh::BigVector<double> v(3 * mib);  // 24 MiB, through BigAllocator
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(v.data()) % (bvh::kOwnMappings ? bvh::kHugePage : 64), 0u);
  v.back() = 1.5;
  v.resize(5 * mib, 2.5);  // grows: a new mapping, the old one unmapped
  EXPECT_EQ(v[3 * mib - 1], 1.5);
  EXPECT_EQ(v.back(), 2.5);
}

TEST(BigArray, LargeArraysAreAdvisedAsTransparentHugePages) {
  // Linux: the kernel lists a mapping advised MADV_HUGEPAGE as "THPeligible: 1" in smaps when
  // THP is "madvise" or "always" (under "never" nothing is, and there is nothing to check).
  if (!bvh::kOwnMappings) GTEST_SKIP() << "large arrays come from malloc here (not Linux, or AddressSanitizer)";
  std::ifstream mode("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string modes;
  if (!mode || !std::getline(mode, modes) || modes.find("[never]") != std::string::npos)
    GTEST_SKIP() << "transparent huge pages are off here";
  const std::size_t bytes = bvh::kHugeArrayMin + 12345;
  void* a = bvh::allocate_big(bytes, 64);
  const auto at = reinterpret_cast<std::uintptr_t>(a);
  std::ifstream smaps("/proc/self/smaps");
  ASSERT_TRUE(smaps) << "no /proc/self/smaps";
  std::string line;
  bool inside = false, found = false;
  while (std::getline(smaps, line)) {
    std::uintptr_t lo = 0, hi = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> lo >> dash >> hi && dash == '-') {
      inside = lo <= at && at < hi;
      if (inside) {
        EXPECT_GE(hi - at, bytes);
      }
    } else if (inside && line.rfind("THPeligible:", 0) == 0) {
      found = true;
      EXPECT_NE(line.find('1'), std::string::npos) << line;
    }
  }
  bvh::free_big(a, bytes);
  EXPECT_TRUE(found) << "no THPeligible line for the mapping";
}

TEST(BigArena, CarvesAlignedPiecesThatNeverOverlapAcrossChunks) {
  bvh::BigArena arena(1000);  // small chunks: most requests below start a new one
  std::mt19937 rng(5);
  struct Piece {
    unsigned char* p;
    std::size_t bytes;
  };
  std::vector<Piece> pieces;
  for (unsigned i = 0; i < 400; ++i) {
    const std::size_t bytes = i % 50 == 0 ? 5000 : 1 + rng() % 300;  // some larger than a chunk
    const std::size_t align = std::size_t(1) << (rng() % 7);        // 1..64
    auto* p = static_cast<unsigned char*>(arena.allocate(bytes, align));
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % align, 0u);
    fill(p, bytes, i);
    pieces.push_back({p, bytes});
  }
  for (unsigned i = 0; i < pieces.size(); ++i) EXPECT_TRUE(intact(pieces[i].p, pieces[i].bytes, i)) << "piece " << i;
  // As the builder uses it: vectors that grow past what they reserved.
  std::pmr::vector<BinaryNode> a(&arena), b(&arena);
  a.reserve(3);
  for (std::uint32_t i = 0; i < 100; ++i) {
    a.push_back({{}, i, 1});
    b.push_back({{}, 1000 + i, 1});
  }
  for (std::uint32_t i = 0; i < 100; ++i) {
    EXPECT_EQ(a[i].index, i);
    EXPECT_EQ(b[i].index, 1000 + i);
  }
}

}  // namespace
}  // namespace quadvis
