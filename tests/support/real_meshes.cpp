#include "support/real_meshes.hpp"

namespace quadvis::test {

std::optional<std::filesystem::path> real_mesh(const std::string& name) {
  const std::filesystem::path p = std::filesystem::path(QUADVIS_REAL_MESH_DIR) / name;
  if (std::filesystem::is_regular_file(p)) return p;
  return std::nullopt;
}

}  // namespace quadvis::test
