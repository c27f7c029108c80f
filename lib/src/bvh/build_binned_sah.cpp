#include "bvh/build_binned_sah.hpp"

#include "bvh/wide_node.hpp"
#include "simd/vfloat4_sse41.hpp"

#include <quadvis/error.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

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

/// A box in two SSE registers (lane 3 unused), for the builder's inner loops: one min and one
/// max per union instead of six scalar compares. SSE4.1 is the baseline of every build.
struct Box {
  using VF = simd::VFloat4<simd::Sse41>;
  VF lo, hi;
  static Box empty() { return {VF::broadcast(INFINITY), VF::broadcast(-INFINITY)}; }
  /// An Aabb's six floats, loaded without reading past them (the second load starts at lo.z).
  static Box of(const Aabb& b) {
    const float* f = &b.lo.x;
    const __m128 tail = _mm_loadu_ps(f + 2);  // lo.z hi.x hi.y hi.z
    return {{_mm_loadu_ps(f)}, {_mm_shuffle_ps(tail, tail, _MM_SHUFFLE(3, 3, 2, 1))}};
  }
  void extend(const Box& b) {
    lo = vmin(lo, b.lo);
    hi = vmax(hi, b.hi);
  }
  /// Aabb::half_area() of a non-empty box, with the same float operations in the same order.
  float half_area() const {
    alignas(16) float e[4];
    (hi - lo).store(e);
    return e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
  }
  Aabb aabb() const {
    alignas(16) float l[4], h[4];
    lo.store(l);
    hi.store(h);
    return {{l[0], l[1], l[2]}, {h[0], h[1], h[2]}};
  }
};

struct Bin {
  Box bounds;
  std::uint32_t count;
};
/// Only the first `bins` of each axis are used, and only those are cleared.
struct Bins {
  Bin bin[3][kMaxBins];
  explicit Bins(unsigned bins) {
    for (auto& axis : bin)
      for (unsigned k = 0; k < bins; ++k) axis[k] = {Box::empty(), 0};
  }
};

