// Meshes larger than quadvis's index types hold are refused, by name, before anything is built.
// (No test can allocate 2^31 triangles: the check takes the counts.)
#include "io/openmesh_import_scan.hpp"

#include <quadvis/error.hpp>

#include <gtest/gtest.h>

#include <string>

namespace quadvis::io::detail {
namespace {

std::string refusal(std::uint64_t vertices, std::uint64_t triangles, std::uint64_t corners) {
  try {
    check_mesh_size("big.ply", vertices, triangles, corners);
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

TEST(MeshLimits, TheLargestMeshTheQuadBvhHoldsIsAccepted) {
  EXPECT_EQ(refusal(kMaxVertices, kMaxTriangles, kMaxCorners), "");
  // The bound comes from the node layout: a child reference is kLeafBit | index.
  EXPECT_EQ(kMaxTriangles, 0x7fffffffu);
}

TEST(MeshLimits, TwoToTheThirtyFirstTrianglesAreRefusedNamingTheFileAndTheBound) {
  EXPECT_EQ(refusal(1000, std::uint64_t(1) << 31, 1000),
            "big.ply: too many triangles for the quad-BVH (2147483648 after triangulating the polygons; it holds at "
            "most 2147483647)");
}

TEST(MeshLimits, TooManyVerticesOrCornersAreRefused) {
  EXPECT_EQ(refusal(std::uint64_t(1) << 31, 1, 3),
            "big.ply: too many vertices (2147483648; quadvis reads at most 2147483647)");
  EXPECT_EQ(refusal(3, 1, std::uint64_t(1) << 32), "big.ply: too many polygon corners (4294967296; at most 4294967295 in all)");
}

}  // namespace
}  // namespace quadvis::io::detail
