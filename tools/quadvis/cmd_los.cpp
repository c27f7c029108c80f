// quadvis los MESH --pairs P.csv -o OUT (.csv | .vtp): one answer per segment.
// quadvis los MESH --from A.csv --to B.csv -o OUT [--matrix M.csv]: every observer against every
// target, streamed; per-observer Sees and per-target SeenBy counts, optionally the 0/1 matrix.
//
// Files written (README-level documentation of the formats):
// - pairs, .csv: `id,visible,hit_distance,hit_x,hit_y,hit_z,triangle,face`, one row per input row
//   in input order; `id` is the input's id column (or the 0-based row index). For a visible row the
//   six hit fields are empty (not 0 or -1: no number could be mistaken for an answer). `triangle`
//   is the tracing triangle, `face` the polygon of the mesh file it belongs to (the same for a
//   triangle mesh; polygons are fan-triangulated for tracing).
// - pairs, .vtp: OUT.vtp has one line cell per segment (cell k = input row k; points 2k, 2k+1 are
//   its ends) with cell data Visible (uint8), HitDistance (float, NaN when visible), HitTriangle
//   and HitFace (int32, -1 when visible). The hit points go to a second file beside it,
//   OUT_hits.vtp (always written, empty when nothing is blocked): one vertex cell per blocked
//   segment, point data Segment (its row index), HitDistance, HitTriangle, HitFace. A second file
//   keeps cell k of OUT.vtp = segment k (VTK numbers vertex cells before line cells).
// - all pairs, .csv: `role,id,x,y,z,sees,seen_by`, the observers (role `observer`, seen_by empty)
//   then the targets (role `target`, sees empty).
// - all pairs, .vtp: the observers then the targets as points with vertex cells; point data Role
//   (uint8: 0 observer, 1 target), Sees and SeenBy (int32, -1 where they do not apply).
// - --matrix M.csv: header `observer,target_<id>,…`, then one row per observer: its id, then 1
//   where it sees the target, 0 where not (columns in B.csv's order). Written row by row as the
//   rows are computed, through a temporary file renamed at the end.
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

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace quadvis::cli {
namespace {

namespace fs = std::filesystem;

struct LosCliOptions {
  std::string mesh, pairs, from, to, output, matrix;
  std::optional<float> epsilon;
  int threads = 0;
  bool json = false;
  bool quiet = false;
  long long verify = 0;  ///< re-trace the rays of this many random segments through CGAL
  std::string bvh;       ///< --bvh: the tree from this .qbvh file instead of built
};

/// A point table read from CSV: positions with their ids and lines.
struct Points {
  io::CsvTable table;
  std::vector<Vec3f> positions;
};

Points read_points(const std::string& path) {
  Points p{io::read_csv(path, 3), {}};
  p.positions.reserve(p.table.rows());
  for (std::size_t r = 0; r < p.table.rows(); ++r) {
    p.positions.push_back({float(p.table.at(r, 0)), float(p.table.at(r, 1)), float(p.table.at(r, 2))});
    check_point_coordinates(path, p.table.lines[r], p.positions.back());
  }
  return p;
}

std::int32_t as_int32(std::uint32_t id) { return id == kInvalid ? -1 : std::int32_t(id); }

std::vector<io::FieldEntry> field_data(const LosCliOptions& opt, float epsilon) {
  return {{"command", std::string("los")},
          {"mesh", opt.mesh},
          {"epsilon", double(epsilon)},
          {"quadvis_version", std::string(kVersion)}};
}

// ------------------------------------------------------------------------------ pairs

void write_pairs_csv(const fs::path& out, const io::CsvTable& table, const Mesh& mesh, const LosResult& r) {
  io::write_csv(out, [&](io::CsvWriter& w) {
    const std::vector<std::string> header{"id", "visible", "hit_distance", "hit_x", "hit_y", "hit_z", "triangle", "face"};
    w.header(header);
    for (std::size_t i = 0; i < r.answers.size(); ++i) {
      const LosAnswer& a = r.answers[i];
      w.integer(table.ids[i]).integer(a.visible ? 1 : 0);
      if (a.visible) {
        w.empty().empty().empty().empty().empty().empty();
      } else {
        w.number(a.distance).number(a.point.x).number(a.point.y).number(a.point.z);
        w.integer(a.triangle).integer(mesh.triangle_polygon[a.triangle]);
      }
      w.end_row();
    }
  });
}

void write_pairs_vtp(const fs::path& out, const LosCliOptions& opt, const std::vector<Segment>& segments,
                     const Mesh& mesh, const LosResult& r) {
  io::PolyData lines, hits;
  std::vector<std::uint8_t> visible;
  std::vector<float> distance, hit_distance;
  std::vector<std::int32_t> triangle, face, hit_segment, hit_triangle, hit_face;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const LosAnswer& a = r.answers[i];
    const auto p = std::uint32_t(lines.points.size());
    lines.points.push_back(segments[i].from);
    lines.points.push_back(segments[i].to);
    lines.lines.add({p, p + 1});
    visible.push_back(a.visible ? 1 : 0);
    distance.push_back(a.distance);  // NaN when visible: ParaView draws it in its NaN colour
    triangle.push_back(as_int32(a.triangle));
    face.push_back(a.visible ? -1 : std::int32_t(mesh.triangle_polygon[a.triangle]));
    if (a.visible) continue;
    hits.verts.add({std::uint32_t(hits.points.size())});
    hits.points.push_back(a.point);
    hit_segment.push_back(std::int32_t(i));
    hit_distance.push_back(a.distance);
    hit_triangle.push_back(triangle.back());
    hit_face.push_back(face.back());
  }
  lines.cell_data = {{"Visible", 1, std::move(visible)},
                     {"HitDistance", 1, std::move(distance)},
                     {"HitTriangle", 1, std::move(triangle)},
                     {"HitFace", 1, std::move(face)}};
  lines.field_data = field_data(opt, r.epsilon);
  hits.point_data = {{"Segment", 1, std::move(hit_segment)},
                     {"HitDistance", 1, std::move(hit_distance)},
                     {"HitTriangle", 1, std::move(hit_triangle)},
                     {"HitFace", 1, std::move(hit_face)}};
  hits.field_data = lines.field_data;
  io::write_vtp(out, lines);
  io::write_vtp(io::sibling_path(out, "hits"), hits);
}

// ------------------------------------------------------------------------------ all pairs

void write_counts_csv(const fs::path& out, const Points& observers, const Points& targets, const AllPairsResult& r) {
  io::write_csv(out, [&](io::CsvWriter& w) {
    const std::vector<std::string> header{"role", "id", "x", "y", "z", "sees", "seen_by"};
    w.header(header);
    for (std::size_t i = 0; i < observers.positions.size(); ++i) {
      const Vec3f& p = observers.positions[i];
      w.text("observer").integer(observers.table.ids[i]).number(p.x).number(p.y).number(p.z);
      w.integer(r.sees[i]).empty().end_row();
    }
    for (std::size_t i = 0; i < targets.positions.size(); ++i) {
      const Vec3f& p = targets.positions[i];
      w.text("target").integer(targets.table.ids[i]).number(p.x).number(p.y).number(p.z);
      w.empty().integer(r.seen_by[i]).end_row();
    }
  });
}

void write_counts_vtp(const fs::path& out, const LosCliOptions& opt, const Points& observers, const Points& targets,
                      const AllPairsResult& r) {
  io::PolyData data;
  std::vector<std::uint8_t> role;
  std::vector<std::int32_t> sees, seen_by;
  for (std::size_t i = 0; i < observers.positions.size(); ++i) {
    data.verts.add({std::uint32_t(data.points.size())});
    data.points.push_back(observers.positions[i]);
    role.push_back(0);
    sees.push_back(r.sees[i]);
    seen_by.push_back(-1);
  }
  for (std::size_t i = 0; i < targets.positions.size(); ++i) {
    data.verts.add({std::uint32_t(data.points.size())});
    data.points.push_back(targets.positions[i]);
    role.push_back(1);
    sees.push_back(-1);
    seen_by.push_back(r.seen_by[i]);
  }
  data.point_data = {{"Role", 1, std::move(role)}, {"Sees", 1, std::move(sees)}, {"SeenBy", 1, std::move(seen_by)}};
  data.field_data = field_data(opt, r.epsilon);
  data.field_data.push_back({"observers", double(observers.positions.size())});
  data.field_data.push_back({"targets", double(targets.positions.size())});
  io::write_vtp(out, data);
}

/// Every observer–target difference is finite in float when the extent of all the points is.
void check_traceable(const Points& observers, const Points& targets, const LosCliOptions& opt) {
  Aabb box;
  for (const Vec3f& p : observers.positions) box.extend(p);
  for (const Vec3f& p : targets.positions) box.extend(p);
  if (!is_finite(box.extent()))
    throw InputError(opt.from + ", " + opt.to + ": points too far apart for 32-bit floats (their differences overflow)");
}

// ------------------------------------------------------------------------------ run

/// ".csv" or ".vtp", the formats -o writes; anything else is refused.
std::string output_extension(const LosCliOptions& opt) {
  const std::string ext = extension_of(opt.output);
  if (ext != ".csv" && ext != ".vtp")
    throw InputError(opt.output + ": unknown output extension '" + fs::path(opt.output).extension().string() +
                     "' (expected .csv or .vtp)");
  return ext;
}

struct Summary {
  std::uint64_t segments = 0, traced = 0, rays = 0, visible = 0;
  double seconds = 0;
};

void report(const LosCliOptions& opt, const Scene& scene, const ThreadLimit& limit, float epsilon, const Summary& s,
            nlohmann::json extra) {
  const double fraction = s.segments ? double(s.visible) / double(s.segments) : 0.0;
  const double mrays = s.seconds > 0 ? double(s.rays) / s.seconds * 1e-6 : 0.0;
  if (opt.json) {
    nlohmann::json j{{"mesh", opt.mesh},
                     {"output", opt.output},
                     {"segments", s.segments},
                     {"segments_traced", s.traced},
                     {"rays", s.rays},
                     {"visible", s.visible},
                     {"visible_fraction", fraction},
                     {"epsilon", epsilon},
                     {"threads", limit.threads()},
                     {"ranks", dist::size()},
                     {"load_seconds", scene.load_seconds},
                     {"build_seconds", scene.build_seconds},
                     {"seconds", s.seconds},
                     {"mrays_per_second", mrays}};
    j.update(extra);
    add_bvh_json(j, scene);
    fmt::print("{}\n", j.dump(2));
  } else if (!opt.quiet) {
    fmt::print("{}: {} segments, {} visible ({:.2f}%), {} rays traced in {:.3f} s ({:.2f} Mrays/s, {}; {})\n",
               opt.mesh, s.segments, s.visible, 100.0 * fraction, s.rays, s.seconds, mrays, dist::workers_text(limit.threads()),
               tree_text(scene));
    fmt::print("written to {}\n", opt.output);
  }
}

/// line_of_sight of every segment, shared out between the ranks of a distributed run
/// (distributed.hpp): rank 0 gets every answer, bit for bit what one process computes.
LosResult traced_los(const Tracer& tracer, const Mesh& mesh, std::span<const Segment> segments, const LosOptions& los,
                     std::vector<dist::Share>& shares) {
  if (!dist::distributed()) return line_of_sight(tracer, mesh, segments, los);
  LosOptions share = los;
  share.progress = {};  // rank 0's bar shows the segments handed out, over all ranks
  const std::size_t n = segments.size();
  constexpr std::size_t kWords = 6;  // answered (1 visible, 2 blocked), distance, point x y z, triangle
  std::vector<std::uint32_t> bits(n * kWords, 0);
  std::uint64_t totals[3] = {0, 0, 0};  // traced, rays, visible
  shares = dist::for_each_chunk(n, [&](std::size_t first, std::size_t count) {
    const LosResult part = line_of_sight(tracer, mesh, segments.subspan(first, count), share);
    for (std::size_t i = 0; i < count; ++i) {
      const LosAnswer& a = part.answers[i];
      std::uint32_t* out = &bits[(first + i) * kWords];
      out[0] = a.visible ? 1 : 2;
      out[1] = std::bit_cast<std::uint32_t>(a.distance);
      out[2] = std::bit_cast<std::uint32_t>(a.point.x);
      out[3] = std::bit_cast<std::uint32_t>(a.point.y);
      out[4] = std::bit_cast<std::uint32_t>(a.point.z);
      out[5] = a.triangle;
    }
    totals[0] += part.traced;
    totals[1] += part.rays;
    totals[2] += part.visible;
    if (los.progress) los.progress(first + count, n);
  });
  dist::merge(bits);
  dist::sum(totals);
  LosResult result;
  if (!dist::root()) return result;
  result.answers.resize(n);
  for (std::size_t s = 0; s < n; ++s) {
    const std::uint32_t* in = &bits[s * kWords];
    LosAnswer& a = result.answers[s];
    a.visible = in[0] == 1;
    a.distance = std::bit_cast<float>(in[1]);
    a.point = {std::bit_cast<float>(in[2]), std::bit_cast<float>(in[3]), std::bit_cast<float>(in[4])};
    a.triangle = in[5];
  }
  result.traced = totals[0];
  result.rays = totals[1];
  result.visible = totals[2];
  result.epsilon = resolve_epsilon(los.epsilon, mesh);
  return result;
}

/// all_pairs_line_of_sight (without rows) of every observer, shared out between the ranks.
AllPairsResult traced_all_pairs(const Tracer& tracer, const Mesh& mesh, std::span<const Vec3f> observers,
                                std::span<const Vec3f> targets, const LosOptions& los,
                                std::vector<dist::Share>& shares) {
  if (!dist::distributed()) return all_pairs_line_of_sight(tracer, mesh, observers, targets, los);
  LosOptions share = los;
  share.progress = {};
  AllPairsResult all;
  all.sees.assign(observers.size(), 0);
  all.seen_by.assign(targets.size(), 0);
  std::uint64_t totals[4] = {0, 0, 0, 0};  // pairs, traced, rays, visible
  shares = dist::for_each_chunk(observers.size(), [&](std::size_t first, std::size_t count) {
    const AllPairsResult part = all_pairs_line_of_sight(tracer, mesh, observers.subspan(first, count), targets, share);
    std::copy(part.sees.begin(), part.sees.end(), all.sees.begin() + std::ptrdiff_t(first));
    for (std::size_t t = 0; t < targets.size(); ++t) all.seen_by[t] += part.seen_by[t];
    totals[0] += part.pairs;
    totals[1] += part.traced;
    totals[2] += part.rays;
    totals[3] += part.visible;
    if (los.progress) los.progress(first + count, observers.size());
  });
  dist::sum(all.sees);  // zero where another rank computed
  dist::sum(all.seen_by);
  dist::sum(totals);
  if (!dist::root()) return {};
  all.pairs = totals[0];
  all.traced = totals[1];
  all.rays = totals[2];
  all.visible = totals[3];
  all.epsilon = resolve_epsilon(los.epsilon, mesh);
  return all;
}

int run_pairs(const LosCliOptions& opt) {
  const std::string ext = output_extension(opt);
  std::vector<fs::path> outputs{opt.output};
  if (ext == ".vtp") outputs.push_back(io::sibling_path(opt.output, "hits"));
  std::vector<fs::path> inputs{opt.mesh, opt.pairs};
  if (!opt.bvh.empty()) inputs.push_back(opt.bvh);
  io::check_output_paths(outputs, inputs);
  if (opt.epsilon) check_epsilon(*opt.epsilon);

  const io::CsvTable table = io::read_csv(opt.pairs, 6);
  std::vector<Segment> segments(table.rows());
  for (std::size_t r = 0; r < table.rows(); ++r) {
    const auto f = [&](std::size_t c) { return float(table.at(r, c)); };
    segments[r] = {{f(0), f(1), f(2)}, {f(3), f(4), f(5)}};
    if (!segment_is_traceable(segments[r]))
      throw InputError(fmt::format("{}:{}: segment too long for 32-bit floats (its length overflows)", opt.pairs,
                                   table.lines[r]));
    check_point_coordinates(opt.pairs, table.lines[r], segments[r].from);
    check_point_coordinates(opt.pairs, table.lines[r], segments[r].to);
  }

  const ThreadLimit limit(opt.threads);  // before the tree is built: its build is parallel too
  const Scene scene = load_scene(opt.mesh, opt.bvh, 0, WritesMesh::no);
  LosOptions los;
  los.epsilon = opt.epsilon;
  Progress progress("los", opt.quiet || !dist::root());
  if (progress.enabled()) los.progress = [&progress](std::uint64_t d, std::uint64_t t) { progress.update(d, t); };
  const auto start = std::chrono::steady_clock::now();
  std::vector<dist::Share> shares;
  const LosResult result = traced_los(*scene.bvh, scene.mesh, segments, los, shares);
  const Summary summary{segments.size(), result.traced, result.rays, result.visible, seconds_since(start)};
  progress.finish();
  if (!dist::root()) return 0;  // rank 0 writes what all ranks computed
  nlohmann::json extra = nlohmann::json::object();
  if (opt.verify > 0) {
    const auto rays = sample_segment_rays(segments.size(), opt.verify, result.epsilon,
                                          [&](std::size_t i) { return segments[i]; });
    const VerifyReport v = run_verify(scene.mesh, *scene.bvh, rays);
    require_no_genuine(v);
    extra["verify"] = verify_json(v);
    if (!opt.json && !opt.quiet) fmt::print("{}\n", verify_text(v));
  }

  io::OutputGroup written_together;  // OUT.vtp and OUT_hits.vtp replace the old ones together or not at all
  if (ext == ".csv") write_pairs_csv(opt.output, table, scene.mesh, result);
  else write_pairs_vtp(opt.output, opt, segments, scene.mesh, result);
  written_together.commit();
  if (dist::distributed()) extra["ranks_work"] = dist::shares_json(shares);
  report(opt, scene, limit, result.epsilon, summary, extra);
  return 0;
}

int run_all_pairs(const LosCliOptions& opt) {
  const std::string ext = output_extension(opt);
  std::vector<fs::path> outputs{opt.output};
  if (!opt.matrix.empty()) {
    if (extension_of(opt.matrix) != ".csv")
      throw InputError(opt.matrix + ": --matrix writes CSV; give it a .csv name");
    if (dist::distributed())
      throw InputError("--matrix is written row by row by one process, in bounded memory: run it without mpirun");
    outputs.push_back(opt.matrix);
  }
  std::vector<fs::path> inputs{opt.mesh, opt.from, opt.to};
  if (!opt.bvh.empty()) inputs.push_back(opt.bvh);
  io::check_output_paths(outputs, inputs);
  if (opt.epsilon) check_epsilon(*opt.epsilon);

  const Points observers = read_points(opt.from);
  const Points targets = read_points(opt.to);
  check_traceable(observers, targets, opt);

  const ThreadLimit limit(opt.threads);  // before the tree is built: its build is parallel too
  const Scene scene = load_scene(opt.mesh, opt.bvh, 0, WritesMesh::no);
  LosOptions los;
  los.epsilon = opt.epsilon;
  Progress progress("los", opt.quiet || !dist::root());
  if (progress.enabled()) los.progress = [&progress](std::uint64_t d, std::uint64_t t) { progress.update(d, t); };
  const auto start = std::chrono::steady_clock::now();
  AllPairsResult result;
  std::vector<dist::Share> shares;
  io::OutputGroup written_together;  // the matrix and OUT replace the old ones together or not at all
  if (opt.matrix.empty()) {
    result = traced_all_pairs(*scene.bvh, scene.mesh, observers.positions, targets.positions, los, shares);
  } else {
    io::write_csv(opt.matrix, [&](io::CsvWriter& w) {
      std::vector<std::string> header{"observer"};
      for (const std::int64_t id : targets.table.ids) header.push_back("target_" + std::to_string(id));
      w.header(header);
      std::string line;  // one row as text: millions of one-digit fields, built without a call each
      result = all_pairs_line_of_sight(*scene.bvh, scene.mesh, observers.positions, targets.positions, los,
                                       [&](std::size_t o, std::span<const std::uint8_t> row) {
        line.clear();
        for (std::size_t t = 0; t < row.size(); ++t) {
          if (t) line += ',';
          line += row[t] ? '1' : '0';
        }
        w.integer(observers.table.ids[o]).text(line).end_row();
      });
    });
  }
  const Summary summary{result.pairs, result.traced, result.rays, result.visible, seconds_since(start)};
  progress.finish();
  if (!dist::root()) return 0;
  std::optional<VerifyReport> verified;
  if (opt.verify > 0) {
    const std::size_t nt = targets.positions.size();
    verified = run_verify(scene.mesh, *scene.bvh,
                          sample_segment_rays(observers.positions.size() * nt, opt.verify, result.epsilon,
                                              [&](std::size_t i) {
                                                return Segment{observers.positions[i / nt], targets.positions[i % nt]};
                                              }));
    require_no_genuine(*verified);
    if (!opt.json && !opt.quiet) fmt::print("{}\n", verify_text(*verified));
  }

  if (ext == ".csv") write_counts_csv(opt.output, observers, targets, result);
  else write_counts_vtp(opt.output, opt, observers, targets, result);
  written_together.commit();
  nlohmann::json extra{{"observers", observers.positions.size()}, {"targets", targets.positions.size()}};
  if (!opt.matrix.empty()) extra["matrix"] = opt.matrix;
  if (verified) extra["verify"] = verify_json(*verified);
  if (dist::distributed()) extra["ranks_work"] = dist::shares_json(shares);
  report(opt, scene, limit, result.epsilon, summary, extra);
  return 0;
}

int run_los(const LosCliOptions& opt) {
  check_verify_count(opt.verify);
  if (!opt.pairs.empty()) return run_pairs(opt);
  if (!opt.from.empty() && !opt.to.empty()) return run_all_pairs(opt);
  throw InputError("los needs --pairs P.csv, or --from A.csv and --to B.csv");
}

}  // namespace

