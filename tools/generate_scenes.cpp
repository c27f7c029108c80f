// quadvis_generate_scenes FOLDER: writes the analytic scenes shipped in data/ as ASCII OFF files
// (data/README.md says what each one is and which answer it carries). Deterministic: running
// it again gives the same bytes, so the files in data/ can be checked against it.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <charconv>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <system_error>
#include <vector>

namespace {

namespace fs = std::filesystem;
using quadvis::Mesh;

/// Shortest text that reads back as the same float (std::to_chars), in the C locale whatever
/// the environment says, so the files are identical everywhere.
void append_number(std::string& out, float value) {
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, value);
  if (ec != std::errc()) throw quadvis::RunError("cannot format a coordinate");
  out.append(buffer, end);
}

std::string to_off(const Mesh& mesh) {
  std::string out = "OFF\n";
  out += std::to_string(mesh.vertex_count()) + ' ' + std::to_string(mesh.polygon_count()) + " 0\n";
  for (const quadvis::Vec3f& p : mesh.positions) {
    append_number(out, p.x);
    out += ' ';
    append_number(out, p.y);
    out += ' ';
    append_number(out, p.z);
    out += '\n';
  }
  // The original polygons (quads where the scene has them), not the tracing triangles.
  for (std::size_t k = 0; k < mesh.polygon_count(); ++k) {
    const std::uint32_t begin = mesh.polygon_offsets[k], end = mesh.polygon_offsets[k + 1];
    out += std::to_string(end - begin);
    for (std::uint32_t i = begin; i < end; ++i) out += ' ' + std::to_string(mesh.polygon_indices[i]);
    out += '\n';
  }
  return out;
}

void write_off(const fs::path& path, const Mesh& mesh) {
  const std::string text = to_off(mesh);
  quadvis::io::write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream file(tmp, std::ios::binary);
    file.write(text.data(), static_cast<std::streamsize>(text.size()));
    file.close();
    if (!file) throw quadvis::RunError(path.string() + ": cannot write");
  });
  std::printf("%s: %zu vertices, %zu polygons, %zu triangles, %zu bytes\n", path.string().c_str(),
              mesh.vertex_count(), mesh.polygon_count(), mesh.triangle_count(), text.size());
}

struct Scene {
  const char* file;
  std::function<Mesh()> make;
};

}  // namespace

int main(int argc, char** argv) {
  namespace scenes = quadvis::scenes;
  if (argc != 2) {
    std::fprintf(stderr, "usage: quadvis_generate_scenes FOLDER\n");
    return 2;
  }
  // The sizes keep each file under 300 KB while the polygonal answers stay close to the
  // analytic ones (data/README.md gives both where they differ).
  const std::vector<Scene> all = {
      {"open_box.off", [] { return scenes::open_box(16); }},
      {"floor_with_wall.off", [] { return scenes::floor_with_wall(16); }},
      {"well_r1_h1.off", [] { return scenes::well(1.0f, 1.0f, 64); }},
      {"well_r1_h2.off", [] { return scenes::well(1.0f, 2.0f, 64); }},
      {"well_r2_h1.off", [] { return scenes::well(2.0f, 1.0f, 64); }},
      {"torus.off", [] { return scenes::torus(1.0f, 0.25f, 64, 32); }},
      {"icosphere.off", [] { return scenes::icosphere(4, 1.0f); }},
      {"city_block.off", [] { return scenes::city_block(4, 10.0f, 40); }},
  };
  try {
    for (const Scene& scene : all) write_off(fs::path(argv[1]) / scene.file, scene.make());
  } catch (const quadvis::InputError& e) {
    std::fprintf(stderr, "quadvis_generate_scenes: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadvis_generate_scenes: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