struct BinMapping {
  Vec3f lo;
  Vec3f scale;  // bins / extent per axis, 0 where the extent is 0
  unsigned bins;
  unsigned bin(Vec3f c, int axis) const {
    const float f = (c[axis] - lo[axis]) * scale[axis];
    // f can round up to `bins` for the largest centroid, and is inf or NaN when the extent is
    // subnormal (the scale overflows): clamp before converting (found by fuzzing; converting
    // an out-of-range float is undefined).
    if (!(f > 0.0f)) return 0;
    if (f >= float(bins - 1)) return bins - 1;
    return static_cast<unsigned>(f);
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

/// The bounds of a range's boxes and of its centroids.
struct RangeBounds {
  Aabb boxes, centroids;
};

RangeBounds range_bounds(const Context& ctx, std::uint32_t begin, std::uint32_t end) {
  RangeBounds r;
  for (std::uint32_t i = begin; i < end; ++i) {
    const std::uint32_t p = ctx.prims[i];
    r.centroids.extend(ctx.centroids[p]);
    r.boxes.extend(ctx.boxes[p]);
  }
  return r;
}

/// Moves the primitives of [begin, end) whose centroid falls in a bin below `split` on `axis`
/// to the front; returns where the others start. The centroid bounds of both sides come out
/// of the same pass, and their box bounds from the bins, so no node needs a pass of its own.
std::uint32_t partition(const Context& ctx, const BinMapping& map, int axis, unsigned split,
                        std::uint32_t begin, std::uint32_t end, Aabb& left_centroids,
                        Aabb& right_centroids) {
  auto& prims = ctx.prims;
  const auto left = [&](std::uint32_t p) { return map.bin(ctx.centroids[p], axis) < split; };
  std::uint32_t i = begin, j = end;
  for (;;) {
    while (i < j && left(prims[i])) left_centroids.extend(ctx.centroids[prims[i++]]);
    while (i < j && !left(prims[j - 1])) right_centroids.extend(ctx.centroids[prims[--j]]);
    if (i >= j) return i;
    std::swap(prims[i], prims[j - 1]);
  }
}

void bin_range(const Context& ctx, const BinMapping& map, std::uint32_t begin, std::uint32_t end,
               Bins& bins) {
  for (std::uint32_t i = begin; i < end; ++i) {
    const std::uint32_t p = ctx.prims[i];
    const Vec3f c = ctx.centroids[p];
    const Box box = Box::of(ctx.boxes[p]);
    for (int axis = 0; axis < 3; ++axis) {
      Bin& bin = bins.bin[axis][map.bin(c, axis)];
      bin.bounds.extend(box);
      ++bin.count;
    }
  }
}

// Box unions and counts are exact and order-independent, so parallel binning gives the
// same bins as sequential binning.
// Bins are filled in place: a returned Bins would be copied (kilobytes a node).
void bin_all(const Context& ctx, const BinMapping& map, std::uint32_t begin, std::uint32_t end, Bins& bins) {
  if (end - begin < kParallelBinning) {
    bin_range(ctx, map, begin, end, bins);
    return;
  }
  bins = tbb::parallel_reduce(
      tbb::blocked_range<std::uint32_t>(begin, end, 1u << 14), Bins(map.bins),
      [&](const tbb::blocked_range<std::uint32_t>& r, Bins acc) {
        bin_range(ctx, map, r.begin(), r.end(), acc);
        return acc;
      },
      [&](Bins a, const Bins& b) {
        for (int axis = 0; axis < 3; ++axis)
          for (unsigned k = 0; k < map.bins; ++k) {
            a.bin[axis][k].bounds.extend(b.bin[axis][k].bounds);
            a.bin[axis][k].count += b.bin[axis][k].count;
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
    // A side with no primitive has an empty box, of area 0.
    const auto area = [](const Box& b, std::uint32_t count) { return count ? double(b.half_area()) : 0.0; };
    Box acc = Box::empty();
    std::uint32_t count = 0;
    for (unsigned k = nbins - 1; k > 0; --k) {
      acc.extend(bins.bin[axis][k].bounds);
      count += bins.bin[axis][k].count;
      right_cost[k] = area(acc, count) * ctx.tests(count);
      right_count[k] = count;
    }
    acc = Box::empty();
    count = 0;
    for (unsigned k = 1; k < nbins; ++k) {
      acc.extend(bins.bin[axis][k - 1].bounds);
      count += bins.bin[axis][k - 1].count;
      const double cost = area(acc, count) * ctx.tests(count) + right_cost[k];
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

/// The SAH's choice for a range: split (mid set, both sides' bounds filled) or make a leaf.
enum class Choice { leaf, split, none };

/// Bins the range, picks the cheapest split and partitions the range by it. Its own function,
/// kept out of line, so the bins (kilobytes) are not in every frame of the recursion.
[[gnu::noinline]] Choice sah_split(const Context& ctx, std::uint32_t begin, std::uint32_t end,
                                   const RangeBounds& range, std::uint32_t& mid, RangeBounds& left,
                                   RangeBounds& right) {
  const Aabb& cb = range.centroids;
  BinMapping map{cb.lo, {}, ctx.bins};
  for (int axis = 0; axis < 3; ++axis) {
    const float extent = cb.hi[axis] - cb.lo[axis];
    // Slightly less than bins/extent so that the largest centroid stays below `bins`.
    map.scale[axis] = extent > 0 ? float(ctx.bins) * (1.0f - 1e-6f) / extent : 0.0f;
  }
  Bins bins(map.bins);
  bin_all(ctx, map, begin, end, bins);
  const Split s = best_split(ctx, bins, ctx.bins, cb);
  if (s.axis < 0) return Choice::none;
  const std::uint32_t n = end - begin;
  const double area = double(range.boxes.half_area());
  const double leaf_cost = area * ctx.tests(n) * kSahTriangleCost;
  const double split_cost = area * kSahNodeCost + s.cost * kSahTriangleCost;
  if (n <= ctx.max_leaf && leaf_cost <= split_cost) return Choice::leaf;
  mid = partition(ctx, map, s.axis, s.bin, begin, end, left.centroids, right.centroids);
  if (mid == begin || mid == end) return Choice::none;
  Box lb = Box::empty(), rb = Box::empty();
  for (unsigned k = 0; k < ctx.bins; ++k) (k < s.bin ? lb : rb).extend(bins.bin[s.axis][k].bounds);
  left.boxes = lb.aabb();
  right.boxes = rb.aabb();
  return Choice::split;
}

std::unique_ptr<BuildNode> build_range(const Context& ctx, std::uint32_t begin, std::uint32_t end,
                                       int depth, const RangeBounds& range) {
  auto node = std::make_unique<BuildNode>();
  node->begin = begin;
  node->end = end;
  node->bounds = range.boxes;
  const std::uint32_t n = end - begin;
  if (n <= 1) return node;

  std::uint32_t mid = begin;
  RangeBounds left, right;
  const Choice choice = depth < kSahDepthLimit ? sah_split(ctx, begin, end, range, mid, left, right) : Choice::none;
  if (choice == Choice::leaf) return node;
  if (choice == Choice::none) {
    if (n <= ctx.max_leaf) return node;
    mid = median_split(ctx, begin, end, range.centroids);
    left = range_bounds(ctx, begin, mid);
    right = range_bounds(ctx, mid, end);
  }
  if (n >= kParallelSubtree) {
    tbb::parallel_invoke([&] { node->left = build_range(ctx, begin, mid, depth + 1, left); },
                         [&] { node->right = build_range(ctx, mid, end, depth + 1, right); });
  } else {
    node->left = build_range(ctx, begin, mid, depth + 1, left);
    node->right = build_range(ctx, mid, end, depth + 1, right);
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
  if (boxes.size() >= kLeafBit)
    throw InputError(std::to_string(boxes.size()) + " triangles: more than the BVH's index range holds (2^31 - 1)");
  BinaryBvh bvh;
  bvh.prim_index.resize(boxes.size());
  for (std::uint32_t i = 0; i < bvh.prim_index.size(); ++i) bvh.prim_index[i] = i;
  if (boxes.empty()) return bvh;
  Context ctx{boxes, centroids, bvh.prim_index, options.max_leaf_size, options.bins, leaf_packing};
  const auto root = build_range(ctx, 0, std::uint32_t(boxes.size()), 0, range_bounds(ctx, 0, std::uint32_t(boxes.size())));
  bvh.nodes.reserve(2 * boxes.size());
  flatten(*root, bvh.nodes);
  return bvh;
}

}  // namespace quadvis::bvh