void add_los(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<LosCliOptions>();
  CLI::App* cmd = app.add_subcommand("los", "line of sight: is each segment blocked by the mesh, where, by which triangle");
  cmd->add_option("MESH", opt->mesh, "mesh file (.obj .off .ply .stl .om)")->required();
  CLI::Option* pairs =
      cmd->add_option("--pairs", opt->pairs, "segments, one a row: x0,y0,z0,x1,y1,z1 (optional leading id column)");
  CLI::Option* from = cmd->add_option("--from", opt->from, "observers, one a row: x,y,z (optional leading id)");
  CLI::Option* to = cmd->add_option("--to", opt->to, "targets, one a row: x,y,z (optional leading id)");
  CLI::Option* matrix = cmd->add_option("--matrix", opt->matrix, "with --from/--to: also the full 0/1 matrix (.csv)");
  pairs->excludes(from)->excludes(to);
  from->needs(to);
  to->needs(from);
  matrix->needs(from);
  cmd->add_option("-o,--output", opt->output, "output: .csv or .vtp (ParaView; with --pairs the hit points go to OUT_hits.vtp beside it)")->required();
  cmd->add_option("--epsilon", opt->epsilon, "ignore hits this close to either end (default: 1e-6 x bounding-box diagonal)");
  add_threads_option(*cmd, opt->threads);
  add_bvh_option(*cmd, opt->bvh);
  cmd->add_flag("--json", opt->json, "print one JSON object instead of text");
  cmd->add_flag("--quiet", opt->quiet, "no progress bar, no summary");
  cmd->add_option("--verify", opt->verify, "re-trace K random segments through CGAL; exit 1 on a genuine disagreement")
      ->check(whole_number(0));
  cmd->callback([opt, &run] { run = [opt] { return run_los(*opt); }; });
}

}  // namespace quadvis::cli
