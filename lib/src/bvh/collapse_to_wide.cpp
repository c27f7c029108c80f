#include "bvh/collapse_to_wide.hpp"

#include <tbb/parallel_invoke.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <stdexcept>

namespace quadvis::bvh {
namespace {

/// Levels the wide tree may have beyond the fewest its binary tree collapses to: the greedy
/// choice is overruled only where it would go deeper than that (see collapse_to_wide.hpp).
constexpr int kDepthSlack = 2;

/// Of a binary node, the fewest levels of wide nodes below a slot holding it (a leaf slot 1),
/// when the slots of the wide node it becomes — and every wide node below — are chosen for
/// depth alone: with[k - 1] with at most k slots covering its subtree's top (k = 1: the node
/// itself), each slot counting its own levels; with[0] - 1 is the wide node's own.
struct Shallow {
  std::uint8_t with[3];
};

/// Shallow of an inner node from its children's, over the ways to cover the subtree's top with
/// at most four slots (the left child taking j of them, the right 4 - j).
[[gnu::always_inline]] inline Shallow shallow_of(Shallow a, Shallow b) {
  const int a1 = a.with[0], a2 = a.with[1], a3 = a.with[2];
  const int b1 = b.with[0], b2 = b.with[1], b3 = b.with[2];
  const int whole = 1 + std::min(std::min(std::max(a1, b3), std::max(a2, b2)), std::max(a3, b1));
  return {{std::uint8_t(whole), std::uint8_t(std::min(whole, std::max(a1, b1))),
           std::uint8_t(std::min(whole, std::min(std::max(a1, b2), std::max(a2, b1))))}};
}

constexpr Shallow kLeafShallow{{1, 1, 1}};
constexpr std::size_t kParallelShallow = std::size_t(1) << 14;

/// Tri4 blocks a leaf of `count` triangles takes.
constexpr std::uint32_t blocks_of(std::uint32_t count) { return (count + 3) / 4; }

/// shallow[k] for the nodes of the subtree of node i, which spans nodes [i, end) (depth first);
/// returns the blocks its leaves take.
std::size_t compute_shallow(const BinaryBvh& bvh, std::size_t i, std::size_t end, Shallow* shallow) {
  const BinaryNode& n = bvh.nodes[i];
  if (end - i < kParallelShallow || n.leaf()) {
    // Children come after their parent: walk the range backwards.
    std::size_t blocks = 0;
    for (std::size_t k = end; k-- > i;) {
      const BinaryNode& m = bvh.nodes[k];
      shallow[k] = m.leaf() ? kLeafShallow : shallow_of(shallow[k + 1], shallow[m.index]);
      blocks += m.leaf() ? blocks_of(m.count) : 0;
    }
    return blocks;
  }
  std::size_t left = 0, right = 0;
  tbb::parallel_invoke([&] { left = compute_shallow(bvh, i + 1, n.index, shallow); },
                       [&] { right = compute_shallow(bvh, n.index, end, shallow); });
  shallow[i] = shallow_of(shallow[i + 1], shallow[n.index]);
  return left + right;
}

/// Leaves handed to one packing task.
constexpr std::size_t kPackBatch = 256;

struct Collapser {
  const BinaryBvh& bvh;
  std::span<const Vec3f> positions;
  std::span<const Triangle> triangles;
  WideBvh4& out;

  /// Leaves in the order their blocks were numbered: (binary node, first block); reserved for
  /// every leaf of the binary tree, so that the packing tasks can read it while it grows.
  using Leaf = std::pair<std::uint32_t, std::uint32_t>;
  std::vector<Leaf> leaves;
  std::uint32_t block_count = 0;
  /// The packing of the leaves numbered so far, kPackBatch at a time, on the other threads
  /// while this one walks on (out.blocks is sized before the walk).
  tbb::task_group packing;
  std::size_t packed = 0;  ///< leaves handed to `packing`

