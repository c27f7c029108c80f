#include "bvh/build_binned_sah.hpp"

#include "bvh/wide_node.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <limits>
#include <memory>
#include <stdexcept>

namespace quadvis::bvh {
namespace {

constexpr unsigned kMaxBins = 64;
// Ranges at least this large are binned in parallel, and their two halves built in parallel.
constexpr std::size_t kParallelBinning = 1u << 16;
constexpr std::size_t kParallelSubtree = 1u << 12;
// Past this depth, median splits only: log2(2^32) more levels at most keeps the depth
// within kMaxBinaryDepth, which bounds the traversal stacks.
constexpr int kSahDepthLimit = kMaxBinaryDepth - 33;

struct BuildNode {
  Aabb bounds;
  std::uint32_t begin = 0, end = 0;
  std::unique_ptr<BuildNode> left, right;
};

struct Bin {
  Aabb bounds;
  std::uint32_t count = 0;
};
using Bins = std::array<std::array<Bin, kMaxBins>, 3>;

struct BinMapping {
  Vec3f lo;
  Vec3f scale;  // bins / extent per axis, 0 where the extent is 0
  unsigned bins;
  unsigned bin(Vec3f c, int axis) const {
    const float f = (c[axis] - lo[axis]) * scale[axis];
    // f can round up to `bins` for the largest centroid; clamp.
    const auto b = static_cast<unsigned>(std::max(0.0f, f));
    return std::min(b, bins - 1);
  }
};

struct Context {
  std::span<const Aabb> boxes;
  std::span<const Vec3f> centroids;
  std::vector<std::uint32_t>& prims;
  unsigned max_leaf;
  unsigned bins;
  unsigned packing;
  /// Triangle tests a leaf of n primitives costs: one per packed group of `packing`.
  double tests(std::uint32_t n) const { return double((n + packing - 1) / packing); }
};

Aabb centroid_bounds(const Context& ctx, std::uint32_t begin, std::uint32_t end, Aabb* bounds) {
  Aabb cb, b;
  for (std::uint32_t i = begin; i < end; ++i) {
    const std::uint32_t p = ctx.prims[i];
    cb.extend(ctx.centroids[p]);
    b.extend(ctx.boxes[p]);
  }
  *bounds = b;
  return cb;
}

void bin_range(const Context& ctx, const BinMapping& map, std::uint32_t begin, std::uint32_t end,
               Bins& bins) {
  for (std::uint32_t i = begin; i < end; ++i) {
    const std::uint32_t p = ctx.prims[i];
    const Vec3f c = ctx.centroids[p];
    for (int axis = 0; axis < 3; ++axis) {
      Bin& bin = bins[axis][map.bin(c, axis)];
      bin.bounds.extend(ctx.boxes[p]);
      ++bin.count;
    }
  }
}

// Box unions and counts are exact and order-independent, so parallel binning gives the
// same bins as sequential binning.
Bins bin_all(const Context& ctx, const BinMapping& map, std::uint32_t begin, std::uint32_t end) {
  if (end - begin < kParallelBinning) {
    Bins bins{};
    bin_range(ctx, map, begin, end, bins);
    return bins;
  }
  return tbb::parallel_reduce(
      tbb::blocked_range<std::uint32_t>(begin, end, 1u << 14), Bins{},
      [&](const tbb::blocked_range<std::uint32_t>& r, Bins bins) {
        bin_range(ctx, map, r.begin(), r.end(), bins);
        return bins;
      },
      [&](Bins a, const Bins& b) {
        for (int axis = 0; axis < 3; ++axis)
          for (unsigned k = 0; k < map.bins; ++k) {
            a[axis][k].bounds.extend(b[axis][k].bounds);
            a[axis][k].count += b[axis][k].count;
          }
        return a;
      });
}

struct Split {
  int axis = -1;
  unsigned bin = 0;  // primitives in bins < bin go left
  double cost = std::numeric_limits<double>::infinity();
};

Split best_split(const Context& ctx, const Bins& bins, unsigned nbins, const Aabb& cb) {
  Split best;
  for (int axis = 0; axis < 3; ++axis) {
    if (!(cb.hi[axis] > cb.lo[axis])) continue;
    // Sweep from the right to get the right-side areas and counts, then from the left.
    std::array<double, kMaxBins> right_cost{};
    std::array<std::uint32_t, kMaxBins> right_count{};
    Aabb acc;
    std::uint32_t count = 0;
    for (unsigned k = nbins - 1; k > 0; --k) {
      acc.extend(bins[axis][k].bounds);
      count += bins[axis][k].count;
      right_cost[k] = double(acc.half_area()) * ctx.tests(count);
      right_count[k] = count;
    }
    acc = Aabb{};
    count = 0;
    for (unsigned k = 1; k < nbins; ++k) {
      acc.extend(bins[axis][k - 1].bounds);
      count += bins[axis][k - 1].count;
      const double cost = double(acc.half_area()) * ctx.tests(count) + right_cost[k];
      if (count > 0 && right_count[k] > 0 && cost < best.cost) best = {axis, k, cost};
    }
  }
  return best;
}

// Splits [begin, end) at its median along the widest centroid axis (or by index when all
// centroids coincide): the fallback that guarantees progress and bounded depth.
std::uint32_t median_split(const Context& ctx, std::uint32_t begin, std::uint32_t end, const Aabb& cb) {
  const std::uint32_t mid = begin + (end - begin) / 2;
  const Vec3f e = cb.extent();
  const int axis = (e.x >= e.y && e.x >= e.z) ? 0 : (e.y >= e.z ? 1 : 2);
  if (e[axis] > 0) {
    // Ties broken by primitive index: a total order, so the result is deterministic.
    std::nth_element(ctx.prims.begin() + begin, ctx.prims.begin() + mid, ctx.prims.begin() + end,
                     [&](std::uint32_t a, std::uint32_t b) {
                       const float ca = ctx.centroids[a][axis], cb2 = ctx.centroids[b][axis];
                       return ca < cb2 || (ca == cb2 && a < b);
                     });
  }
  return mid;
}

std::unique_ptr<BuildNode> build_range(const Context& ctx, std::uint32_t begin, std::uint32_t end,
                                       int depth) {
  auto node = std::make_unique<BuildNode>();
  node->begin = begin;
  node->end = end;
  const Aabb cb = centroid_bounds(ctx, begin, end, &node->bounds);
  const std::uint32_t n = end - begin;
  if (n <= 1) return node;

  std::uint32_t mid = begin;
  bool split = false;
  if (depth < kSahDepthLimit) {
    BinMapping map{cb.lo, {}, ctx.bins};
    for (int axis = 0; axis < 3; ++axis) {
      const float extent = cb.hi[axis] - cb.lo[axis];
      // Slightly less than bins/extent so that the largest centroid stays below `bins`.
      map.scale[axis] = extent > 0 ? float(ctx.bins) * (1.0f - 1e-6f) / extent : 0.0f;
    }
    const Bins bins = bin_all(ctx, map, begin, end);
    const Split s = best_split(ctx, bins, ctx.bins, cb);
    if (s.axis >= 0) {
      const double leaf_cost = double(node->bounds.half_area()) * ctx.tests(n) * kSahTriangleCost;
      const double split_cost =
          double(node->bounds.half_area()) * kSahNodeCost + s.cost * kSahTriangleCost;
      if (n <= ctx.max_leaf && leaf_cost <= split_cost) return node;
      const auto it = std::partition(ctx.prims.begin() + begin, ctx.prims.begin() + end,
                                     [&](std::uint32_t p) { return map.bin(ctx.centroids[p], s.axis) < s.bin; });
      mid = std::uint32_t(it - ctx.prims.begin());
      split = mid > begin && mid < end;
    }
  }
  if (!split) {
    if (n <= ctx.max_leaf) return node;
    mid = median_split(ctx, begin, end, cb);
  }
  if (n >= kParallelSubtree) {
    tbb::parallel_invoke([&] { node->left = build_range(ctx, begin, mid, depth + 1); },
                         [&] { node->right = build_range(ctx, mid, end, depth + 1); });
  } else {
    node->left = build_range(ctx, begin, mid, depth + 1);
    node->right = build_range(ctx, mid, end, depth + 1);
  }
  return node;
}

void flatten(const BuildNode& b, std::vector<BinaryNode>& out) {
  const std::size_t self = out.size();
  out.push_back({b.bounds, b.begin, b.left ? 0u : b.end - b.begin});
  if (!b.left) return;
  flatten(*b.left, out);
  out[self].index = std::uint32_t(out.size());
  flatten(*b.right, out);
}

}  // namespace

BinaryBvh build_binned_sah(std::span<const Aabb> boxes, std::span<const Vec3f> centroids,
                           const BuildOptions& options, unsigned leaf_packing) {
  if (leaf_packing < 1) throw std::invalid_argument("leaf_packing must be at least 1");
  if (options.max_leaf_size < 1 || options.max_leaf_size > 16)
    throw std::invalid_argument("max_leaf_size must be in 1..16");
  if (options.bins < 2 || options.bins > kMaxBins) throw std::invalid_argument("bins must be in 2..64");
  if (boxes.size() != centroids.size()) throw std::invalid_argument("boxes and centroids differ in size");
  if (boxes.size() >= kLeafBit) throw std::invalid_argument("too many primitives for the BVH index range");
  BinaryBvh bvh;
  bvh.prim_index.resize(boxes.size());
  for (std::uint32_t i = 0; i < bvh.prim_index.size(); ++i) bvh.prim_index[i] = i;
  if (boxes.empty()) return bvh;
  Context ctx{boxes, centroids, bvh.prim_index, options.max_leaf_size, options.bins, leaf_packing};
  const auto root = build_range(ctx, 0, std::uint32_t(boxes.size()), 0);
  bvh.nodes.reserve(2 * boxes.size());
  flatten(*root, bvh.nodes);
  return bvh;
}

}  // namespace quadvis::bvh
