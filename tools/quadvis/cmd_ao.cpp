// quadvis ao MESH -o OUT: ambient occlusion (and bent normals) per vertex or per face, written
// as .vtp (ParaView), .ply/.obj/.off (DCC tools: AO as grey vertex colour) or .csv.
//
// Everything that can be refused is refused before the mesh is read and the tree built: a typo
// in the output path must not cost the minutes a large bake takes.
#include "command.hpp"
#include "common.hpp"
#include "distributed.hpp"

#include <quadvis/ao.hpp>
#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/version.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <optional>
#include <random>

#include <bit>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace quadvis::cli {
namespace {

namespace fs = std::filesystem;

/// At most 2^20 directions per point, refused above with the reason (README, "Limits"):
/// - memory: each worker holds one point's rays at once, 41 bytes a sample: 43 MB per thread at
///   2^20, but 690 MB at the library's own bound of 2^24, which on a 64-core machine is 44 GB
///   and an out-of-memory kill instead of an answer;
/// - accuracy: the stratified estimate's error falls close to 1/N, so beyond 2^20 it is below
///   1e-6, finer than anything the result can show, while the Hammersley coordinate
///   (i + 1/2)/N, computed in float, loses its half step beyond 2^23;
/// - time: 2^20 rays per vertex is already about 5 minutes per thousand vertices on one core.
constexpr long long kMaxSamples = 1LL << 20;

struct AoCliOptions {
  std::string mesh;
  std::string output;
  long long samples = 256;  ///< signed, so that a negative count gets our message, not a parse error
  double max_distance = std::numeric_limits<double>::infinity();
  std::uint64_t seed = 1;
  int threads = 0;
  bool bent_normals = false;
  bool per_face = false;
  std::string normals;  ///< "", "file", "area" or "angle"
  bool json = false;
  bool quiet = false;
  long long verify = 0;  ///< re-trace this many of the run's rays through CGAL
  std::string bvh;       ///< --bvh: the tree from this .qbvh file instead of built
};

enum class OutputFormat { vtp, pvtp, dcc_mesh, csv };

OutputFormat output_format(const std::string& output) {
  const std::string ext = extension_of(output);
  if (ext == ".vtp") return OutputFormat::vtp;
  if (ext == ".pvtp") return OutputFormat::pvtp;
  if (ext == ".ply" || ext == ".obj" || ext == ".off") return OutputFormat::dcc_mesh;
  if (ext == ".csv") return OutputFormat::csv;
  throw InputError(output + ": unknown output extension '" + fs::path(output).extension().string() +
                   "' (expected .vtp .pvtp .ply .obj .off .csv)");
}

AoOptions ao_options(const AoCliOptions& opt) {
  if (opt.samples < 1) throw InputError("--samples must be at least 1, got " + std::to_string(opt.samples));
  if (opt.samples > kMaxSamples)
    throw InputError("--samples must be at most " + std::to_string(kMaxSamples) + " per point, got " +
                     std::to_string(opt.samples) + " (more adds no accuracy a float can show, and memory per thread)");
  if (!(opt.max_distance > 0)) throw InputError(fmt::format("--max-distance must be positive, got {}", opt.max_distance));
  // A positive double below float's range would become 0 in the float the tracer uses.
  if (float(opt.max_distance) == 0.0f) throw InputError(fmt::format("--max-distance {} is too small", opt.max_distance));
  AoOptions ao;
  ao.samples = static_cast<unsigned>(opt.samples);
  ao.max_distance = static_cast<float>(opt.max_distance);
  ao.seed = opt.seed;
  ao.per_face = opt.per_face;
  ao.bent_normals = opt.bent_normals;
  if (opt.normals == "file") ao.normals = NormalSource::file;
  if (opt.normals == "area") ao.normals = NormalSource::area;
  if (opt.normals == "angle") ao.normals = NormalSource::angle;
  return ao;
}

/// The normals the rays were cast around, as a word for the output's metadata.
std::string normals_used(const AoOptions& ao, const Mesh& mesh) {
  if (ao.per_face) return "face";
  switch (ao.normals) {
    case NormalSource::file: return "file";
    case NormalSource::area: return "area";
    case NormalSource::angle: return "angle";
    case NormalSource::automatic: break;
  }
  return mesh.normals.empty() ? "area" : "file";
}

std::vector<float> flatten(const std::vector<Vec3f>& v) {
  std::vector<float> out;
  out.reserve(3 * v.size());
  for (const Vec3f& x : v) out.insert(out.end(), {x.x, x.y, x.z});
  return out;
}

}  // namespace

