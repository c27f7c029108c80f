// The reference kernels: the traversal loops over plain 4-lane arrays (simd::Scalar), and the
// packet loop over plain 16-lane arrays, so the packet logic is tested on every CPU.
#include "bvh/traverse.hpp"
#include "bvh/traverse_packet.hpp"

namespace quadvis::bvh {
const KernelTable kKernelsScalar{&occluded_batch<simd::Scalar>, &intersect_batch<simd::Scalar>,
                                 &occluded_from_origin_batch<simd::Scalar, simd::Scalar>};
}
