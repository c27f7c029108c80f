// quadvis visibility MESH --viewpoints V.csv -o OUT.vtp [--mask M.csv]: which vertices each
// viewpoint sees (SPEC.md §Definitions).
//
// Files written (README-level documentation of the formats):
// - OUT.vtp: the mesh (its points and original polygons) with point data ViewCount (int32: how
//   many viewpoints see the vertex), Normals (the vertex normals the facing test used) and, for
//   at most 64 viewpoints, Visible_<k> (uint8 0/1: viewpoint k sees the vertex; k is the 0-based
//   row of V.csv). More viewpoints: only ViewCount; the per-viewpoint answers go to --mask.
// - OUT_viewpoints.vtp, beside it (always): the viewpoints as points with vertex cells, point data
//   Viewpoint (int32 k, as in Visible_<k>) and SeenVertices (int32: vertices it sees), so ParaView
//   shows the cameras and the coverage together.
// - --mask M.csv: after a `#` comment line, header `vertex,mask`, one row per vertex in order: its
//   index and its bitset as a space-free hexadecimal number, most significant digit first, padded
//   to ceil(viewpoints / 4) digits, where bit k (value 2^k) set means viewpoint k sees the vertex:
//   with 6 viewpoints, "05" = viewpoints 0 and 2. (Python: int(mask, 16) >> k & 1.) Streamed as
//   vertices are done, so any number of viewpoints fits in memory.
//
// Everything that can be refused is refused before the mesh is read and anything is traced.
#include "command.hpp"
#include "common.hpp"
#include "distributed.hpp"