  std::vector<Shallow> shallow;
  /// No leaf of the wide tree deeper than this (root = 0; see collapse_to_wide.hpp).
  int depth_limit = 0;

  /// Whether a wide node at `depth` may keep binary node k as a slot: whether k's subtree can
  /// still be collapsed within the depth limit.
  bool within_limit(std::uint32_t k, int depth) const { return depth + shallow[k].with[0] <= depth_limit; }

  /// Numbers the leaf's blocks; they are packed by a task of `packing` (pack_leaves). A tree
  /// build_binned_sah cannot make (a leaf of more than kMaxLeafSize primitives, a node reached
  /// twice) could break what the tasks rely on — the leaves' reservation, the blocks' count, the
  /// size of a leaf: refused, not packed into memory the arrays do not own.
  std::uint32_t reserve_leaf(std::uint32_t binary_index) {
    const std::uint32_t count = bvh.nodes[binary_index].count;
    if (leaves.size() == leaves.capacity() || count > kMaxLeafSize || block_count + blocks_of(count) > out.blocks.size())
      throw std::logic_error("collapse_to_wide: not a binary tree build_binned_sah makes");
    const std::uint32_t first = block_count;
    leaves.push_back({binary_index, first});
    block_count += blocks_of(count);
    if (leaves.size() - packed == kPackBatch) pack_numbered();
    return first;
  }

  /// Hands the leaves numbered since the last call to a packing task (which reads them through
  /// a pointer taken here: the vector itself goes on growing, never reallocated).
  void pack_numbered() {
    const Leaf* first = leaves.data() + packed;
    const std::size_t count = leaves.size() - packed;
    packed = leaves.size();
    if (count > 0) packing.run([this, first, count] { pack_leaves(first, count); });
  }

  /// Packs the blocks of `count` leaves (at most kPackBatch, numbered one after another, so
  /// their blocks are too) in two passes: every slot's triangle first, then the triangles'
  /// corners. A slot's triangle is two dependent loads away (the leaf, prim_index: the records'
  /// ids are the mesh's triangles; a third, through a primitive → triangle array, cost 2-3% of
  /// the whole build) and its corners two more (the triangle, the positions), most of them cache
  /// misses (the packing is 2.5 ms of the dining room's collapse on one thread, the walk 1.3).
  /// Alone on one thread the two passes are no faster than one; on the other thread beside the
  /// walk they are: the walk and the packing together 2.5-2.7 ms with one pass, 1.9-2.0 with two
  /// (a driver outside the tree, three alternating runs).
  void pack_leaves(const Leaf* leaf_list, std::size_t count) const {
    std::uint32_t tri[kPackBatch * kMaxLeafSize];  // kMaxLeafSize = 4 blocks' slots
    std::uint32_t slots = 0;
    for (std::size_t i = 0; i < count; ++i) {
      const BinaryNode& leaf = bvh.nodes[leaf_list[i].first];
      for (std::uint32_t k = 0; k < leaf.count; k += 4)
        for (std::uint32_t lane = 0; lane < 4; ++lane) {
          // Unused lanes repeat the block's first triangle (see Tri4).
          const std::uint32_t slot = k + (k + lane < leaf.count ? lane : 0);
          tri[slots++] = bvh.prim_index[leaf.index + slot];
        }
    }
    Tri4* blocks = out.blocks.data() + leaf_list[0].second;
    for (std::uint32_t b = 0; b < slots / 4; ++b) {
      Tri4 block;  // every field written below
      for (int lane = 0; lane < 4; ++lane) {
        const std::uint32_t id = tri[4 * b + lane];
        const Triangle& t = triangles[id];
        for (int axis = 0; axis < 3; ++axis) {
          block.a[axis][lane] = positions[t[0]][axis];
          block.b[axis][lane] = positions[t[1]][axis];
          block.c[axis][lane] = positions[t[2]][axis];
        }
        block.id[lane] = id;
      }
      blocks[b] = block;
    }
  }

