#include "bvh/collapse_to_wide.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace quadvis::bvh {
namespace {

struct Collapser {
  const BinaryBvh& bvh;
  std::span<const Vec3f> positions;
  std::span<const Triangle> triangles;
  std::span<const std::uint32_t> prim_triangle;
  WideBvh4& out;

  /// Leaves in the order their blocks were numbered: (binary node, first block).
  std::vector<std::pair<std::uint32_t, std::uint32_t>> leaves;
  std::uint32_t block_count = 0;

  /// Numbers the leaf's blocks; they are packed later, in parallel (pack_leaf).
  std::uint32_t reserve_leaf(std::uint32_t binary_index) {
    const std::uint32_t first = block_count;
    leaves.push_back({binary_index, first});
    block_count += (bvh.nodes[binary_index].count + 3) / 4;
    return first;
  }

  void pack_leaf(const BinaryNode& leaf, Tri4* blocks) const {
    for (std::uint32_t k = 0; k < leaf.count; k += 4) {
      Tri4 block{};
      for (int lane = 0; lane < 4; ++lane) {
        // Unused lanes repeat the block's first triangle (see Tri4).
        const std::uint32_t slot = k + (k + lane < leaf.count ? lane : 0);
        const std::uint32_t tri = prim_triangle[bvh.prim_index[leaf.index + slot]];
        const Triangle& t = triangles[tri];
        for (int axis = 0; axis < 3; ++axis) {
          block.a[axis][lane] = positions[t[0]][axis];
          block.b[axis][lane] = positions[t[1]][axis];
          block.c[axis][lane] = positions[t[2]][axis];
        }
        block.id[lane] = tri;
      }
      blocks[k / 4] = block;
    }
  }

  std::uint32_t collapse(std::uint32_t binary_index) {
    const BinaryNode& root = bvh.nodes[binary_index];
    std::uint32_t kids[4];
    int n = 0;
    if (root.leaf()) {
      kids[n++] = binary_index;  // a tree that is a single leaf: a root with one slot
    } else {
      kids[n++] = binary_index + 1;
      kids[n++] = root.index;
      while (n < 4) {
        int widest = -1;
        float widest_area = -1.0f;
        for (int i = 0; i < n; ++i) {
          const BinaryNode& c = bvh.nodes[kids[i]];
          if (!c.leaf() && c.bounds.half_area() > widest_area) {
            widest = i;
            widest_area = c.bounds.half_area();
          }
        }
        if (widest < 0) break;
        const std::uint32_t open = kids[widest];
        kids[widest] = open + 1;
        kids[n++] = bvh.nodes[open].index;
      }
    }
    const std::uint32_t self = std::uint32_t(out.nodes.size());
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
        node.blocks[i] = std::uint8_t((c.count + 3) / 4);
      } else {
        node.child[i] = collapse(kids[i]);
      }
    }
    out.nodes[self] = node;
    return self;
  }
};

}  // namespace

WideBvh4 collapse_to_wide(const BinaryBvh& bvh, std::span<const Vec3f> positions,
                          std::span<const Triangle> triangles, std::span<const std::uint32_t> prim_triangle) {
  WideBvh4 out;
  if (bvh.nodes.empty()) return out;
  out.nodes.reserve(bvh.nodes.size() / 3 + 1);
  Collapser c{bvh, positions, triangles, prim_triangle, out, {}, 0};
  c.leaves.reserve(bvh.nodes.size() / 2 + 1);
  c.collapse(0);
  // The blocks' places are fixed by the serial walk above, so packing them in parallel gives
  // the same arrays for any thread count.
  out.blocks.resize(c.block_count);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, c.leaves.size(), 256), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i)
      c.pack_leaf(bvh.nodes[c.leaves[i].first], out.blocks.data() + c.leaves[i].second);
  });
  return out;
}

}  // namespace quadvis::bvh
