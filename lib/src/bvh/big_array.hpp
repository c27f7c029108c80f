#pragma once
// Memory for the build's large arrays. On this kind of machine (a virtual machine, Linux with
// transparent huge pages set to "madvise") first touching memory costs a page fault per 4 KiB
// page, several µs each: filling the 190 MB of a 3.3M-triangle tree's nodes and blocks took
// 47,000 faults, 0.6 s of a 1.7 s build. An array of 2 MiB or more is therefore a mapping of its
// own, 2 MiB-aligned and advised as huge pages before anything touches it, so it faults once per
// 2 MiB (its last partial 2 MiB in 4 KiB pages: nothing is rounded up); smaller arrays come from
// malloc. Under AddressSanitizer every array comes from malloc, where ASan guards its bounds.
// Freed mappings of up to kCachedMappingMax are kept for reuse, up to kMappingCacheMax in all
// (big_array.cpp): a process that builds again (the bench, an application rebuilding its scene)
// gets pages that are already there, as malloc's heap would give it, instead of faulting fresh
// ones — which made repeated builds of 143k–203k-triangle meshes 1.5–1.8× slower.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory_resource>
#include <mutex>
#include <new>
#include <vector>

#if defined(__linux__) && !defined(__SANITIZE_ADDRESS__)
#define QUADVIS_BIG_ARRAY_MAPPINGS 1
#include <sys/mman.h>
#endif

