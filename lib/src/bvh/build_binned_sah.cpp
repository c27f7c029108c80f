#include "bvh/build_binned_sah.hpp"

#include "bvh/wide_node.hpp"

#include <quadvis/error.hpp>

#include <smmintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <utility>

namespace quadvis::bvh {
namespace {

constexpr unsigned kMaxBins = 64;
// Ranges at least this large are binned in parallel, and their two halves built in parallel.
// The root of a 50k-triangle mesh is binned on every core: serial top levels are what keeps
// the second core idle at the start.
constexpr std::size_t kParallelBinning = 1u << 14;
constexpr std::size_t kParallelSubtree = 1u << 12;
// Ranges this small are built by exact sweeps over their sorted centroids instead of bins
// (SmallBuilder): every partition the bins could make is one of the n - 1 the sweep tries, so
// the chosen split is never worse, and sorting a few centroids once for the whole subtree
// costs less than binning them and sweeping 3 x 15 bin boundaries at every node.
constexpr unsigned kExactSweepMax = 16;
// Ranges larger than this are binned with twice options.bins (at most kMaxBins): the top of the
// tree decides most of the SAH, its few nodes make the longer sweep cheap, and the binning pass
// costs the same for any bin count.
constexpr std::uint32_t kFineBinning = 64;
// partition_block's blocks, at both ends of a range (at most 256: the offsets are bytes).
constexpr std::uint32_t kPartitionBlock = 32;
// Ranges from kParallelBinning on are partitioned in parallel, in n / kPartitionPiece pieces (at
// most 64 of them: larger pieces from 256k primitives on).
constexpr std::uint32_t kPartitionPiece = 1u << 12;
// Past this depth, median splits only: log2(2^32) more levels at most keeps the depth
// within kMaxBinaryDepth, which bounds the traversal stacks.
constexpr int kSahDepthLimit = kMaxBinaryDepth - 33;

/// The centroid in an SSE register, lane 3 (the id) zeroed, for arithmetic.
inline __m128 centroid_of(const PrimRef& r) { return _mm_blend_ps(_mm_load_ps(r.c), _mm_setzero_ps(), 0x8); }
/// The centroid as is (lane 3: the id's bits), for min and max only, whose lane 3 is never read.
inline __m128 centroid_raw(const PrimRef& r) { return _mm_load_ps(r.c); }

struct BuildNode {
  Aabb bounds;
  std::uint32_t begin = 0, end = 0;
  std::unique_ptr<BuildNode> left, right;
  /// When built serially: the whole subtree, this node first (memory from Context::arena).
  std::pmr::vector<BinaryNode> subtree;
};

/// A box in two SSE registers (lane 3 unused), for the builder's inner loops: one min and one
/// max per union instead of six scalar compares. SSE4.1 is the baseline of every build.
struct Box {
  __m128 lo, hi;
  static Box empty() { return {_mm_set1_ps(INFINITY), _mm_set1_ps(-INFINITY)}; }
  /// A record's box: two aligned loads (lanes 3 are 0).
  static Box of(const PrimRef& r) { return {_mm_load_ps(r.lo), _mm_load_ps(r.hi)}; }
  void extend(const Box& b) {
    lo = _mm_min_ps(lo, b.lo);
    hi = _mm_max_ps(hi, b.hi);
  }
  /// Aabb::half_area() of a non-empty box, with the same float operations in the same order:
  /// (ex*ey + ey*ez) + ez*ex, all in registers.
  float half_area() const {
    const __m128 e = _mm_sub_ps(hi, lo);
    const __m128 p = _mm_mul_ps(e, _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 0, 2, 1)));  // xy yz zx
    const __m128 s = _mm_add_ss(p, _mm_shuffle_ps(p, p, _MM_SHUFFLE(1, 1, 1, 1)));
    return _mm_cvtss_f32(_mm_add_ss(s, _mm_movehl_ps(p, p)));
  }
  Aabb aabb() const {
    alignas(16) float l[4], h[4];
    _mm_store_ps(l, lo);
    _mm_store_ps(h, hi);
    return {{l[0], l[1], l[2]}, {h[0], h[1], h[2]}};
  }
};

/// Per axis, per bin: the union of the boxes and their count. Only the first `bins` of each
/// axis are used, and only those are cleared.
struct Bins {
  Box box[3][kMaxBins];
  std::uint32_t count[3][kMaxBins];
  explicit Bins(unsigned bins) {
    for (int axis = 0; axis < 3; ++axis)
      for (unsigned k = 0; k < bins; ++k) {
        box[axis][k] = Box::empty();
        count[axis][k] = 0;
      }
  }
};

struct BinMapping {
  Vec3f lo;
  Vec3f scale;  // bins / extent per axis, 0 where the extent is 0
  unsigned bins;
};

