// The binary BVH baseline: 32-byte nodes, one box at a time, one triangle at a time, with the
// same conservative slab test and the same watertight triangle test as the quad-BVH.
#include "bvh/primitives.hpp"
#include "bvh/traverse.hpp"

#include <quadvis/bvh.hpp>

#include <chrono>
#include <stdexcept>
#include <utility>

namespace quadvis {

namespace {
/// A triangle in leaf order: its vertices (copied, as the quad-BVH's blocks are) and its id.
struct Tri1 {
  Vec3f a, b, c;
  std::uint32_t id;
};
static_assert(sizeof(Tri1) == 40);
}  // namespace

struct Bvh2::Impl {
  bvh::BigVector<bvh::BinaryNode> nodes;
  bvh::BigVector<Tri1> tris;
  const Mesh* mesh = nullptr;
  BvhStats stats;

  template <bool AnyHit>
  bool trace(const Ray& ray, Hit* best) const;
};

namespace {

struct BoxRay {
  Vec3f o, inv;
  bool neg[3];
};

/// The scalar form of bvh::box_test (traverse.hpp), same operations and NaN handling.
inline bool box_hit(const BoxRay& r, const Aabb& b, float tnear, float tfar, float& entry) {
  float near_t[3], far_t[3];
  for (int k = 0; k < 3; ++k) {
    near_t[k] = ((r.neg[k] ? b.hi[k] : b.lo[k]) - r.o[k]) * r.inv[k];
    far_t[k] = ((r.neg[k] ? b.lo[k] : b.hi[k]) - r.o[k]) * r.inv[k];
  }
  // max/min with SSE's rule (second operand when either is NaN): a NaN axis constrains nothing.
  auto mx = [](float a, float c) { return a > c ? a : c; };
  auto mn = [](float a, float c) { return a < c ? a : c; };
  entry = mx(near_t[0], mx(near_t[1], mx(near_t[2], tnear)));
  const float exit = mn(far_t[0], mn(far_t[1], mn(far_t[2], tfar))) * bvh::kRobustFarScale;
  return entry <= exit;
}

}  // namespace

template <bool AnyHit>
bool Bvh2::Impl::trace(const Ray& ray, Hit* best) const {
  if (nodes.empty()) return false;
  const geometry::WatertightRay w = geometry::prepare_watertight(ray);
  if (!w.valid) return false;
  BoxRay br{ray.origin, {1.0f / ray.dir.x, 1.0f / ray.dir.y, 1.0f / ray.dir.z}, {}};
  for (int k = 0; k < 3; ++k) br.neg[k] = std::signbit(br.inv[k]);
  const bool has_skip = ray.skip_vertex != kInvalid || ray.skip_triangle != kInvalid;
  float tfar = ray.tfar;
  bool found = false;
  struct Entry {
    std::uint32_t node;
    float dist;
  };
  Entry stack[bvh::kMaxBinaryDepth + 8];
  int top = 0;
  float root_entry;
  if (!box_hit(br, nodes[0].bounds, ray.tnear, tfar, root_entry)) return false;
  stack[top++] = {0, root_entry};
  while (top > 0) {
    const Entry e = stack[--top];
    if (!AnyHit && e.dist > tfar * bvh::kRobustFarScale) continue;
    const bvh::BinaryNode& n = nodes[e.node];
    if (n.leaf()) {
      for (std::uint32_t i = n.index; i < n.index + n.count; ++i) {
        const Tri1& tri = tris[i];
        geometry::TriangleHit h;
        if (!geometry::intersect_watertight(w, tri.a, tri.b, tri.c, tfar, h)) continue;
        if (has_skip && skips(*mesh, ray, tri.id)) continue;
        if (AnyHit) return true;
        if (!found || h.t < best->t || (h.t == best->t && tri.id < best->triangle)) {
          *best = {h.t, tri.id, h.u, h.v};
          found = true;
          tfar = h.t;
        }
      }
      continue;
    }
    const std::uint32_t l = e.node + 1, r = n.index;
    float dl, dr;
    const bool hl = box_hit(br, nodes[l].bounds, ray.tnear, tfar, dl);
    const bool hr = box_hit(br, nodes[r].bounds, ray.tnear, tfar, dr);
    if (hl && hr) {
      // Push the farther first so the nearer is visited first.
      if (dl <= dr) {
        stack[top++] = {r, dr};
        stack[top++] = {l, dl};
      } else {
        stack[top++] = {l, dl};
        stack[top++] = {r, dr};
      }
    } else if (hl) {
      stack[top++] = {l, dl};
    } else if (hr) {
      stack[top++] = {r, dr};
    }
  }
  return found;
}

Bvh2::Bvh2(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Bvh2::~Bvh2() = default;

std::unique_ptr<Bvh2> Bvh2::build(const Mesh& mesh, const BuildOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  auto impl = std::make_unique<Impl>();
  impl->mesh = &mesh;
  bvh::BinaryBvh binary = bvh::build_binned_sah(bvh::gather_primitives(mesh), options, 1);
  impl->tris.resize(binary.prim_index.size());
  for (std::size_t i = 0; i < binary.prim_index.size(); ++i) {
    const std::uint32_t id = binary.prim_index[i];  // the records' ids: mesh triangles
    const Triangle& t = mesh.triangles[id];
    impl->tris[i] = {mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]], id};
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  impl->stats = bvh::binary_stats(binary);
  impl->stats.build_ms = ms;
  impl->stats.node_bytes = binary.nodes.size() * sizeof(bvh::BinaryNode);
  impl->stats.triangle_bytes = impl->tris.size() * sizeof(Tri1);
  impl->nodes = std::move(binary.nodes);
  return std::unique_ptr<Bvh2>(new Bvh2(std::move(impl)));
}

void Bvh2::occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("occluded: output size differs from ray count");
  for (std::size_t i = 0; i < rays.size(); ++i) out[i] = impl_->trace<true>(rays[i], nullptr) ? 1 : 0;
}

void Bvh2::intersect(std::span<const Ray> rays, std::span<Hit> out) const {
  if (out.size() != rays.size()) throw std::invalid_argument("intersect: output size differs from ray count");
  for (std::size_t i = 0; i < rays.size(); ++i) {
    Hit h;
    if (!impl_->trace<false>(rays[i], &h)) h = Hit{};
    out[i] = h;
  }
}

const BvhStats& Bvh2::stats() const { return impl_->stats; }

}  // namespace quadvis
