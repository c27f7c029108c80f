// The scenes shipped in data/ are the generator's current output, and read back as the scenes.
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace quadvis::scenes {
namespace {

namespace fs = std::filesystem;

const fs::path kData = fs::path(QUADVIS_SOURCE_DIR) / "data";

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(SceneDataFiles, AreExactlyWhatTheGeneratorWritesToday) {
  const fs::path dir = fs::temp_directory_path() / ("quadvis_scenes_test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string command = std::string(QUADVIS_GENERATE_SCENES) + " '" + dir.string() + "' > /dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  std::size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    ++files;
    const fs::path shipped = kData / entry.path().filename();
    EXPECT_TRUE(fs::exists(shipped)) << shipped << " is missing: run build/tools/quadvis_generate_scenes data";
    EXPECT_TRUE(slurp(shipped) == slurp(entry.path()))
        << shipped << " is stale: run build/tools/quadvis_generate_scenes data";
    EXPECT_LT(fs::file_size(entry.path()), 300u * 1024u) << "data/ files stay small";
  }
  EXPECT_EQ(files, 8u);
  EXPECT_NE(slurp(kData / "README.md").find("quadvis_generate_scenes"), std::string::npos);
  fs::remove_all(dir);
}

/// The file, read by the project's importer, is the scene: same positions bit for bit (the
/// generator writes shortest round-trip floats) and same polygons, hence same triangles.
void expect_file_is(const char* name, const Mesh& scene) {
  SCOPED_TRACE(name);
  const Mesh read = io::read_mesh(kData / name);
  EXPECT_EQ(read.positions, scene.positions);
  EXPECT_EQ(read.polygon_offsets, scene.polygon_offsets);
  EXPECT_EQ(read.polygon_indices, scene.polygon_indices);
  EXPECT_EQ(read.triangles, scene.triangles);
}

TEST(SceneDataFiles, ReadBackAsTheScenesTheyWereMadeFrom) {
  expect_file_is("open_box.off", open_box(16));
  expect_file_is("floor_with_wall.off", floor_with_wall(16));
  expect_file_is("well_r1_h1.off", well(1.0f, 1.0f, 64));
  expect_file_is("well_r1_h2.off", well(1.0f, 2.0f, 64));
  expect_file_is("well_r2_h1.off", well(2.0f, 1.0f, 64));
  expect_file_is("torus.off", torus(1.0f, 0.25f, 64, 32));
  expect_file_is("icosphere.off", icosphere(4, 1.0f));
  expect_file_is("city_block.off", city_block(4, 10.0f, 40));
}

}  // namespace
}  // namespace quadvis::scenes