/// The bins of a centroid on the three axes at once: f = (c - lo) * scale truncated. f can
/// round up to `bins` for the largest centroid, and is inf or NaN when the extent is subnormal
/// (the scale overflows), so it is clamped before converting (found by fuzzing; converting an
/// out-of-range float is undefined): max(f, 0) turns NaN into 0 (maxps returns its second
/// operand when either is NaN), min(f, bins - 1) clamps inf.
struct BinMapping4 {
  __m128 lo, scale, top;
  explicit BinMapping4(const BinMapping& m)
      : lo(_mm_setr_ps(m.lo.x, m.lo.y, m.lo.z, 0.0f)),
        scale(_mm_setr_ps(m.scale.x, m.scale.y, m.scale.z, 0.0f)),
        top(_mm_set1_ps(float(m.bins - 1))) {}
  __m128i bins(__m128 c) const {
    const __m128 f = _mm_max_ps(_mm_mul_ps(_mm_sub_ps(c, lo), scale), _mm_setzero_ps());
    return _mm_cvttps_epi32(_mm_min_ps(f, top));
  }
};

/// The nodes a serially built subtree of m primitives reserves. A tree of L leaves has 2 L - 1
/// nodes; with every leaf holding min(max_leaf, packing) primitives (what the SAH aims at) that
/// is 2 m / min(max_leaf, packing), but not every leaf is full: 0.50-0.54 m nodes at packing 4 on
/// every mesh we have, where that count is m / 2. So a quarter more, and never more than the most
/// m primitives can need (2 m - 1). A subtree that needs more still grows; its first reservation
/// then lies unused in the arena (as nearly every one did when m / 2 + 1 was the reservation:
/// 16.5 MiB of arena chunks for the dining room's 4.4 MiB of nodes).
std::size_t subtree_reserve(std::size_t m, unsigned max_leaf, unsigned packing) {
  const std::size_t per_leaf = std::max(1u, std::min(max_leaf, packing));
  return std::min(2 * m, 2 * m / per_leaf + m / (2 * per_leaf) + 1);
}

struct Context {
  std::span<PrimRef> prims;
  unsigned max_leaf;
  unsigned bins;
  unsigned packing;
  int packing_shift;  // log2(packing) when a power of two, else -1
  /// tests(n) for the small n of every sweep below the top of the tree, looked up.
  std::array<double, kFineBinning + 1> small_tests;
  BigArena* arena;  ///< the serially built subtrees' nodes
  /// Triangle tests a leaf of n primitives costs: one per packed group of `packing`.
  double tests(std::uint32_t n) const { return n <= kFineBinning ? small_tests[n] : groups(n); }
  double groups(std::uint32_t n) const {
    return double(packing_shift >= 0 ? (n + packing - 1) >> packing_shift : (n + packing - 1) / packing);
  }
};

/// The bounds of a range's boxes and of its centroids.
struct RangeBounds {
  Aabb boxes, centroids;
};

/// The boxes' and the centroids' bounds of [begin, end), on every core from kParallelBinning
/// (unions are exact and order-independent: the same bounds either way).
RangeBounds range_bounds(const Context& ctx, std::uint32_t begin, std::uint32_t end) {
  using Pair = std::pair<Box, Box>;  // boxes, centroids
  const auto bound = [&](std::uint32_t from, std::uint32_t to, Pair acc) {
    for (std::uint32_t i = from; i < to; ++i) {
      const PrimRef& p = ctx.prims[i];
      const __m128 cp = centroid_raw(p);
      acc.second.lo = _mm_min_ps(acc.second.lo, cp);
      acc.second.hi = _mm_max_ps(acc.second.hi, cp);
      acc.first.extend(Box::of(p));
    }
    return acc;
  };
  const Pair empty{Box::empty(), Box::empty()};
  const Pair all =
      end - begin < kParallelBinning
          ? bound(begin, end, empty)
          : tbb::parallel_reduce(
                tbb::blocked_range<std::uint32_t>(begin, end, 1u << 12), empty,
                [&](const tbb::blocked_range<std::uint32_t>& r, Pair acc) { return bound(r.begin(), r.end(), acc); },
                [](Pair a, const Pair& b) {
                  a.first.extend(b.first);
                  a.second.extend(b.second);
                  return a;
                });
  return {all.first.aabb(), all.second.aabb()};
}

