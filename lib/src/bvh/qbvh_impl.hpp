#pragma once
// Private to lib/src/bvh: what a Qbvh holds, shared by the builder (qbvh_tracer.cpp) and the
// .qbvh file code (bvh_file.cpp), which makes a Qbvh whose nodes and blocks live in a mapped file.

#include "bvh/collapse_to_wide.hpp"
#include "bvh/big_array.hpp"
#include "bvh/wide_node.hpp"

#include <quadvis/bvh.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>

namespace quadvis {

struct Qbvh::Impl {
  bvh::WideBvh4 tree;                    ///< built: owns the nodes and blocks (empty when loaded)
  std::shared_ptr<const void> storage;   ///< loaded: keeps the mapping (or buffer) `view` points into
  bvh::BigVector<bvh::WideNode8> nodes8;      ///< avx2: the 8-wide nodes its single-ray kernels walk (set_isa)
  bvh::QbvhView view;
  std::size_t node_count = 0, block_count = 0;  ///< of view.nodes, view.blocks
  /// The triangles of the mesh it was built for or loaded against (with view.mesh_positions, what
  /// save fingerprints). Buffer pointers, not a Mesh*: they stay valid when the Mesh is moved.
  const Triangle* mesh_triangles = nullptr;
  std::size_t mesh_triangle_count = 0;
  BuildOptions options;                  ///< the builder's options (saved in the file)
  const bvh::KernelTable* kernels = nullptr;
  Isa isa = Isa::scalar;
  BvhStats stats;

  /// The 4-wide nodes it holds: empty for a tree built on avx2 (see four_wide).
  std::span<const bvh::WideNode4> nodes() const { return {view.nodes, node_count}; }
  std::span<const bvh::Tri4> blocks() const { return {view.blocks, block_count}; }
};

/// The one door into Qbvh's private parts (a friend of Qbvh), for the file code.
struct QbvhAccess {
  static const Qbvh::Impl& impl(const Qbvh& q) { return *q.impl_; }
  static std::unique_ptr<Qbvh> make(std::unique_ptr<Qbvh::Impl> impl) {
    return std::unique_ptr<Qbvh>(new Qbvh(std::move(impl)));
  }
};

namespace bvh {
/// The fingerprint of bvh_file.hpp, of a mesh's positions and triangles.
std::uint64_t mesh_fingerprint(std::span<const Vec3f> positions, std::span<const Triangle> triangles);
/// The tree's shape (build_ms left 0): node_bytes and triangle_bytes from the counts.
BvhStats wide_stats(std::span<const WideNode4> nodes, std::size_t blocks, std::size_t triangles);
/// The kernels of `isa`; throws std::invalid_argument for a path this CPU cannot run.
const KernelTable& kernels_for(Isa isa);
/// Makes `q` (its view over nodes and blocks set) trace with `isa`: its kernels, and for avx2 the
/// 8-wide nodes widened from its 4-wide ones (q.nodes8, view.nodes8).
void set_isa(Qbvh::Impl& q, Isa isa);
/// A tree's 4-wide nodes: those it holds, or (a tree built on avx2) made back from its 8-wide ones.
struct FourWideNodes {
  BigVector<WideNode4> made;
  std::span<const WideNode4> nodes;
};
FourWideNodes four_wide(const Qbvh::Impl& q);

/// xxHash64 (Yann Collet; the algorithm of its XXH64 spec), streaming: update() any number of
/// times, digest() at the end. The checksum and mesh fingerprint of .qbvh files (bvh_file.hpp).
class XxHash64 {
public:
  explicit XxHash64(std::uint64_t seed = 0);
  void update(const void* data, std::size_t bytes);
  std::uint64_t digest() const;
  static std::uint64_t of(const void* data, std::size_t bytes, std::uint64_t seed = 0);

private:
  std::uint64_t v_[4];
  std::uint64_t seed_;
  std::uint64_t total_ = 0;
  unsigned char buffer_[32];
  std::size_t buffered_ = 0;
};

/// Writes the .qbvh bytes of `bvh` to `file` (created or truncated), not atomically: save_qbvh
/// (quadvis_io) calls it on a temporary. Errors say `name` (the target the user gave): RunError.
void write_qbvh_file(const Qbvh& bvh, const std::filesystem::path& file, const std::string& name);
}  // namespace bvh

}  // namespace quadvis
