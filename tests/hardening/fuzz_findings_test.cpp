// What fuzzing found (tests/fuzz/regressions/), each with the message a user now gets. The replay
// test (tests/fuzz/replay_test.cpp) runs them through the fuzz targets' own checks as well.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace quadvis {
namespace {

std::filesystem::path regression(const std::string& name) {
  return std::filesystem::path(QUADVIS_SOURCE_DIR) / "tests" / "fuzz" / "regressions" / name;
}

std::string import_error(const std::filesystem::path& file) {
  try {
    (void)io::read_mesh(file);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(read without an error)";
}

TEST(FuzzFindings, AnOmHalfedgeTexcoordChunkOfOneDimensionIsRefusedInsteadOfAbortingInOpenMesh) {
  const auto file = regression("mesh_om/halfedge_texcoord_chunk_of_1_dimension.om");
  EXPECT_EQ(import_error(file), file.string() + ": malformed: OM chunk 1 holds halfedge texture coordinates of 1 dimensions");
}

TEST(FuzzFindings, AnOmCustomPropertyOfAnUnknownTypeIsAnInputErrorNamingTheFile) {
  const auto file = regression("mesh_om/custom_property_of_unknown_type.om");
  const std::string message = import_error(file);
  EXPECT_EQ(message.rfind(file.string() + ": malformed: OpenMesh's reader refused the file (Type not supported", 0), 0u)
      << message;
}

}  // namespace
}  // namespace quadvis