/// Moves the primitives of [begin, end) whose centroid falls in a bin below `split` on `axis`
/// to the front; returns where the others start. The centroid bounds of both sides come out
/// of the same pass (extending left_centroids and right_centroids), and their box bounds from
/// the bins, so no node needs a pass of its own.
///
/// Which side a primitive goes to is as good as random to the branch predictor, so a range is
/// partitioned without a branch per primitive (block partitioning, as in Edelkamp
/// and Weiss' BlockQuicksort): a block of kPartitionBlock primitives at each end is classified
/// into a list of the misplaced ones' offsets, the two lists are swapped pairwise, and an end
/// moves on when its list is used up. What is left between the ends (fewer than two blocks)
/// goes through a buffer, also without a branch.
std::uint32_t partition_block(const Context& ctx, const BinMapping& map, int axis, unsigned split,
                              std::uint32_t begin, std::uint32_t end, Box& left_centroids, Box& right_centroids) {
  const std::span<PrimRef> prims = ctx.prims;
  // BinMapping4::bins(c)[axis] < split, on the one axis: with f = (c - lo) * scale (the same
  // float operations), the bin is below `split` exactly when f < split or f is NaN (binned to
  // 0; split >= 1), since truncating a non-negative f clamped to bins - 1 >= split is below the
  // integer split exactly when f is.
  const float lo = map.lo[axis], scale = map.scale[axis], threshold = float(split);
  const auto left = [&](const PrimRef& p) { return !((p.c[axis] - lo) * scale >= threshold); };
  Box lc = Box::empty(), rc = Box::empty();
  const __m128 inf = _mm_set1_ps(INFINITY), ninf = _mm_set1_ps(-INFINITY);
  // A primitive's centroid into the bounds of its side, without a branch. Every primitive is
  // classified once in a block, and those of the last blocks once more by the loop below:
  // harmless, a union is idempotent.
  const auto add = [&](const PrimRef& p, bool is_left) {
    const __m128 c = centroid_raw(p);
    const __m128 m = _mm_castsi128_ps(_mm_set1_epi32(-int(is_left)));
    lc.lo = _mm_min_ps(lc.lo, _mm_blendv_ps(inf, c, m));
    lc.hi = _mm_max_ps(lc.hi, _mm_blendv_ps(ninf, c, m));
    rc.lo = _mm_min_ps(rc.lo, _mm_blendv_ps(c, inf, m));
    rc.hi = _mm_max_ps(rc.hi, _mm_blendv_ps(c, ninf, m));
  };
  std::uint32_t i = begin, j = end;
  // The blocks [i, i + B) and [j - B, j): offsets of the primitives on the wrong side, from
  // start_* on, count_* of them not yet swapped.
  constexpr std::uint32_t B = kPartitionBlock;
  std::uint8_t wrong_l[B], wrong_r[B];
  std::uint32_t count_l = 0, count_r = 0, start_l = 0, start_r = 0;
  while (j - i >= 2 * B) {
    if (count_l == 0) {
      start_l = 0;
      for (std::uint32_t k = 0; k < B; ++k) {
        const bool is_left = left(prims[i + k]);
        add(prims[i + k], is_left);
        wrong_l[count_l] = std::uint8_t(k);
        count_l += !is_left;
      }
    }
    if (count_r == 0) {
      start_r = 0;
      for (std::uint32_t k = 0; k < B; ++k) {
        const bool is_left = left(prims[j - 1 - k]);
        add(prims[j - 1 - k], is_left);
        wrong_r[count_r] = std::uint8_t(k);
        count_r += is_left;
      }
    }
    const std::uint32_t m = std::min(count_l, count_r);
    for (std::uint32_t k = 0; k < m; ++k)
      std::swap(prims[i + wrong_l[start_l + k]], prims[j - 1 - wrong_r[start_r + k]]);
    count_l -= m, count_r -= m, start_l += m, start_r += m;
    if (count_l == 0) i += B;
    if (count_r == 0) j -= B;
  }
  // [begin, i) is all left, [j, end) all right. The rest (less than two blocks, misplaced
  // primitives of a block among them) through a buffer, each primitive written to the next
  // place of its side, also without a branch.
  PrimRef rest[2 * B];
  std::uint32_t l = 0, r = j - i;
  for (std::uint32_t k = i; k < j; ++k) {
    const std::uint32_t is_left = left(prims[k]);
    add(prims[k], is_left);
    const std::uint32_t mask = 0u - is_left;
    rest[(l & mask) | ((r - 1) & ~mask)] = prims[k];
    l += is_left;
    r -= 1 - is_left;
  }
  std::copy(rest, rest + (j - i), prims.begin() + i);
  left_centroids.extend(lc);
  right_centroids.extend(rc);
  return i + l;
}

