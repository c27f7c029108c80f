// quadvis check MESH [--rays N] [--seed S] [--json] [--threads N] [--quiet]: the same rays
// through the quad-BVH and through CGAL's AABB_tree (the oracle), answer by answer; every
// disagreement classified grazing or genuine (check.hpp). Exit 1 when any is genuine.
#include "command.hpp"
#include "common.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/check.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <array>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <system_error>

namespace quadvis::cli {
namespace {

struct CheckOptions {
  std::string mesh;
  std::size_t rays = 300000;
  std::uint64_t seed = 1;
  bool json = false;
  bool quiet = false;
  int threads = 0;
  std::string bvh;  ///< --bvh: the tree from this .qbvh file instead of built
};

/// A float for JSON: nlohmann writes non-finite numbers as null; say so where it matters.
nlohmann::json number(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

nlohmann::json vec_json(Vec3f v) { return {v.x, v.y, v.z}; }

nlohmann::json id_json(std::uint32_t id) { return id == kInvalid ? nlohmann::json(nullptr) : nlohmann::json(id); }

nlohmann::json hit_json(const Hit& h) {
  if (!h.hit()) return nullptr;
  return {{"triangle", h.triangle}, {"t", h.t}, {"u", h.u}, {"v", h.v}};
}

nlohmann::json agreement_json(const check::Agreement& a) {
  return {{"rays", a.rays},
          {"occlusion_agree", a.occlusion_agree},
          {"closest_agree", a.closest_agree},
          {"ties", a.ties},
          {"t_agree", a.t_agree},
          {"disagreements", a.disagreements()},
          {"grazing", a.grazing},
          {"genuine", a.genuine},
          {"max_t_rel_error", a.max_t_rel_error},
          {"max_t_rel_error_steep", a.max_t_rel_error_steep},
          {"seconds",
           {{"fast", a.fast_seconds()},
            {"fast_occluded", a.fast_occluded_seconds},
            {"fast_intersect", a.fast_intersect_seconds},
            {"oracle", a.oracle_seconds()},
            {"oracle_occluded", a.oracle_occluded_seconds},
            {"oracle_intersect", a.oracle_intersect_seconds}}}};
}

/// Which family a ray of the concatenated set belongs to.
check::RayFamily family_of(const check::CheckRays& set, std::size_t ray) {
  for (std::size_t f = 0; f + 1 < set.begin.size(); ++f)
    if (ray < set.begin[f + 1]) return check::kRayFamilies[f];
  return check::kRayFamilies.back();
}

nlohmann::json disagreement_json(const check::Disagreement& d, const check::CheckRays& set) {
  const Ray& r = d.query;
  const check::Proximity& p = d.contested;
  return {{"ray", d.ray},
          {"family", check::family_name(family_of(set, d.ray))},
          {"origin", vec_json(r.origin)},
          {"dir", vec_json(r.dir)},
          {"tnear", r.tnear},
          {"tfar", number(r.tfar)},  // null: unbounded
          {"skip_vertex", id_json(r.skip_vertex)},
          {"skip_triangle", id_json(r.skip_triangle)},
          {"kind", check::kind_name(d.kind)},
          {"classification", check::classification_name(d.classification)},
          {"contested_triangle", id_json(p.triangle)},
          {"nearest", check::feature_name(p.nearest)},
          {"distance", number(p.distance)},
          {"edge_distance", number(p.edge_distance)},
          {"magnitude", p.magnitude},
          {"distance_relative", number(d.distance_to_edge_relative)},
          {"distance_ulps", number(p.ulps())},
          {"t_relative_error", d.t_relative_error},
          {"fast", {{"occluded", d.fast_occluded}, {"hit", hit_json(d.fast_hit)}}},
          {"oracle", {{"occluded", d.oracle_occluded}, {"hit", hit_json(d.oracle_hit)}}}};
}

/// The text table's header and rows, one layout (fmt 9 checks a literal at compile time only
/// when it is spelled in the call; these are shared, hence fmt::runtime).
constexpr const char* kTableHead = "  {:<9}{:>8}{:>10}{:>9}{:>7}{:>8}{:>8}{:>8}{:>10}{:>10}{:>9}{:>9}\n";
constexpr const char* kTableRow = "  {:<9}{:>8}{:>10}{:>9}{:>7}{:>8}{:>8}{:>8}{:>10.1e}{:>10.1e}{:>9.3f}{:>9.3f}\n";

void print_row(const std::string& name, const check::Agreement& a) {
  fmt::print(fmt::runtime(kTableRow), name, a.rays, a.occlusion_agree, a.closest_agree, a.ties, a.t_agree, a.grazing,
             a.genuine, a.max_t_rel_error, a.max_t_rel_error_steep, a.fast_seconds(), a.oracle_seconds());
}

int run_check(const CheckOptions& opt) {
  const ThreadLimit limit(opt.threads);
  const Scene scene = load_scene(opt.mesh, opt.bvh, 0, WritesMesh::no);
  const auto oracle_start = std::chrono::steady_clock::now();
  const auto oracle = check::make_cgal_tracer(scene.mesh);
  const double oracle_build_seconds = seconds_since(oracle_start);
  const check::CheckRays set = check::make_check_rays(scene.mesh, {opt.rays, opt.seed});

  Progress progress("check", opt.quiet);
  check::CompareOptions compare;
  std::array<check::Agreement, check::kRayFamilies.size()> family{};
  check::Agreement total;
  const std::uint64_t all = 4 * std::uint64_t(set.rays.size());  // two tracers × two queries
  for (std::size_t f = 0; f < family.size(); ++f) {
    const std::uint64_t before = 4 * std::uint64_t(set.begin[f]);
    compare.progress = [&progress, before, all](std::uint64_t done, std::uint64_t) {
      progress.update(before + done, all);
    };
    family[f] = check::compare_tracers(*scene.bvh, *oracle, scene.mesh, set.family(check::kRayFamilies[f]), compare);
    check::accumulate(total, family[f], set.begin[f], compare.max_worst);
  }
  progress.finish();

  if (opt.json) {
    nlohmann::json families = nlohmann::json::object();
    for (std::size_t f = 0; f < family.size(); ++f)
      families[check::family_name(check::kRayFamilies[f])] = agreement_json(family[f]);
    nlohmann::json worst = nlohmann::json::array();
    for (const check::Disagreement& d : total.worst) worst.push_back(disagreement_json(d, set));
    const nlohmann::json j{
        {"file", opt.mesh},
        {"triangles", scene.mesh.triangle_count()},
        {"rays", set.rays.size()},
        {"seed", opt.seed},
        {"threads", limit.threads()},
        {"fast",
         {{"tracer", scene.bvh->name()},
          {"isa", isa_name(scene.bvh->isa())},
          {"build_seconds", scene.build_seconds},
          {"bvh_file", scene.bvh_file.empty() ? nlohmann::json(nullptr) : nlohmann::json(scene.bvh_file)},
          {"bvh_load_seconds", scene.bvh_load_seconds}}},
        {"oracle", {{"tracer", oracle->name()}, {"build_seconds", oracle_build_seconds}}},
        {"tolerances",
         {{"t_relative", compare.t_relative_tolerance},
          {"tie_relative", compare.tie_relative_tolerance},
          {"grazing_ulps", compare.grazing_ulps},
          {"unit_roundoff", check::kFloatUnitRoundoff}}},
        {"families", families},
        {"total", agreement_json(total)},
        {"worst", worst}};
    fmt::print("{}\n", j.dump(2));
  } else if (!opt.quiet) {
    fmt::print("{}: {} triangles, {} rays (seed {}), {} against {}, {} thread(s)\n", opt.mesh,
               scene.mesh.triangle_count(), set.rays.size(), opt.seed, scene.bvh->name(), oracle->name(),
               limit.threads());
    fmt::print(fmt::runtime(kTableHead), "family", "rays", "occlusion", "closest", "ties", "t", "grazing", "genuine",
               "t err", "(steep)", "fast s", "oracle s");
    for (std::size_t f = 0; f < family.size(); ++f) print_row(check::family_name(check::kRayFamilies[f]), family[f]);
    print_row("total", total);
    fmt::print("  agree: occlusion = occluded() equal; closest = same triangle, or a tie (t within {:g});\n"
               "         t within {:g} of the distance to the triangle\n"
               "  grazing: within {:g} float ulps of the largest coordinate involved, of an edge, a vertex or a\n"
               "         window end of the triangle at stake (or its t, across its plane); genuine: anything else\n"
               "  t err: largest on agreeing triangles; (steep): where the ray is at least {:.1f} degrees off the plane\n",
               compare.tie_relative_tolerance, compare.t_relative_tolerance, compare.grazing_ulps,
               90.0 - std::acos(check::kSteepCosine) * 180.0 / 3.14159265358979323846);
    // Each ray is traced twice per tracer (occluded, then intersect): the rate counts both.
    auto rate = [&](double seconds) { return seconds > 0 ? 2e-6 * double(total.rays) / seconds : 0.0; };
    fmt::print("  time: fast = {} {:.3f} s ({:.2f} M queries/s, {}); oracle = {} {:.3f} s "
               "({:.2f} M queries/s, build {:.3f} s)\n",
               scene.bvh->name(), total.fast_seconds(), rate(total.fast_seconds()), tree_text(scene),
               oracle->name(), total.oracle_seconds(), rate(total.oracle_seconds()), oracle_build_seconds);
  }
  if (total.genuine > 0) {
    fmt::print(stderr, "quadvis: error: {} genuine disagreement{} between {} and {} (the worst are listed by --json)\n",
               total.genuine, total.genuine == 1 ? "" : "s", scene.bvh->name(), oracle->name());
    return 1;
  }
  return 0;
}

}  // namespace

void add_check(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<CheckOptions>();
  CLI::App* cmd = app.add_subcommand(
      "check", "trace the same rays through the quad-BVH and CGAL's AABB_tree and classify every disagreement");
  cmd->add_option("MESH", opt->mesh, "mesh file (.obj .off .ply .stl .om)")->required();
  // A validator of our own: CLI11's PositiveNumber reports the range up to DBL_MAX in full.
  const CLI::Validator at_least_one(
      [](std::string& text) -> std::string {
        std::uint64_t value = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
        if (ec != std::errc() || end != text.data() + text.size() || value == 0)
          return "expected a whole number of at least 1, got '" + text + "'";
        return {};
      },
      "");
  // Every ray and both tracers' answers are held at once (about 100 bytes a ray), and CGAL
  // traces about half a million rays a second: the --verify bound applies here too.
  const CLI::Validator at_most_max(
      [](std::string& text) -> std::string {
        std::uint64_t value = 0;
        std::from_chars(text.data(), text.data() + text.size(), value);
        if (value <= std::uint64_t(kMaxVerify)) return {};
        return fmt::format("must be at most {} (all rays are held in memory), got {}", kMaxVerify, text);
      },
      "");
  cmd->add_option("--rays", opt->rays, "rays in all, split over AO rays, random segments and aimed rays")
      ->check(at_least_one)
      ->check(at_most_max)
      ->capture_default_str();
  cmd->add_option("--seed", opt->seed, "seed of the random rays")->capture_default_str();
  cmd->add_flag("--json", opt->json, "print one JSON object (counts per family, the worst cases) instead of text");
  add_threads_option(*cmd, opt->threads);
  add_bvh_option(*cmd, opt->bvh);
  cmd->add_flag("--quiet", opt->quiet, "no progress bar and no text summary (the exit status still tells)");
  cmd->footer("Exit status: 0 when every disagreement is grazing, 1 when any is genuine, 2 on bad input.\n");
  cmd->callback([opt, &run] { run = [opt] { return run_check(*opt); }; });
}

}  // namespace quadvis::cli
