#include "bvh/collapse_to_wide.hpp"
#include "bvh/primitives.hpp"
#include "bvh/qbvh_impl.hpp"
#include "bvh/widen_to_8.hpp"

#include <quadvis/bvh.hpp>

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <utility>

namespace quadvis {

BvhStats bvh::wide_stats(std::span<const bvh::WideNode4> nodes, std::size_t blocks, std::size_t triangles) {
  BvhStats s;
  s.triangles = triangles;
  s.node_bytes = nodes.size() * sizeof(bvh::WideNode4);
  s.triangle_bytes = blocks * sizeof(bvh::Tri4);
  if (nodes.empty()) return s;
  float root_area = 0;
  {
    Aabb root;
    const bvh::WideNode4& r = nodes[0];
    for (int i = 0; i < 4; ++i)
      if (r.child[i] != bvh::kEmptySlot) {
        root.extend(Vec3f{r.lo_x[i], r.lo_y[i], r.lo_z[i]});
        root.extend(Vec3f{r.hi_x[i], r.hi_y[i], r.hi_z[i]});
      }
    root_area = root.half_area();
  }
  const double inv_root = 1.0 / std::max(double(root_area), 1e-300);
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 0u}};
  double depth_sum = 0;
  s.sah_cost = bvh::kSahNodeCost;  // the root is always visited
  while (!stack.empty()) {
    const auto [index, depth] = stack.back();
    stack.pop_back();
    ++s.inner_nodes;
    const bvh::WideNode4& n = nodes[index];
    for (int i = 0; i < 4; ++i) {
      if (n.child[i] == bvh::kEmptySlot) continue;
      Aabb b;
      b.extend(Vec3f{n.lo_x[i], n.lo_y[i], n.lo_z[i]});
      b.extend(Vec3f{n.hi_x[i], n.hi_y[i], n.hi_z[i]});
      const double rel = double(b.half_area()) * inv_root;
      if (n.child[i] & bvh::kLeafBit) {
        ++s.leaves;
        depth_sum += double(depth + 1);
        s.max_leaf_depth = std::max(s.max_leaf_depth, depth + 1);
        s.sah_cost += rel * double(n.blocks[i]) * bvh::kSahTriangleCost;  // one 4-wide test per block
      } else {
        s.sah_cost += rel * bvh::kSahNodeCost;
        stack.push_back({n.child[i], depth + 1});
      }
    }
  }
  s.mean_leaf_depth = depth_sum / double(s.leaves);
  s.mean_leaf_size = double(triangles) / double(s.leaves);
  return s;
}

const bvh::KernelTable& bvh::kernels_for(Isa isa) {
  if (!isa_available(isa))
    throw std::invalid_argument(std::string("Qbvh: the ") + isa_name(isa) +
                                " kernels cannot run on this CPU (available_isas() lists those that can)");
  switch (isa) {
    case Isa::scalar: return bvh::kKernelsScalar;
    case Isa::sse41: return bvh::kKernelsSse41;
    case Isa::avx2: return bvh::kKernelsAvx2;
  }
  throw std::invalid_argument("unknown ISA");
}

void bvh::set_isa(Qbvh::Impl& q, Isa isa) {
  q.isa = isa;
  q.kernels = &bvh::kernels_for(isa);
  q.nodes8 = isa == Isa::avx2 ? bvh::widen_to_8(q.nodes()) : bvh::BigVector<bvh::WideNode8>{};
  q.view.nodes8 = q.nodes8.empty() ? nullptr : q.nodes8.data();
}

bvh::FourWideNodes bvh::four_wide(const Qbvh::Impl& q) {
  bvh::FourWideNodes f;
  if (q.view.nodes || q.nodes8.empty()) {
    f.nodes = q.nodes();
  } else {
    f.made = bvh::narrow_to_4(q.nodes8);
    f.nodes = f.made;
  }
  return f;
}

void release_build_memory() { bvh::release_kept_mappings(); }

