#pragma once
// Real meshes from Debian's libcgal-demo package, extracted into the build tree.
#include <filesystem>
#include <optional>
#include <string>

namespace quadvis::test {

/// Path of a libcgal-demo mesh (e.g. "armadillo.off") when it was extracted, else nullopt.
std::optional<std::filesystem::path> real_mesh(const std::string& name);

}  // namespace quadvis::test

/// Skips the current test with a clear message when the real mesh is absent.
#define QUADVIS_REQUIRE_REAL_MESH(var, name)                                                 \
  const auto var##_opt = ::quadvis::test::real_mesh(name);                                  \
  if (!var##_opt) GTEST_SKIP() << "libcgal-demo mesh " << (name)                            \
                               << " not found (apt-get install libcgal-demo)";             \
  const std::filesystem::path var = *var##_opt