#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/version.hpp>
#include <quadvis/visibility.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace quadvis::cli {
namespace {

namespace fs = std::filesystem;

struct VisibilityCliOptions {
  std::string mesh, viewpoints, output, mask;
  std::optional<float> epsilon;
  bool no_facing = false;
  int threads = 0;
  bool json = false;
  bool quiet = false;
  long long verify = 0;  ///< re-trace this many random (viewpoint, vertex) pairs through CGAL
  std::string bvh;       ///< --bvh: the tree from this .qbvh file instead of built
};

std::vector<float> flatten(const std::vector<Vec3f>& v) {
  std::vector<float> out;
  out.reserve(3 * v.size());
  for (const Vec3f& x : v) out.insert(out.end(), {x.x, x.y, x.z});
  return out;
}

std::vector<io::FieldEntry> field_data(const VisibilityCliOptions& opt, float epsilon, std::size_t viewpoints) {
  return {{"command", std::string("visibility")},
          {"mesh", opt.mesh},
          {"viewpoints", double(viewpoints)},
          {"epsilon", double(epsilon)},
          {"facing", opt.no_facing ? 0.0 : 1.0},
          {"quadvis_version", std::string(kVersion)}};
}

/// The mesh with its arrays, as OUT.vtp holds them (the result's visible arrays are moved out).
io::PolyData mesh_polydata(const VisibilityCliOptions& opt, const Mesh& mesh, std::size_t viewpoints, VisibilityResult& r) {
  io::PolyData data = io::to_polydata(mesh);
  data.point_data.push_back({"ViewCount", 1, r.view_count});
  data.point_data.push_back({"Normals", 3, flatten(r.normals)});
  for (std::size_t k = 0; k < r.visible.size(); ++k)
    data.point_data.push_back({"Visible_" + std::to_string(k), 1, std::move(r.visible[k])});
  data.field_data = field_data(opt, r.epsilon, viewpoints);
  return data;
}

void write_viewpoints_vtp(const fs::path& out, const VisibilityCliOptions& opt, const std::vector<Vec3f>& viewpoints,
                          const VisibilityResult& r) {
  io::PolyData data;
  data.points = viewpoints;
  std::vector<std::int32_t> index(viewpoints.size());
  for (std::size_t k = 0; k < viewpoints.size(); ++k) {
    data.verts.add({std::uint32_t(k)});
    index[k] = std::int32_t(k);
  }
  data.point_data = {{"Viewpoint", 1, std::move(index)}, {"SeenVertices", 1, r.seen_vertices}};
  data.field_data = field_data(opt, r.epsilon, viewpoints.size());
  io::write_vtp(out, data);
}

/// The bits of one vertex as the mask file's hexadecimal digits (format at the top of the file).
void append_hex(std::string& out, std::span<const std::uint64_t> words, std::size_t digits) {
  static constexpr char kHex[] = "0123456789abcdef";
  for (std::size_t d = digits; d-- > 0;) out += kHex[(words[d / 16] >> (4 * (d % 16))) & 0xF];
}

/// visibility() of every vertex, shared out between the ranks of a distributed run
/// (distributed.hpp): rank 0 (`everyone`: every rank) gets the whole result, the same as one
/// process computes; the others an empty one.
VisibilityResult traced_visibility(const Tracer& tracer, const Mesh& mesh, std::span<const Vec3f> viewpoints,
                                   const VisibilityOptions& vis, bool everyone, std::vector<dist::Share>& shares) {
  if (!dist::distributed()) return visibility(tracer, mesh, viewpoints, vis);
  const std::size_t n = mesh.vertex_count(), views = viewpoints.size();
  VisibilityResult all;
  all.view_count.assign(n, 0);
  all.seen_vertices.assign(views, 0);
  if (views <= kMaxVisibleArrays) all.visible.assign(views, std::vector<std::uint8_t>(n, 0));
  std::uint64_t totals[4] = {0, 0, 0, 0};  // pairs, traced, rays, seen
  shares = dist::for_each_chunk(n, [&](std::size_t first, std::size_t count) {
    VisibilityOptions share = vis;
    share.progress = {};  // rank 0's bar shows the vertices handed out, over all ranks
    share.first_vertex = first;
    share.vertex_count = count;
    const VisibilityResult part = visibility(tracer, mesh, viewpoints, share);
    std::copy(part.view_count.begin(), part.view_count.end(), all.view_count.begin() + std::ptrdiff_t(first));
    for (std::size_t k = 0; k < all.visible.size(); ++k)
      std::copy(part.visible[k].begin(), part.visible[k].end(), all.visible[k].begin() + std::ptrdiff_t(first));
    for (std::size_t k = 0; k < views; ++k) all.seen_vertices[k] += part.seen_vertices[k];
    totals[0] += part.pairs;
    totals[1] += part.traced;
    totals[2] += part.rays;
    totals[3] += part.seen;
    if (vis.progress) vis.progress(first + count, n);
  });
  dist::sum(all.view_count, everyone);  // zero where another rank computed
  for (std::vector<std::uint8_t>& v : all.visible) dist::merge(v, everyone);
  dist::sum(all.seen_vertices, everyone);
  dist::sum(totals, everyone);
  if (!dist::root() && !everyone) return {};
  all.normals = vertex_normals(mesh, vis.normals);
  all.epsilon = resolve_epsilon(vis.epsilon, mesh);
  all.pairs = totals[0];
  all.traced = totals[1];
  all.rays = totals[2];
  all.seen = totals[3];
  return all;
}

int run_visibility(const VisibilityCliOptions& opt) {
  check_verify_count(opt.verify);
  const bool pieces = extension_of(opt.output) == ".pvtp";  // one piece per rank, and the index
  if (extension_of(opt.output) != ".vtp" && !pieces)
    throw InputError(opt.output + ": visibility writes the mesh with its arrays as VTK; give -o a .vtp (or .pvtp) name");
  const fs::path viewpoints_out = io::sibling_path(fs::path(opt.output).replace_extension(".vtp"), "viewpoints");
  std::vector<fs::path> outputs{opt.output, viewpoints_out};
  if (pieces)
    for (int r = 0; r < dist::size(); ++r) outputs.push_back(io::piece_path(opt.output, std::size_t(r)));
  if (!opt.mask.empty()) {
    if (extension_of(opt.mask) != ".csv") throw InputError(opt.mask + ": --mask writes CSV; give it a .csv name");
    if (dist::distributed())
      throw InputError("--mask is written vertex by vertex by one process, in bounded memory: run it without mpirun");
    outputs.push_back(opt.mask);
  }
  std::vector<fs::path> inputs{opt.mesh, opt.viewpoints};
  if (!opt.bvh.empty()) inputs.push_back(opt.bvh);
  io::check_output_paths(outputs, inputs);
  if (opt.epsilon) check_epsilon(*opt.epsilon);

  const io::CsvTable table = io::read_csv(opt.viewpoints, 3);
  std::vector<Vec3f> viewpoints(table.rows());
  for (std::size_t r = 0; r < table.rows(); ++r) {
    viewpoints[r] = {float(table.at(r, 0)), float(table.at(r, 1)), float(table.at(r, 2))};
    check_point_coordinates(opt.viewpoints, table.lines[r], viewpoints[r]);
  }

  const ThreadLimit limit(opt.threads);  // before the tree is built: its build is parallel too
  const Scene scene = load_scene(opt.mesh, opt.bvh);
  Aabb box = bounds(scene.mesh);
  for (const Vec3f& v : viewpoints) box.extend(v);
  if (!is_finite(box.extent()))
    throw InputError(opt.viewpoints + ": viewpoints too far from the mesh for 32-bit floats (differences overflow)");

  VisibilityOptions vis;
  vis.epsilon = opt.epsilon;
  vis.facing = !opt.no_facing;
  Progress progress("visibility", opt.quiet || !dist::root());
  if (progress.enabled()) vis.progress = [&progress](std::uint64_t d, std::uint64_t t) { progress.update(d, t); };
  const auto start = std::chrono::steady_clock::now();
  VisibilityResult result;
  std::vector<dist::Share> shares;
  io::OutputGroup written_together;  // the mask, OUT.vtp and OUT_viewpoints.vtp replace the old ones together or not at all
  if (opt.mask.empty()) {
    result = traced_visibility(*scene.bvh, scene.mesh, viewpoints, vis, pieces, shares);
  } else {
    io::write_csv(opt.mask, [&](io::CsvWriter& w) {
      w.comment(fmt::format("bit k of mask (hexadecimal, most significant digit first) set: viewpoint k "
                            "(0-based row of {}) sees the vertex", opt.viewpoints));
      const std::vector<std::string> header{"vertex", "mask"};
      w.header(header);
      const std::size_t digits = (viewpoints.size() + 3) / 4;
      std::string hex;
      result = visibility(*scene.bvh, scene.mesh, viewpoints, vis, [&](const VisibilityBlock& b) {
        for (std::size_t i = 0; i < b.count; ++i) {
          hex.clear();
          append_hex(hex, b.bits.subspan(i * b.words_per_vertex, b.words_per_vertex), digits);
          w.integer(std::int64_t(b.first + i)).text(hex).end_row();
        }
      });
    });
  }
  const double seconds = seconds_since(start);
  progress.finish();
  if (!dist::root() && !pieces) return 0;  // rank 0 writes what all ranks computed
  std::optional<VerifyReport> verified;
  if (opt.verify > 0 && dist::root()) {
    // Pairs (viewpoint, vertex) at random, traced as visibility traces them: both halves,
    // skipping the vertex's own triangles. The facing test involves no ray.
    const std::size_t nv = scene.mesh.vertex_count();
    verified = run_verify(
        scene.mesh, *scene.bvh,
        sample_segment_rays(viewpoints.size() * nv, opt.verify, result.epsilon,
                            [&](std::size_t i) { return Segment{viewpoints[i / nv], scene.mesh.positions[i % nv]}; },
                            [&](std::size_t i) { return std::uint32_t(i % nv); }));
    require_no_genuine(*verified);
  }

  io::PolyData mesh_data = mesh_polydata(opt, scene.mesh, viewpoints.size(), result);
  if (pieces) {
    dist::write_pieces(opt.output, mesh_data, [&] { write_viewpoints_vtp(viewpoints_out, opt, viewpoints, result); });
  } else {
    io::write_vtp(opt.output, mesh_data);
    write_viewpoints_vtp(viewpoints_out, opt, viewpoints, result);
  }
  written_together.commit();
  if (!dist::root()) return 0;

  const double fraction = result.pairs ? double(result.seen) / double(result.pairs) : 0.0;
  const double mrays = seconds > 0 ? double(result.rays) / seconds * 1e-6 : 0.0;
  if (opt.json) {
    nlohmann::json j{{"mesh", opt.mesh},
                     {"output", opt.output},
                     {"viewpoints_output", viewpoints_out.string()},
                     {"vertices", scene.mesh.vertex_count()},
                     {"viewpoints", viewpoints.size()},
                     {"pairs", result.pairs},
                     {"segments_traced", result.traced},
                     {"rays", result.rays},
                     {"visible", result.seen},
                     {"visible_fraction", fraction},
                     {"facing", !opt.no_facing},
                     {"epsilon", result.epsilon},
                     {"threads", limit.threads()},
                     {"ranks", dist::size()},
                     {"load_seconds", scene.load_seconds},
                     {"build_seconds", scene.build_seconds},
                     {"seconds", seconds},
                     {"mrays_per_second", mrays}};
    if (!opt.mask.empty()) j["mask"] = opt.mask;
    add_bvh_json(j, scene);
    if (dist::distributed()) j["ranks_work"] = dist::shares_json(shares);
    if (verified) j["verify"] = verify_json(*verified);
    fmt::print("{}\n", j.dump(2));
  } else if (!opt.quiet) {
    fmt::print("{}: {} vertices x {} viewpoints, {} pairs seen ({:.2f}%), {} rays traced in {:.3f} s "
               "({:.2f} Mrays/s, {}; {})\n",
               opt.mesh, scene.mesh.vertex_count(), viewpoints.size(), result.seen, 100.0 * fraction, result.rays,
               seconds, mrays, dist::workers_text(limit.threads()), tree_text(scene));
    fmt::print("written to {} and {}\n", opt.output, viewpoints_out.string());
    if (verified) fmt::print("{}\n", verify_text(*verified));
  }
  return 0;
}

}  // namespace

