// The AVX2 kernels, compiled with -mavx2 (lib/CMakeLists.txt) and run only where the CPU has
// AVX2 (available_isas): single rays walk the 8-wide nodes (QbvhView::nodes8, widen_to_8.hpp),
// eight child boxes in one __m256 slab test, and the quad-BVH's Tri4 blocks in __m128 lanes;
// occluded_from_origin traces 16-ray packets in pairs of __m256 lanes over the 8-wide nodes
// (traverse_packet.hpp); kCountingAvx2 is the single-ray loop again, with counters. Everything
// instantiated here is over the Avx2 tag, so no AVX-encoded copy of a template shared with the
// SSE path exists (the linker keeps one copy of each).
// -mavx2 does not enable FMA, and -ffp-contract=off holds here as everywhere: no contraction.
#include "bvh/traverse.hpp"
#include "bvh/traverse_packet.hpp"
#include "simd/vfloat4_sse41.hpp"
#include "simd/vfloat8_avx2.hpp"

#if defined(__FMA__)
#error "kernels_avx2.cpp must be compiled without FMA: the watertight test needs unfused products"
#endif

namespace quadvis::bvh {
namespace {
using Wide = Wide8<simd::Avx2>;
void occluded_avx2(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n) {
  occluded_batch<simd::Avx2, Wide>(bvh, rays, out, n);
}
void intersect_avx2(const QbvhView& bvh, const Ray* rays, Hit* out, std::size_t n) {
  intersect_batch<simd::Avx2, Wide>(bvh, rays, out, n);
}
void occluded_from_origin_avx2(const QbvhView& bvh, const Ray* rays, std::uint8_t* out, std::size_t n) {
  occluded_from_origin_batch<simd::Avx2, simd::Avx2, Wide>(bvh, rays, out, n);
}
}  // namespace
const KernelTable kKernelsAvx2{&occluded_avx2, &intersect_avx2, &occluded_from_origin_avx2};
// The counting copies of the single-ray loops (traverse.hpp, Counters = KernelCounts), for
// Qbvh::count_occluded / count_intersect on the 8-wide nodes.
const CountingKernels kCountingAvx2{&occluded_batch_counted<simd::Avx2, Wide>, &intersect_batch_counted<simd::Avx2, Wide>};
}  // namespace quadvis::bvh