/// partition_block of a large range on every core: its pieces (a count that
/// depends on the range's size alone, so the order is the same for any number of threads) are
/// partitioned each on its own, which leaves as many right primitives below the final middle
/// as left ones from it on, in at most one run per piece each; the k-th of the one are then
/// swapped with the k-th of the other, in parallel too.
std::uint32_t partition_parallel(const Context& ctx, const BinMapping& map, int axis, unsigned split,
                                 std::uint32_t begin, std::uint32_t end, Box& left_centroids,
                                 Box& right_centroids) {
  struct Piece {
    std::uint32_t begin, mid, end;
    Box left, right;
  };
  constexpr std::uint32_t kMaxPieces = 64;
  const std::uint32_t n = end - begin;
  const std::uint32_t pieces = std::clamp<std::uint32_t>(n / kPartitionPiece, 1, kMaxPieces);
  std::array<Piece, kMaxPieces> piece;
  tbb::parallel_for(0u, pieces, [&](std::uint32_t k) {
    Piece& p = piece[k];
    p.begin = begin + std::uint32_t(std::uint64_t(n) * k / pieces);
    p.end = begin + std::uint32_t(std::uint64_t(n) * (k + 1) / pieces);
    p.left = p.right = Box::empty();
    p.mid = partition_block(ctx, map, axis, split, p.begin, p.end, p.left, p.right);
  });
  std::uint32_t mid = begin;
  for (std::uint32_t k = 0; k < pieces; ++k) {
    mid += piece[k].mid - piece[k].begin;
    left_centroids.extend(piece[k].left);
    right_centroids.extend(piece[k].right);
  }
  // The runs on the wrong side of `mid`: a piece's right part below it, its left part above.
  struct Run {
    std::uint32_t at, length;
  };
  std::array<Run, kMaxPieces> right_below, left_above;
  std::uint32_t runs_r = 0, runs_l = 0, wrong = 0;
  for (std::uint32_t k = 0; k < pieces; ++k) {
    const Piece& p = piece[k];
    // Only runs that hold a primitive: a piece all left below `mid` (or all right above it) has
    // none, and Cursor::next steps over a run only when it reaches the run's end.
    if (p.mid < mid && p.mid < p.end) {
      right_below[runs_r++] = {p.mid, std::min(p.end, mid) - p.mid};
      wrong += std::min(p.end, mid) - p.mid;
    }
    if (p.mid > mid && p.mid > p.begin) {
      const std::uint32_t from = std::max(p.begin, mid);
      left_above[runs_l++] = {from, p.mid - from};
    }
  }
  // The position of the k-th primitive of a list of runs.
  struct Cursor {
    const Run* run;
    std::uint32_t offset;
    Cursor(const Run* runs, std::uint32_t k) : run(runs), offset(k) {
      while (offset >= run->length) offset -= (run++)->length;
    }
    std::uint32_t next() {
      const std::uint32_t at = run->at + offset;
      if (++offset == run->length) ++run, offset = 0;
      return at;
    }
  };
  tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, wrong, 1u << 12), [&](const tbb::blocked_range<std::uint32_t>& r) {
    Cursor a(right_below.data(), r.begin()), b(left_above.data(), r.begin());
    for (std::uint32_t k = r.begin(); k < r.end(); ++k) std::swap(ctx.prims[a.next()], ctx.prims[b.next()]);
  });
  return mid;
}

/// partition_block, or partition_parallel from kParallelBinning primitives; the two sides'
/// centroid bounds.
std::uint32_t partition(const Context& ctx, const BinMapping& map, int axis, unsigned split,
                        std::uint32_t begin, std::uint32_t end, Aabb& left_centroids, Aabb& right_centroids) {
  Box lc = Box::empty(), rc = Box::empty();
  const std::uint32_t mid = end - begin < kParallelBinning
                                ? partition_block(ctx, map, axis, split, begin, end, lc, rc)
                                : partition_parallel(ctx, map, axis, split, begin, end, lc, rc);
  left_centroids = lc.aabb();
  right_centroids = rc.aabb();
  return mid;
}

void bin_range(const Context& ctx, const BinMapping4& map, std::uint32_t begin, std::uint32_t end, Bins& bins) {
  for (std::uint32_t i = begin; i < end; ++i) {
    const PrimRef& p = ctx.prims[i];
    const __m128i k = map.bins(centroid_of(p));
    const Box box = Box::of(p);
    const unsigned kx = unsigned(_mm_cvtsi128_si32(k));
    const unsigned ky = unsigned(_mm_extract_epi32(k, 1));
    const unsigned kz = unsigned(_mm_extract_epi32(k, 2));
    bins.box[0][kx].extend(box);
    ++bins.count[0][kx];
    bins.box[1][ky].extend(box);
    ++bins.count[1][ky];
    bins.box[2][kz].extend(box);
    ++bins.count[2][kz];
  }
}

// Box unions and counts are exact and order-independent, so parallel binning gives the
// same bins as sequential binning.
// Bins are filled in place: a returned Bins would be copied (kilobytes a node).
void bin_all(const Context& ctx, const BinMapping& map, std::uint32_t begin, std::uint32_t end, Bins& bins) {
  const BinMapping4 map4(map);
  if (end - begin < kParallelBinning) {
    bin_range(ctx, map4, begin, end, bins);
    return;
  }
  bins = tbb::parallel_reduce(
      tbb::blocked_range<std::uint32_t>(begin, end, 1u << 12), Bins(map.bins),
      [&](const tbb::blocked_range<std::uint32_t>& r, Bins acc) {
        bin_range(ctx, map4, r.begin(), r.end(), acc);
        return acc;
      },
      [&](Bins a, const Bins& b) {
        for (int axis = 0; axis < 3; ++axis)
          for (unsigned k = 0; k < map.bins; ++k) {
            a.box[axis][k].extend(b.box[axis][k]);
            a.count[axis][k] += b.count[axis][k];
          }
        return a;
      });
}