void add_visibility(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<VisibilityCliOptions>();
  CLI::App* cmd = app.add_subcommand("visibility", "which vertices each viewpoint sees, and how many see each vertex");
  cmd->add_option("MESH", opt->mesh, "mesh file (.obj .off .ply .stl .om)")->required();
  cmd->add_option("--viewpoints", opt->viewpoints, "viewpoints, one a row: x,y,z (optional leading id)")->required();
  cmd->add_option("-o,--output", opt->output, "output .vtp (viewpoints also in OUT_viewpoints.vtp)")->required();
  cmd->add_flag("--no-facing", opt->no_facing, "count a vertex seen even when its normal faces away");
  cmd->add_option("--epsilon", opt->epsilon, "ignore hits this close to either end (default: 1e-6 x bounding-box diagonal)");
  cmd->add_option("--mask", opt->mask, "also every vertex's viewpoints as a hexadecimal bitset (.csv)");
  add_threads_option(*cmd, opt->threads);
  add_bvh_option(*cmd, opt->bvh);
  cmd->add_flag("--json", opt->json, "print one JSON object instead of text");
  cmd->add_flag("--quiet", opt->quiet, "no progress bar, no summary");
  cmd->add_option("--verify", opt->verify, "re-trace K random (viewpoint, vertex) pairs through CGAL; exit 1 on a genuine disagreement")
      ->check(whole_number(0));
  cmd->callback([opt, &run] { run = [opt] { return run_visibility(*opt); }; });
}

}  // namespace quadvis::cli
