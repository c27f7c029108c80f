// quadvis build MESH -o OUT.qbvh: builds the quad-BVH once and saves it (bvh_file.hpp), so that
// query commands given `--bvh OUT.qbvh` load it instead of building it again.
//
// Everything that can be refused is refused before the mesh is read and the tree built.
#include "command.hpp"
#include "common.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

namespace quadvis::cli {
namespace {

namespace fs = std::filesystem;

struct BuildCliOptions {
  std::string mesh;
  std::string output;
  int threads = 0;
  bool json = false;
  bool quiet = false;
};

int run_build(const BuildCliOptions& opt) {
  if (extension_of(opt.output) != ".qbvh")
    throw InputError(opt.output + ": a saved BVH is written to a .qbvh file (got '" +
                     fs::path(opt.output).extension().string() + "')");
  const fs::path output(opt.output), mesh_path(opt.mesh);
  io::check_output_paths({&output, 1}, {&mesh_path, 1});

  const ThreadLimit limit(opt.threads);  // the build is parallel
  const Scene scene = load_scene(opt.mesh, {}, 0, WritesMesh::no);
  const auto save_start = std::chrono::steady_clock::now();
  save_qbvh(*scene.bvh, output);
  const double save_seconds = seconds_since(save_start);

  const BvhStats& s = scene.bvh->stats();
  std::error_code ec;
  const auto file_bytes = fs::file_size(output, ec);
  const double per_triangle = s.triangles ? double(file_bytes) / double(s.triangles) : 0.0;
  if (opt.json) {
    const nlohmann::json j{
        {"mesh", opt.mesh},
        {"output", opt.output},
        {"format_version", kQbvhFormatVersion},
        {"vertices", scene.mesh.vertex_count()},
        {"triangles", scene.mesh.triangle_count()},
        {"tree_triangles", s.triangles},
        {"inner_nodes", s.inner_nodes},
        {"leaves", s.leaves},
        {"max_leaf_depth", s.max_leaf_depth},
        {"sah_cost", s.sah_cost},
        {"node_bytes", s.node_bytes},
        {"triangle_bytes", s.triangle_bytes},
        {"file_bytes", file_bytes},
        {"file_bytes_per_triangle", per_triangle},
        {"threads", limit.threads()},
        {"load_seconds", scene.load_seconds},
        {"build_seconds", scene.build_seconds},
        {"save_seconds", save_seconds},
    };
    fmt::print("{}\n", j.dump(2));
  } else if (!opt.quiet) {
    fmt::print("{}: {} triangles, tree built in {:.3f} s ({} threads): {} inner nodes, {} leaves\n", opt.mesh,
               s.triangles, scene.build_seconds, limit.threads(), s.inner_nodes, s.leaves);
    fmt::print("written to {}: {} bytes ({:.1f} per triangle) in {:.3f} s\n", opt.output, file_bytes, per_triangle,
               save_seconds);
  }
  return 0;
}

}  // namespace

void add_build(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<BuildCliOptions>();
  CLI::App* cmd = app.add_subcommand("build", "build the quad-BVH of a mesh once and save it (.qbvh) for --bvh");
  cmd->add_option("MESH", opt->mesh, "mesh file (.obj .off .ply .stl .om)")->required();
  cmd->add_option("-o,--output", opt->output, "output: .qbvh (a versioned, checksummed binary tree)")->required();
  add_threads_option(*cmd, opt->threads);
  cmd->add_flag("--json", opt->json, "print one JSON object instead of text");
  cmd->add_flag("--quiet", opt->quiet, "no summary");
  cmd->footer("Query commands given --bvh FILE.qbvh (ao, los, visibility, check, render, info) load the tree\n"
              "instead of building it; a file built for another mesh, or damaged, is refused (exit 2).\n");
  cmd->callback([opt, &run] { run = [opt] { return run_build(*opt); }; });
}

}  // namespace quadvis::cli