namespace quadvis::bvh {

inline constexpr std::size_t kHugePage = std::size_t(2) << 20;
/// From this size on an array is a mapping of its own with huge pages.
inline constexpr std::size_t kHugeArrayMin = kHugePage;
/// Whether arrays from kHugeArrayMin on are mappings of their own (Linux, not under ASan).
#ifdef QUADVIS_BIG_ARRAY_MAPPINGS
inline constexpr bool kOwnMappings = true;
#else
inline constexpr bool kOwnMappings = false;
#endif
/// The mapping's length: whole 4 KiB pages.
inline constexpr std::size_t mapped_bytes(std::size_t bytes) { return (bytes + 4095) / 4096 * 4096; }

/// The freed mappings kept for reuse: each of at most kCachedMappingMax bytes, kMappingCacheMax in
/// all (resident between builds: the memory estimate counts it, memory.cpp).
inline constexpr std::size_t kCachedMappingMax = std::size_t(32) << 20;
inline constexpr std::size_t kMappingCacheMax = std::size_t(64) << 20;
/// A kept mapping of at least `length` bytes (the smallest, its excess unmapped so that it is
/// `length` long), or null. Thread-safe.
void* take_kept_mapping(std::size_t length) noexcept;
/// Unmaps every kept mapping (release_build_memory, bvh.hpp). Thread-safe.
void release_kept_mappings() noexcept;
/// Keeps the mapping [p, p + length) for take_kept_mapping (unmapping the oldest kept ones while
/// the cache would be over kMappingCacheMax), or returns false (longer than kCachedMappingMax)
/// and leaves it alone. Thread-safe.
bool keep_mapping(void* p, std::size_t length) noexcept;

/// `bytes` of memory aligned to at least `align` (a power of two, at most 4 KiB). From
/// kHugeArrayMin on (kOwnMappings) a mapping of its own, 2 MiB-aligned and advised as huge pages
/// (a kept one if there is one long enough), kept or returned to the system when freed (through
/// malloc a freed array could stay resident in its heap whatever its size). Release with
/// free_big(p, bytes), the same bytes. Throws std::bad_alloc.
inline void* allocate_big(std::size_t bytes, std::size_t align) {
#ifdef QUADVIS_BIG_ARRAY_MAPPINGS
  if (bytes >= kHugeArrayMin) {
    const std::size_t length = mapped_bytes(bytes);
    if (void* kept = take_kept_mapping(length)) return kept;
    void* m = mmap(nullptr, length + kHugePage, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (m == MAP_FAILED) throw std::bad_alloc();
    // Keep the `length` bytes from the first 2 MiB boundary inside the mapping, unmap the rest.
    const auto start = reinterpret_cast<std::uintptr_t>(m);
    const std::uintptr_t aligned = (start + kHugePage - 1) & ~std::uintptr_t(kHugePage - 1);
    if (aligned > start) munmap(m, aligned - start);
    if (const std::size_t tail = start + kHugePage - aligned; tail > 0)  // mapping's end minus kept end
      munmap(reinterpret_cast<void*>(aligned + length), tail);
    void* p = reinterpret_cast<void*>(aligned);
    madvise(p, length, MADV_HUGEPAGE);  // a hint: if refused, the pages are 4 KiB ones
    return p;
  }
#endif
  if (align < sizeof(void*)) align = sizeof(void*);
  const std::size_t rounded = (bytes + align - 1) / align * align;  // aligned_alloc wants a multiple
  void* p = std::aligned_alloc(align, rounded == 0 ? align : rounded);
  if (!p) throw std::bad_alloc();
  return p;
}

inline void free_big(void* p, std::size_t bytes) noexcept {
  if (!p) return;
#ifdef QUADVIS_BIG_ARRAY_MAPPINGS
  if (bytes >= kHugeArrayMin) {
    if (!keep_mapping(p, mapped_bytes(bytes))) munmap(p, mapped_bytes(bytes));
    return;
  }
#endif
  (void)bytes;
  std::free(p);
}

/// A std::allocator that takes its memory from allocate_big, aligned for T. Elements made without
/// a value (resize(n), emplace_back()) are default-initialized, not value-initialized: a type
/// without a constructor or member initializers of its own (the wide nodes, the blocks, indices)
/// is left as the memory was, for whoever fills it next — every such array here is written in
/// full after it is sized, and zeroing it first cost a serial pass over the 10.9 MB of the dining
/// room's blocks, a 128-byte store for every node the collapse starts, and the cache misses of
/// both (1.4 ms of the collapse's 6.1 there). Types with member initializers (Aabb, Vec3f,
/// BinaryNode) still get them; elements made from a value are copied or moved as ever.
template <class T>
struct BigAllocator {
  using value_type = T;
  BigAllocator() = default;
  template <class U>
  BigAllocator(const BigAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    if (n > std::size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(allocate_big(n * sizeof(T), alignof(T)));
  }
  void deallocate(T* p, std::size_t n) noexcept { free_big(p, n * sizeof(T)); }
  template <class U>
  void construct(U* p) noexcept(noexcept(::new (static_cast<void*>(p)) U)) { ::new (static_cast<void*>(p)) U; }
  template <class U>
  bool operator==(const BigAllocator<U>&) const noexcept { return true; }
};

/// The vector of the build's large arrays (primitives, binary nodes, wide nodes and blocks).
template <class T>
using BigVector = std::vector<T, BigAllocator<T>>;

/// Many small arrays that live as long as one build (the binary subtrees built on each thread),
/// carved one after another out of big chunks (allocate_big, so huge pages) instead of each from
/// the heap, whose fresh memory faults per 4 KiB page. Nothing is returned before the arena
/// goes. Thread-safe: a lock around the carving, taken once per array.
class BigArena final : public std::pmr::memory_resource {
public:
  explicit BigArena(std::size_t chunk_bytes) : chunk_bytes_(chunk_bytes) {}
  BigArena(const BigArena&) = delete;
  BigArena& operator=(const BigArena&) = delete;
  ~BigArena() override {
    for (const Chunk& c : chunks_) free_big(c.data, c.bytes);
  }

  /// The chunks' bytes so far.
  std::size_t bytes() const {
    const std::lock_guard lock(mutex_);
    std::size_t total = 0;
    for (const Chunk& c : chunks_) total += c.bytes;
    return total;
  }

private:
  struct Chunk {
    unsigned char* data;
    std::size_t bytes;
  };
  void* do_allocate(std::size_t bytes, std::size_t align) override {
    const std::lock_guard lock(mutex_);
    std::size_t start = (used_ + align - 1) / align * align;
    if (chunks_.empty() || start + bytes > size_) {
      size_ = bytes > chunk_bytes_ ? bytes : chunk_bytes_;
      chunks_.reserve(chunks_.size() + 1);  // so that push_back cannot throw after the allocation
      chunks_.push_back({static_cast<unsigned char*>(allocate_big(size_, 64)), size_});
      start = 0;
    }
    used_ = start + bytes;
    return chunks_.back().data + start;
  }
  void do_deallocate(void*, std::size_t, std::size_t) override {}
  bool do_is_equal(const std::pmr::memory_resource& other) const noexcept override { return this == &other; }

  mutable std::mutex mutex_;
  std::size_t chunk_bytes_;
  std::vector<Chunk> chunks_;
  std::size_t size_ = 0, used_ = 0;  ///< of the newest chunk
};

}  // namespace quadvis::bvh
