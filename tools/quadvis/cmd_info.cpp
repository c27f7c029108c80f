// quadvis info MESH [--bvh FILE.qbvh] [--json]: counts, import diagnostics, bounds, area, and both
// trees' shape (the quad-BVH loaded from FILE.qbvh, when given, instead of built).
// quadvis info FILE.qbvh [--json]: what a saved BVH holds, once verified (bvh_file.hpp).
#include "command.hpp"
#include "common.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/bvh_file.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/memory.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <memory>
#include <string>

namespace quadvis::cli {
namespace {

struct InfoOptions {
  std::string mesh;
  std::string bvh;  ///< --bvh: the quad-BVH from this .qbvh file
  bool json = false;
  int threads = 0;
};

/// `with_mesh`: bytes per triangle of the tree and the Mesh together (< 0: no mesh, left out).
nlohmann::json stats_json(const BvhStats& s, double with_mesh = -1) {
  nlohmann::json j{{"build_ms", s.build_ms},
          {"load_ms", s.load_ms},
          {"triangles", s.triangles},
          {"inner_nodes", s.inner_nodes},
          {"leaves", s.leaves},
          {"max_leaf_depth", s.max_leaf_depth},
          {"mean_leaf_depth", s.mean_leaf_depth},
          {"mean_leaf_size", s.mean_leaf_size},
          {"sah_cost", s.sah_cost},
          {"node_bytes", s.node_bytes},
          {"wide8_node_bytes", s.wide8_node_bytes},
          {"holds_nodes", s.holds_nodes},
          {"triangle_bytes", s.triangle_bytes},
          {"bytes_per_triangle", s.bytes_per_triangle()}};
  if (with_mesh >= 0) j["bytes_per_triangle_with_mesh"] = with_mesh;
  return j;
}

/// `info FILE.qbvh`: the file's header and its tree's shape, without the mesh.
int run_info_qbvh(const InfoOptions& opt) {
  const QbvhFileInfo f = read_qbvh_info(opt.mesh);
  const BvhStats& s = f.stats;
  const std::string fingerprint = fmt::format("{:016x}", f.mesh_fingerprint);
  if (opt.json) {
    const nlohmann::json j{{"file", opt.mesh},
                           {"format_version", f.version},
                           {"file_bytes", f.file_bytes},
                           {"mapped", f.mapped},
                           {"options", {{"max_leaf_size", f.options.max_leaf_size}, {"bins", f.options.bins}}},
                           {"mesh", {{"triangles", f.mesh_triangles}, {"vertices", f.mesh_vertices}, {"fingerprint", fingerprint}}},
                           {"nodes", f.nodes},
                           {"blocks", f.blocks},
                           {"qbvh", stats_json(s)}};
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  fmt::print("{}: quad-BVH, .qbvh format version {}, {} bytes, verified in {:.1f} ms{}\n", opt.mesh, f.version,
             f.file_bytes, s.load_ms, f.mapped ? " (memory-mapped)" : "");
  fmt::print("  built for a mesh of  {} triangles, {} vertices (fingerprint {})\n", f.mesh_triangles, f.mesh_vertices,
             fingerprint);
  fmt::print("  builder options      max leaf size {}, {} SAH bins\n", f.options.max_leaf_size, f.options.bins);
  fmt::print("  triangles in tree    {}  (zero-area ones are left out)\n", s.triangles);
  fmt::print("  inner nodes          {}\n", s.inner_nodes);
  fmt::print("  leaves               {}\n", s.leaves);
  fmt::print("  max leaf depth       {}\n", s.max_leaf_depth);
  fmt::print("  mean leaf depth      {:.2f}\n", s.mean_leaf_depth);
  fmt::print("  triangles per leaf   {:.2f}\n", s.mean_leaf_size);
  fmt::print("  SAH cost             {:.2f}\n", s.sah_cost);
  fmt::print("  node bytes           {}\n", s.node_bytes);
  fmt::print("  triangle bytes       {}\n", s.triangle_bytes);
  fmt::print("  bytes per triangle   {:.1f}  (nodes and triangle blocks; the file adds a {}-byte header)\n",
             s.bytes_per_triangle(), f.file_bytes - s.node_bytes - s.triangle_bytes);
  return 0;
}

int run_info(const InfoOptions& opt) {
  const ThreadLimit limit(opt.threads);
  if (extension_of(opt.mesh) == ".qbvh") {
    if (!opt.bvh.empty()) throw InputError("--bvh is for a mesh; " + opt.mesh + " is a saved BVH itself");
    return run_info_qbvh(opt);
  }
  // Refused when the trees would not fit in memory (info builds both, and shows meshes of any scale).
  JobTrees trees;
  trees.qbvh_built = opt.bvh.empty() ? 1 : 0;
  trees.qbvh_mapped = !opt.bvh.empty();
  trees.qbvh_wide8 = default_isa() == Isa::avx2 ? 1 : 0;
  trees.bvh2 = 1;
  trees.writes_mesh = false;
  trees.diagnoses_mesh = true;
  precheck_bvh_file(opt.bvh);
  const Mesh mesh = read_mesh_within_memory(opt.mesh, trees);
  // What a run holds to trace the mesh: the tree's nodes and triangle blocks and the Mesh's arrays
  // (positions, triangles, triangle → polygon, polygon offsets and indices, normals), per triangle
  // of the mesh (zero-area ones included: the Mesh keeps them).
  const std::uint64_t mesh_b = mesh_bytes(mesh);
  const auto with_mesh = [&](const BvhStats& s) {
    return double(s.tracer_bytes() + mesh_b) / double(std::max<std::size_t>(1, mesh.triangle_count()));
  };
  const MeshDiagnostics& d = mesh.diagnostics;
  const Aabb box = bounds(mesh);
  const auto qbvh = opt.bvh.empty() ? Qbvh::build(mesh) : load_qbvh(mesh, opt.bvh);
  const auto bvh2 = Bvh2::build(mesh);
  release_build_memory();

  if (opt.json) {
    nlohmann::json j{
        {"file", opt.mesh},
        {"vertices", mesh.vertex_count()},
        {"faces", mesh.polygon_count()},
        {"triangles", mesh.triangle_count()},
        {"has_normals", !mesh.normals.empty()},
        {"bounds", {{"min", {box.lo.x, box.lo.y, box.lo.z}}, {"max", {box.hi.x, box.hi.y, box.hi.z}}}},
        {"diagonal", box.diagonal()},
        {"surface_area", surface_area(mesh)},
        {"diagnostics",
         {{"halfedge_rejected_faces", d.halfedge_rejected_faces},
          {"non_manifold_edges", d.non_manifold_edges},
          {"non_manifold_vertices", d.non_manifold_vertices},
          {"duplicate_faces", d.duplicate_faces},
          {"repeated_index_faces", d.repeated_index_faces},
          {"degenerate_triangles", d.degenerate_triangles},
          {"unreferenced_vertices", d.unreferenced_vertices},
          {"boundary_edges", d.boundary_edges},
          {"closed", d.closed()},
          {"components", d.components}}},
        {"mesh_bytes", mesh_b},
        {"bvh", {{"qbvh", stats_json(qbvh->stats(), with_mesh(qbvh->stats()))},
                 {"bvh2", stats_json(bvh2->stats(), with_mesh(bvh2->stats()))}}},
        {"bvh_file", opt.bvh.empty() ? nlohmann::json(nullptr) : nlohmann::json(opt.bvh)},
        {"kernels", isa_name(qbvh->isa())}};
    fmt::print("{}\n", j.dump(2));
    return 0;
  }

  fmt::print("{}\n", opt.mesh);
  fmt::print("  vertices            {}\n", mesh.vertex_count());
  fmt::print("  faces               {} ({} triangles for tracing)\n", mesh.polygon_count(), mesh.triangle_count());
  fmt::print("  normals             {}\n", mesh.normals.empty() ? "none in file (computed when needed)" : "from file");
  fmt::print("  bounds              [{:g}, {:g}, {:g}] .. [{:g}, {:g}, {:g}]  (diagonal {:g})\n", box.lo.x, box.lo.y,
             box.lo.z, box.hi.x, box.hi.y, box.hi.z, box.diagonal());
  fmt::print("  surface area        {:g}\n", surface_area(mesh));
  fmt::print("  closed              {}  ({} boundary edges, {} non-manifold edges)\n", d.closed() ? "yes" : "no",
             d.boundary_edges, d.non_manifold_edges);
  fmt::print("  components          {}\n", d.components);
  fmt::print("  non-manifold verts  {}\n", d.non_manifold_vertices);
  fmt::print("  kept, not halfedge  {}  (faces OpenMesh's halfedge mesh could not hold; traced and written anyway)\n",
             d.halfedge_rejected_faces);
  fmt::print("  duplicate faces     {}\n", d.duplicate_faces);
  fmt::print("  repeated-index      {}\n", d.repeated_index_faces);
  fmt::print("  zero-area triangles {}  (never hit)\n", d.degenerate_triangles);
  fmt::print("  unreferenced verts  {}\n", d.unreferenced_vertices);
  const BvhStats& q = qbvh->stats();
  const BvhStats& b = bvh2->stats();
  fmt::print("\n  {:<22}{:>14}{:>14}\n", "tree", fmt::format("qbvh ({})", isa_name(qbvh->isa())), "bvh2");
  auto row = [](const char* name, const std::string& a, const std::string& c) {
    fmt::print("  {:<22}{:>14}{:>14}\n", name, a, c);
  };
  if (opt.bvh.empty()) {
    row("build ms", fmt::format("{:.1f}", q.build_ms), fmt::format("{:.1f}", b.build_ms));
  } else {
    row("build ms", "(loaded)", fmt::format("{:.1f}", b.build_ms));
    row("load ms", fmt::format("{:.1f}", q.load_ms), "");
  }
  row("inner nodes", fmt::format("{}", q.inner_nodes), fmt::format("{}", b.inner_nodes));
  row("leaves", fmt::format("{}", q.leaves), fmt::format("{}", b.leaves));
  row("max leaf depth", fmt::format("{}", q.max_leaf_depth), fmt::format("{}", b.max_leaf_depth));
  row("mean leaf depth", fmt::format("{:.2f}", q.mean_leaf_depth), fmt::format("{:.2f}", b.mean_leaf_depth));
  row("triangles per leaf", fmt::format("{:.2f}", q.mean_leaf_size), fmt::format("{:.2f}", b.mean_leaf_size));
  row("SAH cost", fmt::format("{:.2f}", q.sah_cost), fmt::format("{:.2f}", b.sah_cost));
  row("node bytes", fmt::format("{}", q.node_bytes), fmt::format("{}", b.node_bytes));
  if (q.wide8_node_bytes) row("8-wide node bytes", fmt::format("{}", q.wide8_node_bytes), "-");
  row("triangle bytes", fmt::format("{}", q.triangle_bytes), fmt::format("{}", b.triangle_bytes));
  row("bytes per triangle", fmt::format("{:.1f}", q.bytes_per_triangle()), fmt::format("{:.1f}", b.bytes_per_triangle()));
  row("mesh bytes", fmt::format("{}", mesh_b), fmt::format("{}", mesh_b));
  row("B/tri with mesh", fmt::format("{:.1f}", with_mesh(q)), fmt::format("{:.1f}", with_mesh(b)));
  fmt::print("  (bytes per triangle: nodes and triangle blocks, per triangle in the tree; with mesh: those and the\n"
             "   mesh's positions, triangles, triangle-to-polygon map, polygons and normals, per mesh triangle)\n");
  if (q.wide8_node_bytes)
    fmt::print("  (8-wide node bytes: the avx2 kernels' nodes, made from the 4-wide ones; a built tree then lets those go,\n"
               "   a loaded one keeps them in its file's mapping; bytes per triangle counts the nodes held)\n");
  if (!opt.bvh.empty()) fmt::print("  (qbvh loaded from {})\n", opt.bvh);
  return 0;
}

}  // namespace

void add_info(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<InfoOptions>();
  CLI::App* cmd = app.add_subcommand("info", "counts, bounds, import diagnostics and BVH statistics of a mesh "
                                              "(or what a saved .qbvh holds)");
  cmd->add_option("MESH", opt->mesh, "mesh file (.obj .off .ply .stl .om), or a .qbvh file from `quadvis build`")
      ->required();
  cmd->add_option("--bvh", opt->bvh, "load the quad-BVH from this .qbvh file (quadvis build) instead of building it");
  cmd->add_flag("--json", opt->json, "print one JSON object instead of text");
  add_threads_option(*cmd, opt->threads);
  cmd->callback([opt, &run] { run = [opt] { return run_info(*opt); }; });
}

}  // namespace quadvis::cli
