#include "bvh/collapse_to_wide.hpp"

#include <algorithm>

namespace quadvis::bvh {
namespace {

struct Collapser {
  const BinaryBvh& bvh;
  std::span<const Vec3f> positions;
  std::span<const Triangle> triangles;
  std::span<const std::uint32_t> prim_triangle;
  WideBvh4& out;

  std::uint32_t pack_leaf(const BinaryNode& leaf) {
    const std::uint32_t first = std::uint32_t(out.blocks.size());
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
      out.blocks.push_back(block);
    }
    return first;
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
    WideNode4 node{};
    for (int i = 0; i < 4; ++i) {
      node.lo_x[i] = node.lo_y[i] = node.lo_z[i] = INFINITY;
      node.hi_x[i] = node.hi_y[i] = node.hi_z[i] = -INFINITY;
      node.child[i] = kEmptySlot;
      node.blocks[i] = 0;
    }
    for (int i = 0; i < n; ++i) {
      const BinaryNode& c = bvh.nodes[kids[i]];
      node.lo_x[i] = c.bounds.lo.x;
      node.lo_y[i] = c.bounds.lo.y;
      node.lo_z[i] = c.bounds.lo.z;
      node.hi_x[i] = c.bounds.hi.x;
      node.hi_y[i] = c.bounds.hi.y;
      node.hi_z[i] = c.bounds.hi.z;
      if (c.leaf()) {
        node.child[i] = kLeafBit | pack_leaf(c);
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
  out.blocks.reserve(prim_triangle.size() / 3 + 1);
  Collapser{bvh, positions, triangles, prim_triangle, out}.collapse(0);
  return out;
}

}  // namespace quadvis::bvh