struct Split {
  int axis = -1;
  unsigned bin = 0;  // primitives in bins < bin go left (exact sweep: the first `bin` in order)
  double cost = std::numeric_limits<double>::infinity();
};

Split best_split(const Context& ctx, const Bins& bins, unsigned nbins, const Aabb& cb) {
  Split best;
  for (int axis = 0; axis < 3; ++axis) {
    if (!(cb.hi[axis] > cb.lo[axis])) continue;
    // Sweep from the right to get the right-side costs and counts, then from the left.
    std::array<double, kMaxBins> right_cost;
    std::array<std::uint32_t, kMaxBins> right_count;
    const Box* box = bins.box[axis];
    const std::uint32_t* cnt = bins.count[axis];
    Box acc = Box::empty();
    std::uint32_t count = 0;
    for (unsigned k = nbins - 1; k > 0; --k) {
      acc.extend(box[k]);
      count += cnt[k];
      right_count[k] = count;
      right_cost[k] = count ? double(acc.half_area()) * ctx.tests(count) : 0.0;
    }
    acc = Box::empty();
    count = 0;
    for (unsigned k = 1; k < nbins; ++k) {
      acc.extend(box[k - 1]);
      count += cnt[k - 1];
      // A side with no primitive is no split.
      if (count == 0 || right_count[k] == 0) continue;
      const double cost = double(acc.half_area()) * ctx.tests(count) + right_cost[k];
      if (cost < best.cost) best = {axis, k, cost};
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
                     [&](const PrimRef& a, const PrimRef& b) {
                       const float ca = a.c[axis], cb2 = b.c[axis];
                       return ca < cb2 || (ca == cb2 && a.id < b.id);
                     });
  }
  return mid;
}

/// Whether the SAH prefers a leaf of the range to the split of cost `split_cost` (children's).
bool prefers_leaf(const Context& ctx, std::uint32_t n, double area, double split_cost) {
  const double leaf_cost = area * ctx.tests(n) * kSahTriangleCost;
  return n <= ctx.max_leaf && leaf_cost <= area * kSahNodeCost + split_cost * kSahTriangleCost;
}

/// Bins the range (of more than a leaf holds), picks the cheapest split and partitions the
/// range by it; false when the bins find none that leaves both sides non-empty. Its own
/// function, kept out of line, so the bins (kilobytes) are not in every frame of the recursion.
[[gnu::noinline]] bool binned_split(const Context& ctx, std::uint32_t begin, std::uint32_t end,
                                    const RangeBounds& range, std::uint32_t& mid, RangeBounds& left,
                                    RangeBounds& right) {
  const Aabb& cb = range.centroids;
  const unsigned nb = end - begin > kFineBinning ? std::min(2 * ctx.bins, kMaxBins) : ctx.bins;
  BinMapping map{cb.lo, {}, nb};
  for (int axis = 0; axis < 3; ++axis) {
    const float extent = cb.hi[axis] - cb.lo[axis];
    // Slightly less than bins/extent so that the largest centroid stays below `bins`.
    map.scale[axis] = extent > 0 ? float(nb) * (1.0f - 1e-6f) / extent : 0.0f;
  }
  Bins bins(map.bins);
  bin_all(ctx, map, begin, end, bins);
  const Split s = best_split(ctx, bins, nb, cb);
  if (s.axis < 0) return false;
  mid = partition(ctx, map, s.axis, s.bin, begin, end, left.centroids, right.centroids);
  if (mid == begin || mid == end) return false;
  Box lb = Box::empty(), rb = Box::empty();
  for (unsigned k = 0; k < nb; ++k) (k < s.bin ? lb : rb).extend(bins.box[s.axis][k]);
  left.boxes = lb.aabb();
  right.boxes = rb.aabb();
  return true;
}

/// The subtree of a small range (at most kExactSweepMax primitives), built on this thread by
/// exact sweeps: every split of every node is the cheapest of the 3 x (m - 1) splits of its
/// primitives' centroid orders. The centroids are sorted once per axis
/// (ties by position in the range, which the input alone fixes, so the result is deterministic),
/// and a split hands each child the sub-sequences of its own primitives, still sorted, so no
/// node below sorts again. The primitives are copied in once and written back leaf by leaf.
class SmallBuilder {
 public:
  SmallBuilder(const Context& ctx, std::uint32_t begin, std::uint32_t n, std::pmr::vector<BinaryNode>& out)
      : ctx_(ctx), begin_(begin), n_(n), out_(out) {
    for (std::uint32_t i = 0; i < n; ++i) {
      prim_[i] = ctx.prims[begin + i];
      box_[i] = Box::of(prim_[i]);
    }
  }

  void build(int depth) {
    std::uint8_t order[3][kExactSweepMax];
    std::uint8_t identity[kExactSweepMax];
    for (int axis = 0; axis < 3; ++axis) sort_axis(axis, order[axis]);
    for (std::uint32_t i = 0; i < n_; ++i) identity[i] = std::uint8_t(i);
    node({order[0], order[1], order[2]}, n_, identity, depth);
  }