  std::uint32_t collapse(std::uint32_t binary_index, int depth) {
    const BinaryNode& root = bvh.nodes[binary_index];
    std::uint32_t kids[4];
    int n = 0;
    if (root.leaf()) {
      kids[n++] = binary_index;  // a tree that is a single leaf: a root with one slot
    } else {
      kids[n++] = binary_index + 1;
      kids[n++] = root.index;
      while (n < 4) {
        // A slot the depth limit does not allow is opened first (only an inner one can be
        // such: the limit was met where this node became a slot), then the widest inner one.
        int pick = -1;
        if (!within_limit(binary_index, depth))  // else no slot below it can break the limit
          for (int i = 0; i < n && pick < 0; ++i)
            if (!bvh.nodes[kids[i]].leaf() && !within_limit(kids[i], depth)) pick = i;
        if (pick < 0) {
          float widest_area = -1.0f;
          for (int i = 0; i < n; ++i) {
            const BinaryNode& c = bvh.nodes[kids[i]];
            if (!c.leaf() && c.bounds.half_area() > widest_area) {
              pick = i;
              widest_area = c.bounds.half_area();
            }
          }
        }
        if (pick < 0) break;
        const std::uint32_t open = kids[pick];
        kids[pick] = open + 1;
        kids[n++] = bvh.nodes[open].index;
      }
    }
    const std::uint32_t self = std::uint32_t(out.nodes.size());
    // A place for the node, written once its children are numbered (left unwritten till then: a
    // reallocation, should the tree need more nodes than reserved, copies it as it is).
    out.nodes.emplace_back();
    WideNode4 node = empty_node<WideNode4>();
    for (int i = 0; i < n; ++i) {
      const BinaryNode& c = bvh.nodes[kids[i]];
      node.lo_x[i] = c.bounds.lo.x;
      node.lo_y[i] = c.bounds.lo.y;
      node.lo_z[i] = c.bounds.lo.z;
      node.hi_x[i] = c.bounds.hi.x;
      node.hi_y[i] = c.bounds.hi.y;
      node.hi_z[i] = c.bounds.hi.z;
      if (c.leaf()) {
        node.child[i] = kLeafBit | reserve_leaf(kids[i]);
        node.blocks[i] = std::uint8_t(blocks_of(c.count));
      } else {
        node.child[i] = collapse(kids[i], depth + 1);
      }
    }
    out.nodes[self] = node;
    return self;
  }
};

}  // namespace

WideBvh4 collapse_to_wide(const BinaryBvh& bvh, std::span<const Vec3f> positions, std::span<const Triangle> triangles) {
  WideBvh4 out;
  if (bvh.nodes.empty()) return out;
  out.nodes.reserve(bvh.nodes.size() / 3 + 1);
  Collapser c{bvh, positions, triangles, out, {}, 0, {}, 0, {}, 0};
  c.leaves.reserve(bvh.nodes.size() / 2 + 1);  // a binary tree of N nodes has (N + 1) / 2 leaves
  c.shallow.resize(bvh.nodes.size());
  out.blocks.resize(compute_shallow(bvh, 0, bvh.nodes.size(), c.shallow.data()));
  // The root's wide node has shallow[0].with[0] - 1 levels at the fewest.
  c.depth_limit = int(c.shallow[0].with[0]) - 1 + kDepthSlack;
  // The blocks' places are fixed by the serial walk, so packing them on any thread, while it
  // goes on, gives the same arrays for any thread count.
  try {
    c.collapse(0, 0);
  } catch (...) {
    c.packing.wait();  // no task may outlive the arrays it writes
    throw;
  }
  c.pack_numbered();
  c.packing.wait();
  if (c.block_count != out.blocks.size()) throw std::logic_error("collapse_to_wide: blocks miscounted");
  return out;
}

}  // namespace quadvis::bvh
