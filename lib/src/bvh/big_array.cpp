#include "bvh/big_array.hpp"

namespace quadvis::bvh {
namespace {

struct KeptMapping {
  void* p;
  std::size_t length;
};

/// The kept mappings (few: at most kMappingCacheMax / kHugeArrayMin of them), under one lock.
struct MappingCache {
  std::mutex mutex;
  std::vector<KeptMapping> kept;
  std::size_t bytes = 0;
};

MappingCache& cache() {
  static MappingCache* c = new MappingCache;  // never destroyed: frees may come during exit
  return *c;
}

}  // namespace

void* take_kept_mapping(std::size_t length) noexcept {
#ifdef QUADVIS_BIG_ARRAY_MAPPINGS
  MappingCache& c = cache();
  const std::lock_guard lock(c.mutex);
  std::size_t best = c.kept.size();
  for (std::size_t i = 0; i < c.kept.size(); ++i)
    if (c.kept[i].length >= length && (best == c.kept.size() || c.kept[i].length < c.kept[best].length)) best = i;
  if (best == c.kept.size()) return nullptr;
  const KeptMapping m = c.kept[best];
  c.kept.erase(c.kept.begin() + std::ptrdiff_t(best));
  c.bytes -= m.length;
  if (m.length > length) munmap(static_cast<unsigned char*>(m.p) + length, m.length - length);
  return m.p;
#else
  (void)length;
  return nullptr;
#endif
}

void release_kept_mappings() noexcept {
#ifdef QUADVIS_BIG_ARRAY_MAPPINGS
  MappingCache& c = cache();
  const std::lock_guard lock(c.mutex);
  for (const KeptMapping& m : c.kept) munmap(m.p, m.length);
  c.kept.clear();
  c.bytes = 0;
#endif
}

bool keep_mapping(void* p, std::size_t length) noexcept {
#ifdef QUADVIS_BIG_ARRAY_MAPPINGS
  if (length > kCachedMappingMax) return false;
  MappingCache& c = cache();
  const std::lock_guard lock(c.mutex);
  // Full: the oldest kept mappings go first (a process building other meshes needs other sizes).
  while (!c.kept.empty() && c.bytes + length > kMappingCacheMax) {
    munmap(c.kept.front().p, c.kept.front().length);
    c.bytes -= c.kept.front().length;
    c.kept.erase(c.kept.begin());
  }
  try {
    c.kept.push_back({p, length});
  } catch (...) {
    return false;
  }
  c.bytes += length;
  return true;
#else
  (void)p;
  (void)length;
  return false;
#endif
}

}  // namespace quadvis::bvh