io::PolyData ao_polydata(const Mesh& mesh, const AoOptions& ao, double max_distance, const AoResult& result) {
  io::PolyData data = io::to_polydata(mesh);
  // One tuple per polygon with --per-face: the polys are the only cells, so cell k = polygon k.
  std::vector<io::DataArray>& arrays = ao.per_face ? data.cell_data : data.point_data;
  arrays.push_back({"AmbientOcclusion", 1, result.ao});
  arrays.push_back({"Normals", 3, flatten(result.normals)});
  if (ao.bent_normals) arrays.push_back({"BentNormal", 3, flatten(result.bent_normals)});
  data.field_data = {
      {"samples", double(ao.samples)},
      // A string: a 64-bit seed does not fit a double, and a rounded seed would not reproduce the bake.
      {"seed", std::to_string(ao.seed)},
      {"max_distance", max_distance},  // inf: unlimited
      {"normals", normals_used(ao, mesh)},
      {"per_face", ao.per_face ? 1.0 : 0.0},
      {"quadvis_version", std::string(kVersion)},
  };
  return data;
}

namespace {

void write_ao_csv(const fs::path& out, const AoOptions& ao, const AoResult& result) {
  io::write_csv(out, [&](io::CsvWriter& csv) {
    static const std::vector<std::string> kAo{"id", "ao"}, kBent{"id", "ao", "bent_x", "bent_y", "bent_z"};
    csv.header(ao.bent_normals ? kBent : kAo);
    for (std::size_t i = 0; i < result.ao.size(); ++i) {
      csv.integer(static_cast<std::int64_t>(i)).number(result.ao[i]);
      if (ao.bent_normals) {
        const Vec3f& b = result.bent_normals[i];
        csv.number(b.x).number(b.y).number(b.z);
      }
      csv.end_row();
    }
  });
}

/// The AO of every point, shared out between the ranks of a distributed run (distributed.hpp):
/// rank 0 (`everyone`: every rank) gets the whole result, bit for bit what one process computes;
/// the others an empty one.
AoResult traced_ao(const Tracer& tracer, const Mesh& mesh, const AoOptions& ao, bool everyone,
                   std::vector<dist::Share>& shares) {
  if (!dist::distributed()) return ambient_occlusion(tracer, mesh, ao);
  AoOptions share = ao;
  share.progress = {};  // rank 0's bar shows the points handed out, over all ranks
  const AoRayGenerator gen(mesh, share);
  const std::size_t n = gen.points(), words = ao.bent_normals ? 4 : 1;
  std::vector<std::uint32_t> bits(n * words, 0);
  std::uint64_t rays = 0;
  shares = dist::for_each_chunk(n, [&](std::size_t first, std::size_t count) {
    const AoResult part = ambient_occlusion(tracer, gen, first, count);
    for (std::size_t i = 0; i < count; ++i) {
      std::uint32_t* out = &bits[(first + i) * words];
      out[0] = std::bit_cast<std::uint32_t>(part.ao[i]);
      if (ao.bent_normals) {
        const Vec3f& b = part.bent_normals[i];
        out[1] = std::bit_cast<std::uint32_t>(b.x);
        out[2] = std::bit_cast<std::uint32_t>(b.y);
        out[3] = std::bit_cast<std::uint32_t>(b.z);
      }
    }
    rays += part.rays;
    if (ao.progress) ao.progress(first + count, n);
  });
  dist::merge(bits, everyone);
  dist::sum({&rays, 1}, everyone);
  AoResult result;
  if (!dist::root() && !everyone) return result;
  result.normals = gen.normals();
  result.rays = rays;
  result.ao.resize(n);
  if (ao.bent_normals) result.bent_normals.resize(n);
  for (std::size_t p = 0; p < n; ++p) {
    const std::uint32_t* in = &bits[p * words];
    result.ao[p] = std::bit_cast<float>(in[0]);
    if (ao.bent_normals)
      result.bent_normals[p] = {std::bit_cast<float>(in[1]), std::bit_cast<float>(in[2]), std::bit_cast<float>(in[3])};
  }
  return result;
}

int run_ao(const AoCliOptions& opt) {
  const OutputFormat format = output_format(opt.output);
  if (format == OutputFormat::dcc_mesh && opt.per_face)
    throw InputError(opt.output + ": --per-face results are cell data, which " + extension_of(opt.output) +
                     " cannot carry as a colour; write .vtp or .csv");
  if (format == OutputFormat::dcc_mesh && opt.bent_normals)
    throw InputError(opt.output + ": --bent-normals cannot be written to " + extension_of(opt.output) +
                     "; write .vtp or .csv");
  AoOptions ao = ao_options(opt);
  check_verify_count(opt.verify);
  const fs::path output(opt.output);
  std::vector<fs::path> inputs{opt.mesh};
  if (!opt.bvh.empty()) inputs.push_back(opt.bvh);
  std::vector<fs::path> outputs{output};
  if (format == OutputFormat::pvtp)
    for (int r = 0; r < dist::size(); ++r) outputs.push_back(io::piece_path(output, std::size_t(r)));
  io::check_output_paths(outputs, inputs);  // what write_atomically refuses at the end, now

  const ThreadLimit limit(opt.threads);  // before the tree is built: its build is parallel too
  const Scene scene = load_scene(opt.mesh, opt.bvh);
  if (!ao.per_face && ao.normals == NormalSource::file && scene.mesh.normals.empty())
    throw InputError(opt.mesh + ": has no vertex normals for --normals file (use --normals area or angle)");

  Progress progress("ao", opt.quiet || !dist::root());
  if (progress.enabled()) ao.progress = [&progress](std::uint64_t done, std::uint64_t total) { progress.update(done, total); };
  const auto trace_start = std::chrono::steady_clock::now();
  std::vector<dist::Share> shares;
  const AoResult result = traced_ao(*scene.bvh, scene.mesh, ao, format == OutputFormat::pvtp, shares);
  const double trace_seconds = seconds_since(trace_start);
  progress.finish();
  const bool pieces = format == OutputFormat::pvtp;  // every rank writes its piece
  if (!dist::root() && !pieces) return 0;  // rank 0 writes what all ranks computed

  std::optional<VerifyReport> verified;
  if (opt.verify > 0 && dist::root()) {
    // A K-subset of this run's rays, chosen by a hash of the seed: (point, sample) pairs.
    const AoRayGenerator gen(scene.mesh, ao);
    std::vector<std::size_t> casting;
    for (std::size_t p = 0; p < gen.points(); ++p)
      if (gen.casts_rays(p)) casting.push_back(p);
    std::vector<Ray> rays;
    std::mt19937_64 rng(ao.seed ^ 0x5645524946590000ull);
    for (long long k = 0; k < opt.verify && !casting.empty(); ++k) {
      const std::size_t p = casting[rng() % casting.size()];
      rays.push_back(gen.ray(p, unsigned(rng() % ao.samples)));
    }
    verified = run_verify(scene.mesh, *scene.bvh, rays);
    require_no_genuine(*verified);
  }

  const auto write_start = std::chrono::steady_clock::now();
  switch (format) {
    case OutputFormat::vtp: io::write_vtp(opt.output, ao_polydata(scene.mesh, ao, opt.max_distance, result)); break;
    case OutputFormat::pvtp: dist::write_pieces(opt.output, ao_polydata(scene.mesh, ao, opt.max_distance, result)); break;
    case OutputFormat::dcc_mesh: io::write_mesh(opt.output, scene.mesh, result.ao, "ambient_occlusion"); break;
    case OutputFormat::csv: write_ao_csv(opt.output, ao, result); break;
  }
  const double write_seconds = seconds_since(write_start);
  if (!dist::root()) return 0;

  double sum = 0;  // in index order: the same mean for any thread count
  for (const float a : result.ao) sum += a;
  const double mean_ao = result.ao.empty() ? 0.0 : sum / double(result.ao.size());
  const double mrays = trace_seconds > 0 ? double(result.rays) / trace_seconds * 1e-6 : 0.0;
  if (opt.json) {
    const nlohmann::json j{
        {"mesh", opt.mesh},
        {"output", opt.output},
        {"vertices", scene.mesh.vertex_count()},
        {"faces", scene.mesh.polygon_count()},
        {"per_face", ao.per_face},
        {"points", result.ao.size()},
        {"samples", ao.samples},
        {"seed", ao.seed},
        {"max_distance", std::isinf(opt.max_distance) ? nlohmann::json(nullptr) : nlohmann::json(opt.max_distance)},
        {"normals", normals_used(ao, scene.mesh)},
        {"threads", limit.threads()},
        {"ranks", dist::size()},
        {"rays", result.rays},
        {"load_seconds", scene.load_seconds},
        {"build_seconds", scene.build_seconds},
        {"trace_seconds", trace_seconds},
        {"write_seconds", write_seconds},
        {"mrays_per_second", mrays},
        {"mean_ao", mean_ao},
    };
    nlohmann::json out = j;
    add_bvh_json(out, scene);
    if (dist::distributed()) out["ranks_work"] = dist::shares_json(shares);
    if (verified) out["verify"] = verify_json(*verified);
    fmt::print("{}\n", out.dump(2));
  } else if (!opt.quiet) {
    fmt::print("{}: {} {} x {} samples = {} rays in {:.3f} s ({:.2f} Mrays/s, {}; {})\n", opt.mesh,
               result.ao.size(), ao.per_face ? "faces" : "vertices", ao.samples, result.rays, trace_seconds, mrays,
               dist::workers_text(limit.threads()), tree_text(scene));
    fmt::print("mean AO {:.4f}, written to {}\n", mean_ao, opt.output);
    if (verified) fmt::print("{}\n", verify_text(*verified));
  }
  return 0;
}

}  // namespace