 private:
  using Lists = std::array<const std::uint8_t*, 3>;

  /// The primitives' order by centroid on `axis`, ties by position in the range, without a
  /// data-dependent branch (a sort's compares are coin flips to the branch predictor): each
  /// primitive's rank is the count of keys below its own, plus of equal keys before it. A key
  /// is the centroid's float bits made to order as signed integers (-0 first made +0), so
  /// every float, NaN too, has its place.
  void sort_axis(int axis, std::uint8_t* out) const {
    alignas(16) std::int32_t key[kExactSweepMax];
    const std::uint32_t padded = (n_ + 3) & ~3u;
    for (std::uint32_t i = 0; i < n_; ++i) {
      const std::uint32_t b = std::bit_cast<std::uint32_t>(prim_[i].c[axis] + 0.0f);
      key[i] = std::int32_t(b ^ (std::uint32_t(std::int32_t(b) >> 31) >> 1));
    }
    // The padding lanes come after every primitive and equal none before it, so count for none.
    for (std::uint32_t i = n_; i < padded; ++i) key[i] = INT32_MAX;
    const __m128i lane = _mm_setr_epi32(0, 1, 2, 3);
    for (std::uint32_t i = 0; i < n_; ++i) {
      const __m128i ki = _mm_set1_epi32(key[i]), before = _mm_set1_epi32(std::int32_t(i));
      __m128i rank = _mm_setzero_si128();
      for (std::uint32_t j = 0; j < padded; j += 4) {
        const __m128i kj = _mm_load_si128(reinterpret_cast<const __m128i*>(key + j));
        const __m128i index = _mm_add_epi32(lane, _mm_set1_epi32(std::int32_t(j)));
        const __m128i below = _mm_cmpgt_epi32(ki, kj);
        const __m128i tie = _mm_and_si128(_mm_cmpeq_epi32(ki, kj), _mm_cmpgt_epi32(before, index));
        rank = _mm_sub_epi32(rank, _mm_or_si128(below, tie));
      }
      rank = _mm_add_epi32(rank, _mm_shuffle_epi32(rank, _MM_SHUFFLE(1, 0, 3, 2)));
      rank = _mm_add_epi32(rank, _mm_shuffle_epi32(rank, _MM_SHUFFLE(2, 3, 0, 1)));
      out[_mm_cvtsi128_si32(rank)] = std::uint8_t(i);
    }
  }

  float centroid(std::uint8_t i, int axis) const { return prim_[i].c[axis]; }

  /// The node of the m primitives lists[a] holds in centroid order on each axis a; `order` is
  /// the same primitives in the order a leaf stores them (its parent's split order).
  void node(const Lists& lists, std::uint32_t m, const std::uint8_t* order, int depth) {
    Box all = Box::empty();
    for (std::uint32_t i = 0; i < m; ++i) all.extend(box_[order[i]]);
    const std::size_t self = out_.size();
    out_.push_back({all.aabb(), 0, 0});
    Split split;
    if (!choose(lists, m, all, depth, split)) {
      out_[self].index = begin_ + written_;
      out_[self].count = m;
      for (std::uint32_t i = 0; i < m; ++i) ctx_.prims[begin_ + written_ + i] = prim_[order[i]];
      written_ += m;
      return;
    }
    // The children's lists: the split axis's list cut at split.bin, the others partitioned
    // stably by side, so each stays sorted.
    const std::uint32_t k = split.bin;
    bool left[kExactSweepMax];
    for (std::uint32_t i = 0; i < m; ++i) left[lists[split.axis][i]] = i < k;
    std::uint8_t child[3][kExactSweepMax];
    for (int axis = 0; axis < 3; ++axis) {
      std::uint32_t l = 0, r = k;
      for (std::uint32_t i = 0; i < m; ++i) {  // no branch on the side: a coin flip too
        const std::uint8_t x = lists[axis][i];
        const std::uint32_t goes_left = left[x], mask = 0u - goes_left;
        child[axis][(l & mask) | (r & ~mask)] = x;
        l += goes_left;
        r += 1 - goes_left;
      }
    }
    node({child[0], child[1], child[2]}, k, child[split.axis], depth + 1);
    out_[self].index = std::uint32_t(out_.size());
    node({child[0] + k, child[1] + k, child[2] + k}, m - k, child[split.axis] + k, depth + 1);
  }