Qbvh::Qbvh(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Qbvh::~Qbvh() = default;

std::unique_ptr<Qbvh> Qbvh::build(const Mesh& mesh, const BuildOptions& options, Isa isa) {
  const auto start = std::chrono::steady_clock::now();
  (void)bvh::kernels_for(isa);  // a path this CPU cannot run is refused before the work
  auto impl = std::make_unique<Impl>();
  std::size_t triangles = 0;
  {  // the binary tree is freed before the 8-wide nodes are made
    const bvh::BinaryBvh binary = bvh::build_binned_sah(bvh::gather_primitives(mesh), options, 4);  // frees the records
    impl->tree = bvh::collapse_to_wide(binary, mesh.positions, mesh.triangles);
    triangles = binary.prim_index.size();
  }
  impl->mesh_triangles = mesh.triangles.data();
  impl->mesh_triangle_count = mesh.triangles.size();
  impl->options = options;
  impl->node_count = impl->tree.nodes.size();
  impl->block_count = impl->tree.blocks.size();
  impl->view.nodes = impl->tree.nodes.empty() ? nullptr : impl->tree.nodes.data();
  impl->view.blocks = impl->tree.blocks.data();
  impl->view.mesh_positions = mesh.positions.data();
  impl->view.mesh_vertices = mesh.positions.size();
  bvh::set_isa(*impl, isa);  // on avx2, widening to 8 is part of the build
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  impl->stats = bvh::wide_stats(impl->nodes(), impl->block_count, triangles);
  impl->stats.wide8_node_bytes = impl->nodes8.size() * sizeof(bvh::WideNode8);
  impl->stats.build_ms = ms;
  if (!impl->nodes8.empty()) {  // the avx2 kernels walk the 8-wide nodes only: the 4-wide ones go
    bvh::BigVector<bvh::WideNode4>().swap(impl->tree.nodes);  // freed (`= {}` would only clear them)
    impl->view.nodes = nullptr;
    impl->node_count = 0;
    impl->stats.holds_nodes = false;
  }
  return std::unique_ptr<Qbvh>(new Qbvh(std::move(impl)));
}

void Qbvh::occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("occluded: output size differs from ray count");
  impl_->kernels->occluded(impl_->view, rays.data(), out.data(), rays.size());
}

void Qbvh::occluded_from_origin(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("occluded_from_origin: output size differs from ray count");
  impl_->kernels->occluded_from_origin(impl_->view, rays.data(), out.data(), rays.size());
}

void Qbvh::intersect(std::span<const Ray> rays, std::span<Hit> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("intersect: output size differs from ray count");
  impl_->kernels->intersect(impl_->view, rays.data(), out.data(), rays.size());
}

std::string Qbvh::name() const { return std::string("qbvh-") + isa_name(impl_->isa); }
const BvhStats& Qbvh::stats() const { return impl_->stats; }
Isa Qbvh::isa() const { return impl_->isa; }

namespace {
/// The counting copy of the loop `q`'s single-ray kernels run: on avx2 the 8-wide loop over its
/// 8-wide nodes; on scalar and sse41 the SSE4.1 loop over its 4-wide nodes (the scalar reference
/// visits in the same order). Only a tree built on avx2 lets its 4-wide nodes go, and it counts
/// on its 8-wide ones.
struct CountingPath {
  const bvh::CountingKernels* kernels;
  unsigned node_width;
};
CountingPath counting_path(const Qbvh::Impl& q) {
  if (q.isa == Isa::avx2) return {&bvh::kCountingAvx2, 8};
  return {&bvh::kCountingSse41, 4};
}

TraversalCounts counts_of(const bvh::KernelCounts& c, std::size_t rays, std::size_t hits, unsigned node_width) {
  TraversalCounts t;
  t.rays = rays;
  t.hits = hits;
  t.nodes = c.nodes;
  t.blocks = c.blocks;
  t.candidates = c.candidates;
  t.node_width = node_width;
  return t;
}
}  // namespace

TraversalCounts Qbvh::count_occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("count_occluded: output size differs from ray count");
  const CountingPath path = counting_path(*impl_);
  bvh::KernelCounts c;
  path.kernels->occluded(impl_->view, rays.data(), out.data(), rays.size(), c);
  return counts_of(c, rays.size(), std::size_t(std::count(out.begin(), out.end(), std::uint8_t(1))), path.node_width);
}

TraversalCounts Qbvh::count_intersect(std::span<const Ray> rays, std::span<Hit> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("count_intersect: output size differs from ray count");
  const CountingPath path = counting_path(*impl_);
  bvh::KernelCounts c;
  path.kernels->intersect(impl_->view, rays.data(), out.data(), rays.size(), c);
  return counts_of(c, rays.size(), std::size_t(std::count_if(out.begin(), out.end(), [](const Hit& h) { return h.hit(); })),
                   path.node_width);
}

}  // namespace quadvis
