#include "bvh/widen_to_8.hpp"

#include <algorithm>
#include <cmath>

namespace quadvis::bvh {
namespace {

struct Slot {
  float lo[3], hi[3];
  std::uint32_t child;
  std::uint8_t blocks;
  std::uint8_t owner = 0;  // WideNode8::owner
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

int children_of(const WideNode4& n) {
  int count = 0;
  for (int i = 0; i < 4; ++i) count += n.child[i] != kEmptySlot;
  return count;
}

struct Widener {
  std::span<const WideNode4> in;
  BigVector<WideNode8>& out;

  std::uint32_t widen(std::uint32_t index) {
    Slot slots[8];
    // Per slot: its box's area and, for an inner child, its node's child count (0 for a leaf),
    // worked out once when the slot is filled.
    float area[8];
    int kids[8];
    const auto prepare = [&](int i) {
      const bool inner = !(slots[i].child & kLeafBit);
      kids[i] = inner ? children_of(in[slots[i].child]) : 0;
      area[i] = inner ? half_area(slots[i]) : 0.0f;
    };
    int n = slots_of(in[index], slots);
    for (int i = 0; i < n; ++i) prepare(i);
    std::uint8_t parent[8] = {};
    std::uint8_t opened_nodes = 0;
    for (;;) {
      // The first slot of the largest area among the inner children that can be opened. A node of
      // one child (which a .qbvh file may hold; collapse_to_wide makes none) is not opened: so
      // every opening adds a slot, and a node opens at most seven (its treelet ids).
      int widest = -1;
      float widest_area = -1.0f;
      for (int i = 0; i < n; ++i)
        if (kids[i] >= 2 && n - 1 + kids[i] <= 8 && !(area[i] <= widest_area)) {  // a NaN area as the first
          widest = i;
          widest_area = area[i];
        }
      if (widest < 0) break;
      Slot opened[4];
      const int k = slots_of(in[slots[widest].child], opened);
      parent[++opened_nodes] = slots[widest].owner;
      for (int j = 0; j < k; ++j) opened[j].owner = opened_nodes;
      // The opened child's children take its slot, the slots after it move up.
      for (int i = n - 1; i > widest; --i) {
        slots[i + k - 1] = slots[i];
        area[i + k - 1] = area[i];
        kids[i + k - 1] = kids[i];
      }
      for (int j = 0; j < k; ++j) {
        slots[widest + j] = opened[j];
        prepare(widest + j);
      }
      n += k - 1;
    }
    const std::uint32_t self = std::uint32_t(out.size());
    out.emplace_back();
    WideNode8 node = empty_node<WideNode8>();
    for (int i = 0; i < 8; ++i) node.treelet_parent[i] = parent[i];
    for (int i = 0; i < n; ++i) {
      const Slot& s = slots[i];
      node.lo_x[i] = s.lo[0], node.lo_y[i] = s.lo[1], node.lo_z[i] = s.lo[2];
      node.hi_x[i] = s.hi[0], node.hi_y[i] = s.hi[1], node.hi_z[i] = s.hi[2];
      node.blocks[i] = s.blocks;
      node.owner[i] = s.owner;
      node.child[i] = (s.child & kLeafBit) ? s.child : widen(s.child);
    }
    out[self] = node;
    return self;
  }
};

/// Whether treelet node u of `n` is t or below it.
bool within(const WideNode8& n, std::uint8_t u, std::uint8_t t) {
  for (; u != t; u = n.treelet_parent[u])
    if (u == 0) return false;
  return true;
}

struct Narrower {
  std::span<const WideNode8> in;
  BigVector<WideNode4>& out;

  /// Emits the 4-wide node t of the treelet of 8-wide node `index`, whose slots start at `first`
  /// (and, depth first, the nodes below it, in collapse_to_wide's order); returns its index.
  std::uint32_t narrow(std::uint32_t index, std::uint8_t t, int first) {
    const WideNode8& n = in[index];
    const std::uint32_t self = std::uint32_t(out.size());
    out.emplace_back();
    WideNode4 node = empty_node<WideNode4>();
    int k = 0;
    for (int i = first; i < 8 && n.child[i] != kEmptySlot && within(n, n.owner[i], t);) {
      if (n.owner[i] == t) {  // one of t's own slots
        node.lo_x[k] = n.lo_x[i], node.lo_y[k] = n.lo_y[i], node.lo_z[k] = n.lo_z[i];
        node.hi_x[k] = n.hi_x[i], node.hi_y[k] = n.hi_y[i], node.hi_z[k] = n.hi_z[i];
        node.blocks[k] = n.blocks[i];
        node.child[k] = (n.child[i] & kLeafBit) ? n.child[i] : narrow(n.child[i], 0, 0);
        ++i;
      } else {  // a child of t that was opened: the run of slots below it, its box their union
        std::uint8_t c = n.owner[i];
        while (n.treelet_parent[c] != t) c = n.treelet_parent[c];
        float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        const int run = i;
        for (; i < 8 && n.child[i] != kEmptySlot && within(n, n.owner[i], c); ++i) {
          lo[0] = std::min(lo[0], n.lo_x[i]), lo[1] = std::min(lo[1], n.lo_y[i]), lo[2] = std::min(lo[2], n.lo_z[i]);
          hi[0] = std::max(hi[0], n.hi_x[i]), hi[1] = std::max(hi[1], n.hi_y[i]), hi[2] = std::max(hi[2], n.hi_z[i]);
        }
        node.lo_x[k] = lo[0], node.lo_y[k] = lo[1], node.lo_z[k] = lo[2];
        node.hi_x[k] = hi[0], node.hi_y[k] = hi[1], node.hi_z[k] = hi[2];
        node.blocks[k] = 0;
        node.child[k] = narrow(index, c, run);
      }
      ++k;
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

BigVector<WideNode4> narrow_to_4(std::span<const WideNode8> nodes) {
  BigVector<WideNode4> out;
  if (nodes.empty()) return out;
  out.reserve(2 * nodes.size());
  Narrower{nodes, out}.narrow(0, 0, 0);
  return out;
}

}  // namespace quadvis::bvh