  /// split_range's decision for a node of m primitives: false for a leaf, else the split (the
  /// first split.bin primitives of lists[split.axis] go left).
  bool choose(const Lists& lists, std::uint32_t m, const Box& all, int depth, Split& split) const {
    // A leaf that fits one packed test costs area x 1; any split costs that for the node visit
    // alone, plus its children: the SAH always keeps the leaf, so there is nothing to sweep.
    if (m <= 1 || (m <= ctx_.max_leaf && m <= ctx_.packing)) return false;
    Split best;
    if (depth < kSahDepthLimit) {
      double right_cost[kExactSweepMax];
      for (int axis = 0; axis < 3; ++axis) {
        const std::uint8_t* o = lists[axis];
        if (!(centroid(o[m - 1], axis) > centroid(o[0], axis))) continue;
        Box acc = Box::empty();
        for (std::uint32_t k = m - 1; k > 0; --k) {
          acc.extend(box_[o[k]]);
          right_cost[k] = double(acc.half_area()) * ctx_.tests(m - k);
        }
        acc = Box::empty();
        for (std::uint32_t k = 1; k < m; ++k) {
          acc.extend(box_[o[k - 1]]);
          const double cost = double(acc.half_area()) * ctx_.tests(k) + right_cost[k];
          if (cost < best.cost) best = {axis, k, cost};
        }
      }
      if (best.axis >= 0) {
        if (prefers_leaf(ctx_, m, all.half_area(), best.cost)) return false;
        split = best;
        return true;
      }
    }
    if (m <= ctx_.max_leaf) return false;
    // No SAH split (all centroids coincide) or past the depth limit: the median along the
    // widest centroid axis, or of the first list when they coincide; progress either way.
    float extent[3];
    for (int axis = 0; axis < 3; ++axis) extent[axis] = centroid(lists[axis][m - 1], axis) - centroid(lists[axis][0], axis);
    int axis = (extent[0] >= extent[1] && extent[0] >= extent[2]) ? 0 : (extent[1] >= extent[2] ? 1 : 2);
    if (!(extent[axis] > 0)) axis = 0;
    split = {axis, m / 2, 0.0};
    return true;
  }

  const Context& ctx_;
  std::uint32_t begin_, n_;
  std::pmr::vector<BinaryNode>& out_;
  std::uint32_t written_ = 0;  ///< primitives written back so far, leaf by leaf
  PrimRef prim_[kExactSweepMax];
  Box box_[kExactSweepMax];
};

/// A SmallBuilder's subtree, out of line so that its arrays (a kilobyte and more) are not in
/// every frame of build_serial's recursion.
[[gnu::noinline]] void build_small(const Context& ctx, std::uint32_t begin, std::uint32_t n, int depth,
                                   std::pmr::vector<BinaryNode>& out) {
  SmallBuilder(ctx, begin, n, out).build(depth);
}

/// Partitions [begin, end), a range of more than kExactSweepMax primitives (more than a leaf
/// holds, so it is always split), at `mid`; `left` and `right` get the two sides' bounds.
void split_range(const Context& ctx, std::uint32_t begin, std::uint32_t end, int depth, const RangeBounds& range,
                 std::uint32_t& mid, RangeBounds& left, RangeBounds& right) {
  if (depth < kSahDepthLimit && binned_split(ctx, begin, end, range, mid, left, right)) return;
  mid = median_split(ctx, begin, end, range.centroids);
  left = range_bounds(ctx, begin, mid);
  right = range_bounds(ctx, mid, end);
}

/// Builds a subtree on this thread straight into `out`, depth-first, with indices relative to
/// the start of `out`: no node allocation of its own.
void build_serial(const Context& ctx, std::uint32_t begin, std::uint32_t end, int depth, const RangeBounds& range,
                  std::pmr::vector<BinaryNode>& out) {
  if (end - begin <= kExactSweepMax) {
    build_small(ctx, begin, end - begin, depth, out);
    return;
  }
  const std::size_t self = out.size();
  out.push_back({range.boxes, begin, end - begin});
  std::uint32_t mid = begin;
  RangeBounds left, right;
  split_range(ctx, begin, end, depth, range, mid, left, right);
  out[self].count = 0;
  build_serial(ctx, begin, mid, depth + 1, left, out);
  out[self].index = std::uint32_t(out.size());
  build_serial(ctx, mid, end, depth + 1, right, out);
}

/// The top of the tree, where the two halves of a range are built in parallel. Ranges below
/// kParallelSubtree are built by build_serial into their node's `subtree`.
std::unique_ptr<BuildNode> build_range(const Context& ctx, std::uint32_t begin, std::uint32_t end,
                                       int depth, const RangeBounds& range) {
  auto node = std::make_unique<BuildNode>(BuildNode{{}, 0, 0, {}, {}, std::pmr::vector<BinaryNode>(ctx.arena)});
  node->begin = begin;
  node->end = end;
  node->bounds = range.boxes;
  if (end - begin < kParallelSubtree) {
    node->subtree.reserve(subtree_reserve(end - begin, ctx.max_leaf, ctx.packing));
    build_serial(ctx, begin, end, depth, range, node->subtree);
    return node;
  }
  std::uint32_t mid = begin;
  RangeBounds left, right;
  split_range(ctx, begin, end, depth, range, mid, left, right);
  tbb::parallel_invoke([&] { node->left = build_range(ctx, begin, mid, depth + 1, left); },
                       [&] { node->right = build_range(ctx, mid, end, depth + 1, right); });
  return node;
}

