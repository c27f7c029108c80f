#pragma once
// Binned SAH top-down build of a binary BVH (Wald, "On fast construction of SAH-based
// bounding volume hierarchies", 2007): ranges above 64 primitives binned with 2 x options.bins
// bins (at most 64), ranges of 17..64 with options.bins, ranges of at most 16 split by an exact
// sweep over their sorted centroids. The builder sees only boxes and centroids, never a mesh.
// Parallel with TBB over subtrees and over binning of large ranges; deterministic: every
// decision depends only on the input, and node indices are assigned in depth-first order after
// the build, so any thread count gives the same tree.

#include "bvh/big_array.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/vec3.hpp>

#include <cstddef>
#include <cstdint>
#include <new>
#include <span>
#include <vector>

namespace quadvis::bvh {

/// A binary node, 32 bytes. Inner (count == 0): children are this + 1 and `index`.
/// Leaf (count > 0): primitives prim_index[index .. index + count).
struct BinaryNode {
  Aabb bounds;              // 24 B
  std::uint32_t index = 0;  //  4 B
  std::uint32_t count = 0;  //  4 B
  bool leaf() const { return count != 0; }
};
static_assert(sizeof(BinaryNode) == 32);

struct BinaryBvh {
  BigVector<BinaryNode> nodes;             ///< depth-first order; nodes[0] is the root
  /// Leaf order → input primitive: its index in the boxes and centroids, or its record's id (from
  /// gather_primitives: the mesh's triangle).
  BigVector<std::uint32_t> prim_index;
  std::size_t scratch_bytes = 0;           ///< the arena the subtrees were built in (freed), for tests
};

/// Builds over primitives i with boxes[i], centroids[i]. Leaves hold at most
/// options.max_leaf_size primitives. Below depth kMaxBinaryDepth - 33 the SAH chooses; past it
/// the range is split at its median, so the depth never exceeds kMaxBinaryDepth.
/// `leaf_packing`: how many triangles one test covers (4 for the quad-BVH's packed leaves,
/// 1 for the binary BVH); the SAH counts a leaf's cost in those tests, so the quad-BVH gets
/// full leaves where a binary tree would split further.
BinaryBvh build_binned_sah(std::span<const Aabb> boxes, std::span<const Vec3f> centroids,
                           const BuildOptions& options, unsigned leaf_packing);

/// One primitive as the builder takes and moves it: its box, its centroid and its id in 48
/// aligned bytes, partitioned in place so that every pass below the root streams contiguous
/// memory (an array of indices into the boxes and centroids would read them at random once a
/// range's indices are scattered, a DRAM access each on meshes larger than the caches).
/// Lanes 3 of lo and hi are 0.0f, so box arithmetic on them stays in normal floats; lane 3 of
/// the centroid holds the id, so centroid arithmetic blends it out first.
struct alignas(16) PrimRef {
  float lo[4];
  float hi[4];
  float c[3];
  std::uint32_t id;
};
static_assert(sizeof(PrimRef) == 48);

/// The builder's records, in allocate_big's memory (huge pages from 2 MiB on), left
/// uninitialized: whoever fills them first touches them there, in parallel. Move-only.
class PrimRefs {
public:
  PrimRefs() = default;
  explicit PrimRefs(std::size_t n) : data_(n ? allocate(n) : nullptr), size_(n) {}
  PrimRefs(PrimRefs&& o) noexcept : data_(o.data_), size_(o.size_) { o.data_ = nullptr, o.size_ = 0; }
  PrimRefs& operator=(PrimRefs&& o) noexcept {
    if (this != &o) {
      release();
      data_ = o.data_, size_ = o.size_;
      o.data_ = nullptr, o.size_ = 0;
    }
    return *this;
  }
  ~PrimRefs() { release(); }
  void release() noexcept {
    free_big(data_, size_ * sizeof(PrimRef));
    data_ = nullptr, size_ = 0;
  }
  std::size_t size() const { return size_; }
  PrimRef* data() const { return data_; }
  PrimRef& operator[](std::size_t i) const { return data_[i]; }

private:
  static PrimRef* allocate(std::size_t n) {
    if (n > std::size_t(-1) / sizeof(PrimRef)) throw std::bad_array_new_length();
    return static_cast<PrimRef*>(allocate_big(n * sizeof(PrimRef), 64));
  }
  PrimRef* data_ = nullptr;
  std::size_t size_ = 0;
};

/// The same build over records filled by the caller (gather_primitives): every record's lanes 3
/// of lo and hi 0.0f, distinct ids (what prim_index gives for them: gather_primitives' are the
/// mesh's triangles). The builder's choices depend on the records' order and, where a median
/// split meets equal centroids, on the order of their ids, so records in input order with ids
/// increasing build the tree the overload above builds from their boxes and centroids, with
/// prim_index[k] the id of what it gives as k. The records are consumed: partitioned in place and
/// freed before the flattened nodes are allocated.
BinaryBvh build_binned_sah(PrimRefs refs, const BuildOptions& options, unsigned leaf_packing);

/// Throws InputError for n primitives or more than the BVH's indices hold (2^31 - 1).
void check_primitive_count(std::size_t n);

/// The most primitives a leaf may hold (BuildOptions::max_leaf_size): four Tri4 blocks.
inline constexpr unsigned kMaxLeafSize = 16;

/// Traversal cost of one node visit and of one triangle test (of `leaf_packing` triangles) in the SAH.
inline constexpr double kSahNodeCost = 1.0;
inline constexpr double kSahTriangleCost = 1.0;

}  // namespace quadvis::bvh
