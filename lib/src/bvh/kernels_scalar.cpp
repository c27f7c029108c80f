// The reference kernels: the traversal loops over plain 4-lane arrays (simd::Scalar).
#include "bvh/traverse.hpp"

namespace quadvis::bvh {
const KernelTable kKernelsScalar{&occluded_batch<simd::Scalar>, &intersect_batch<simd::Scalar>};
}