/// Depth-first order of the whole tree: each node's subtree, whichever thread built it, lands
/// where a sequential build would have put it.
void flatten(const BuildNode& b, BigVector<BinaryNode>& out) {
  if (!b.subtree.empty()) {
    const std::uint32_t offset = std::uint32_t(out.size());
    for (BinaryNode n : b.subtree) {
      if (!n.leaf()) n.index += offset;
      out.push_back(n);
    }
    return;
  }
  const std::size_t self = out.size();
  out.push_back({b.bounds, b.begin, b.left ? 0u : b.end - b.begin});
  if (!b.left) return;
  flatten(*b.left, out);
  out[self].index = std::uint32_t(out.size());
  flatten(*b.right, out);
}

std::size_t node_count(const BuildNode& b) {
  if (!b.subtree.empty()) return b.subtree.size();
  return 1 + (b.left ? node_count(*b.left) + node_count(*b.right) : 0);
}

/// The options' and the input size's limits (std::invalid_argument, InputError).
void check_inputs(std::size_t n, const BuildOptions& options, unsigned leaf_packing) {
  if (leaf_packing < 1) throw std::invalid_argument("leaf_packing must be at least 1");
  // split_range always splits a range above kExactSweepMax: no leaf may hold more.
  static_assert(kMaxLeafSize == 16 && kExactSweepMax >= kMaxLeafSize, "the message below says 16");
  if (options.max_leaf_size < 1 || options.max_leaf_size > kMaxLeafSize)
    throw std::invalid_argument("max_leaf_size must be in 1..16");
  if (options.bins < 2 || options.bins > kMaxBins) throw std::invalid_argument("bins must be in 2..64");
  check_primitive_count(n);
}

}  // namespace

void check_primitive_count(std::size_t n) {
  if (n >= kLeafBit)
    throw InputError(std::to_string(n) + " triangles: more than the BVH's index range holds (2^31 - 1)");
}

BinaryBvh build_binned_sah(std::span<const Aabb> boxes, std::span<const Vec3f> centroids,
                           const BuildOptions& options, unsigned leaf_packing) {
  if (boxes.size() != centroids.size()) throw std::invalid_argument("boxes and centroids differ in size");
  check_inputs(boxes.size(), options, leaf_packing);  // before the records are allocated
  PrimRefs refs(boxes.size());
  // Filled in parallel (and first touched there).
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, boxes.size(), 1u << 12), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const Aabb& b = boxes[i];
      const Vec3f& c = centroids[i];
      PrimRef& p = refs[i];
      p.lo[0] = b.lo.x, p.lo[1] = b.lo.y, p.lo[2] = b.lo.z, p.lo[3] = 0.0f;
      p.hi[0] = b.hi.x, p.hi[1] = b.hi.y, p.hi[2] = b.hi.z, p.hi[3] = 0.0f;
      p.c[0] = c.x, p.c[1] = c.y, p.c[2] = c.z;
      p.id = std::uint32_t(i);
    }
  });
  return build_binned_sah(std::move(refs), options, leaf_packing);
}

BinaryBvh build_binned_sah(PrimRefs refs, const BuildOptions& options, unsigned leaf_packing) {
  check_inputs(refs.size(), options, leaf_packing);
  BinaryBvh bvh;
  if (refs.size() == 0) return bvh;
  const std::size_t n = refs.size();
  constexpr std::size_t kGrain = 1u << 12;
  const int shift = std::has_single_bit(leaf_packing) ? std::countr_zero(leaf_packing) : -1;
  // Chunks of about what the subtrees reserve in all (subtree_reserve of all n, a little slack
  // for the subtrees' own roundings; a subtree that does not fit starts another chunk), at most
  // 8 MiB.
  const std::size_t reserved =
      subtree_reserve(n, options.max_leaf_size, leaf_packing) + 2 * (n / kParallelSubtree) + 1;
  BigArena arena(std::min(4 * kHugePage, reserved * sizeof(BinaryNode)));
  Context ctx{{refs.data(), n}, options.max_leaf_size, options.bins, leaf_packing, shift, {}, &arena};
  for (std::uint32_t k = 0; k <= kFineBinning; ++k) ctx.small_tests[k] = ctx.groups(k);
  const auto root = build_range(ctx, 0, std::uint32_t(n), 0, range_bounds(ctx, 0, std::uint32_t(n)));
  // Leaf order → the records' ids, from their final order; the records go before the flattened
  // nodes are allocated, so the two never coexist.
  bvh.prim_index.resize(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, kGrain), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) bvh.prim_index[i] = refs[i].id;
  });
  refs.release();
  bvh.scratch_bytes = arena.bytes();
  bvh.nodes.reserve(node_count(*root));
  flatten(*root, bvh.nodes);
  return bvh;
}

}  // namespace quadvis::bvh
