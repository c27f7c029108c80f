// The SSE4.1 kernels: the traversal loops over __m128 lanes (simd::Sse41). The baseline
// build flags (x86-64-v2) already include SSE4.1, so this file needs no flags of its own.
#include "bvh/traverse.hpp"
#include "simd/vfloat4_sse41.hpp"

namespace quadvis::bvh {
const KernelTable kKernelsSse41{&occluded_batch<simd::Sse41>, &intersect_batch<simd::Sse41>};
}
