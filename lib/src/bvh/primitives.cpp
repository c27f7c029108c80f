#include "bvh/primitives.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace quadvis::bvh {

Primitives gather_primitives(const Mesh& mesh) {
  Primitives p;
  // The area test in parallel, the (cheap, ordered) compaction serially.
  const std::size_t n = mesh.triangles.size();
  std::vector<std::uint8_t> keep(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) keep[t] = !is_degenerate(mesh, t);
  });
  p.triangle.reserve(n);
  for (std::uint32_t t = 0; t < n; ++t)
    if (keep[t]) p.triangle.push_back(t);
  p.boxes.resize(p.triangle.size());
  p.centroids.resize(p.triangle.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, p.triangle.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const Triangle& t = mesh.triangles[p.triangle[i]];
      Aabb b;
      for (int k = 0; k < 3; ++k) b.extend(mesh.positions[t[k]]);
      p.boxes[i] = b;
      p.centroids[i] = b.center();
    }
  });
  return p;
}

BvhStats binary_stats(const BinaryBvh& bvh) {
  BvhStats s;
  s.triangles = bvh.prim_index.size();
  if (bvh.nodes.empty()) return s;
  const double root_area = std::max(double(bvh.nodes[0].bounds.half_area()), 1e-300);
  // Depth-first walk with an explicit stack of (node, depth).
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 0u}};
  double depth_sum = 0;
  while (!stack.empty()) {
    const auto [i, depth] = stack.back();
    stack.pop_back();
    const BinaryNode& n = bvh.nodes[i];
    const double rel = double(n.bounds.half_area()) / root_area;
    if (n.leaf()) {
      ++s.leaves;
      depth_sum += double(depth);
      s.max_leaf_depth = std::max(s.max_leaf_depth, depth);
      s.sah_cost += rel * n.count * kSahTriangleCost;
    } else {
      ++s.inner_nodes;
      s.sah_cost += rel * kSahNodeCost;
      stack.push_back({i + 1, depth + 1});
      stack.push_back({n.index, depth + 1});
    }
  }
  s.mean_leaf_depth = depth_sum / double(s.leaves);
  s.mean_leaf_size = double(s.triangles) / double(s.leaves);
  return s;
}

}  // namespace quadvis::bvh
