// The SSE4.1 kernels: the traversal loops over __m128 lanes (simd::Sse41). The baseline
// build flags (x86-64-v2) already include SSE4.1, so this file needs no flags of its own.
// occluded_from_origin is the single-ray loop: the 16-ray packets are AVX2 only (kernels_avx2.cpp).
#include "bvh/traverse.hpp"
#include "simd/vfloat4_sse41.hpp"

namespace quadvis::bvh {
namespace {
void occluded_sse41(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n) {
  occluded_batch<simd::Sse41>(bvh, rays, out, n);
}
void intersect_sse41(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n) {
  intersect_batch<simd::Sse41>(bvh, rays, out, n);
}
}  // namespace
const KernelTable kKernelsSse41{&occluded_sse41, &intersect_sse41, &occluded_sse41};

// The counting copies of the two loops above (traverse.hpp, Counters = KernelCounts), for
// Qbvh::count_occluded / count_intersect on the 4-wide nodes. Separate instantiations: the loops
// above are compiled without counters.
const CountingKernels kCountingSse41{&occluded_batch_counted<simd::Sse41, Wide4<simd::Sse41>>,
                                     &intersect_batch_counted<simd::Sse41, Wide4<simd::Sse41>>};
}  // namespace quadvis::bvh
