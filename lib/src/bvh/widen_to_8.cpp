#include "bvh/widen_to_8.hpp"

#include <cmath>

namespace quadvis::bvh {
namespace {

struct Slot {
  float lo[3], hi[3];
  std::uint32_t child;
  std::uint8_t blocks;
};

float half_area(const Slot& s) {
  const float dx = s.hi[0] - s.lo[0], dy = s.hi[1] - s.lo[1], dz = s.hi[2] - s.lo[2];
  return dx * dy + dy * dz + dz * dx;
}

int slots_of(const WideNode4& n, Slot* out) {
  int count = 0;
  for (int i = 0; i < 4; ++i)
    if (n.child[i] != kEmptySlot)
      out[count++] = {{n.lo_x[i], n.lo_y[i], n.lo_z[i]}, {n.hi_x[i], n.hi_y[i], n.hi_z[i]}, n.child[i], n.blocks[i]};
  return count;
}

struct Widener {
  std::span<const WideNode4> in;
  BigVector<WideNode8>& out;

  std::uint32_t widen(std::uint32_t index) {
    Slot slots[8];
    int n = slots_of(in[index], slots);
    for (;;) {
      int widest = -1;
      float widest_area = -1.0f;
      Slot opened[4];
      int opened_count = 0;
      for (int i = 0; i < n; ++i) {
        if (slots[i].child & kLeafBit) continue;
        const float area = half_area(slots[i]);
        if (area <= widest_area) continue;
        Slot kids[4];
        const int k = slots_of(in[slots[i].child], kids);
        if (n - 1 + k > 8) continue;
        widest = i;
        widest_area = area;
        opened_count = k;
        for (int j = 0; j < k; ++j) opened[j] = kids[j];
      }
      if (widest < 0) break;
      // The opened child's children take its slot, the slots after it move up.
      for (int i = n - 1; i > widest; --i) slots[i + opened_count - 1] = slots[i];
      for (int j = 0; j < opened_count; ++j) slots[widest + j] = opened[j];
      n += opened_count - 1;
    }
    const std::uint32_t self = std::uint32_t(out.size());
    out.emplace_back();
    WideNode8 node{};
    for (int i = 0; i < 8; ++i) {
      node.lo_x[i] = node.lo_y[i] = node.lo_z[i] = INFINITY;
      node.hi_x[i] = node.hi_y[i] = node.hi_z[i] = -INFINITY;
      node.child[i] = kEmptySlot;
      node.blocks[i] = 0;
    }
    for (int i = 0; i < n; ++i) {
      const Slot& s = slots[i];
      node.lo_x[i] = s.lo[0], node.lo_y[i] = s.lo[1], node.lo_z[i] = s.lo[2];
      node.hi_x[i] = s.hi[0], node.hi_y[i] = s.hi[1], node.hi_z[i] = s.hi[2];
      node.blocks[i] = s.blocks;
      node.child[i] = (s.child & kLeafBit) ? s.child : widen(s.child);
    }
    out[self] = node;
    return self;
  }
};

}  // namespace

BigVector<WideNode8> widen_to_8(std::span<const WideNode4> nodes) {
  BigVector<WideNode8> out;
  if (nodes.empty()) return out;
  out.reserve(nodes.size());  // the bound (one 8-wide node per 4-wide one at most); only what is written is touched
  Widener{nodes, out}.widen(0);
  return out;
}

}  // namespace quadvis::bvh
