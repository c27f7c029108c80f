// quadvis_subdivide IN OUT --levels K: midpoint-subdivides a mesh K times (4^K as many
// triangles, the same surface) and writes it — the meshes of the README's scaling runs,
// made from a real scan. OUT's extension picks the format (.ply is binary and exact).
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <cstdio>
#include <exception>
#include <string>

int main(int argc, char** argv) {
  CLI::App app{"midpoint-subdivide a mesh: 4^K as many triangles, the same surface"};
  std::string in, out;
  unsigned levels = 1;
  app.add_option("IN", in, "mesh file")->required();
  app.add_option("OUT", out, "output mesh (.ply .obj .off)")->required();
  app.add_option("--levels", levels, "times to subdivide")->check(CLI::Range(0u, 15u));
  CLI11_PARSE(app, argc, argv);
  try {
    quadvis::io::check_output_folder(out);
    const quadvis::Mesh mesh = quadvis::io::read_mesh(in, quadvis::MeshDiagnosis::none);
    const quadvis::Mesh finer = quadvis::scenes::subdivide(mesh, levels);
    quadvis::io::write_mesh(out, finer);
    fmt::print("{}: {} triangles, {} vertices\n", out, finer.triangles.size(), finer.positions.size());
    return 0;
  } catch (const quadvis::InputError& e) {
    fmt::print(stderr, "quadvis_subdivide: error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "quadvis_subdivide: error: {}\n", e.what());
    return 1;
  }
}