void add_ao(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<AoCliOptions>();
  CLI::App* cmd = app.add_subcommand("ao", "bake ambient occlusion (and bent normals) per vertex or per face");
  cmd->add_option("MESH", opt->mesh, "mesh file (.obj .off .ply .stl .om)")->required();
  cmd->add_option("-o,--output", opt->output,
                  "output: .vtp (ParaView), .pvtp (ParaView, one piece per rank), .ply .obj .off (AO as grey vertex "
                  "colour), .csv")
      ->required();
  cmd->add_option("--samples", opt->samples, "cosine-weighted directions per point (at most 1048576)")
      ->capture_default_str()
      ->check(whole_number());
  cmd->add_option("--max-distance", opt->max_distance, "rays travelling this far unblocked see the sky (default: unlimited)");
  cmd->add_option("--seed", opt->seed, "seed of the per-point rotation of the sample set")->capture_default_str();
  add_threads_option(*cmd, opt->threads);
  add_bvh_option(*cmd, opt->bvh);
  cmd->add_flag("--bent-normals", opt->bent_normals, "also the mean unoccluded direction (BentNormal)");
  cmd->add_flag("--per-face", opt->per_face, "one value per face, from its centroid, written as cell data");
  cmd->add_option("--normals", opt->normals, "vertex normals: file, area or angle (default: file's, else area)")
      ->check(CLI::IsMember({"file", "area", "angle"}));
  cmd->add_flag("--json", opt->json, "print one JSON object instead of text");
  cmd->add_flag("--quiet", opt->quiet, "no progress bar, no summary");
  cmd->add_option("--verify", opt->verify, "re-trace K random rays of the run through CGAL; exit 1 on a genuine disagreement")
      ->check(whole_number(0));
  cmd->callback([opt, &run] { run = [opt] { return run_ao(*opt); }; });
}

}  // namespace quadvis::cli
