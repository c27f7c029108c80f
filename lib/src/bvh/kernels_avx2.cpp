// The AVX2 kernels, compiled with -mavx2 (lib/CMakeLists.txt) and run only where the CPU has
// AVX2 (available_isas): occluded_from_origin traces 8-ray packets in __m256 lanes
// (traverse_packet.hpp); single rays go through the SSE4.1 kernels, which this file does not
// instantiate. Everything instantiated here is over the Avx2 tag, so no AVX-encoded copy of a
// template shared with the SSE path exists (the linker keeps one copy of each).
// -mavx2 does not enable FMA, and -ffp-contract=off holds here as everywhere: no contraction.
#include "bvh/traverse_packet.hpp"
#include "simd/vfloat4_sse41.hpp"
#include "simd/vfloat8_avx2.hpp"

#if defined(__FMA__)
#error "kernels_avx2.cpp must be compiled without FMA: the watertight test needs unfused products"
#endif

namespace quadvis::bvh {
const KernelTable kKernelsAvx2{&occluded_sse41, &intersect_sse41, &occluded_from_origin_batch<simd::Avx2, simd::Avx2>};
}
