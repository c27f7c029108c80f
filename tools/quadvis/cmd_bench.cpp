// quadvis bench MESH…: the same rays through every tracer — build time, memory, tree shape,
// Mrays/s on one thread and on all — and whether their answers agree.
#include "command.hpp"
#include "common.hpp"

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/check.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#ifdef QUADVIS_HAVE_EMBREE
#include "../bench/embree_tracer.hpp"
#endif

#include <fmt/core.h>
#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>

namespace quadvis::cli {
namespace {

struct BenchOptions {
  std::vector<std::string> meshes;
  unsigned samples = 64;
  int threads = 0;
  unsigned repeat = 3;
  std::size_t max_rays = 1'000'000;
  std::size_t cgal_rays = 100'000;
  std::string json;
  std::string backends = "qbvh,bvh2,cgal,embree";
  bool quiet = false;
  bool end_to_end = false;
};

struct Backend {
  std::string name;
  std::shared_ptr<const Tracer> tracer;  ///< shared by the rows that trace one structure
  double build_ms = 0;
  double bytes_per_triangle = -1;  ///< the tracer's own structure (see run_bench's table note)
  double bytes_per_triangle_with_mesh = -1;  ///< and the Mesh's arrays, per mesh triangle
  long long inner_nodes = -1, max_depth = -1;
  std::size_t ray_limit = 0;  // 0: all rays
  // Occluded through a different entry point (packets); empty: tracer->occluded.
  std::function<void(std::span<const Ray>, std::span<std::uint8_t>)> occluded;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// One figure for several backends: Mrays/s of `trace(i, rays, out)` for each i in `who` over its
/// rays (`rays_of(i)`), on one thread (serial) or on all (TBB chunks), the median of `repeat`
/// runs. The runs are interleaved: round r runs every backend once, starting from the r-th (so no
/// backend always follows the same one). A slow spell of a shared machine, which lasts longer
/// than one run, then falls on every backend of the round alike instead of on one backend's
/// runs, so the ratios between backends are steadier than the figures themselves. After each
/// backend's first run `check(i, out)` sees its answers (who[0]'s come first).
template <class Out>
std::vector<double> time_interleaved(const std::vector<std::size_t>& who, bool parallel, unsigned repeat,
                                     const std::function<std::span<const Ray>(std::size_t)>& rays_of,
                                     const std::function<void(std::size_t, std::span<const Ray>, std::span<Out>)>& trace,
                                     const std::function<void(std::size_t, const std::vector<Out>&)>& check) {
  std::vector<std::vector<double>> mrays(who.size());
  std::vector<Out> out;
  for (unsigned r = 0; r < repeat; ++r)
    for (std::size_t k = 0; k < who.size(); ++k) {
      const std::size_t j = (k + r) % who.size(), i = who[j];
      const std::span<const Ray> rays = rays_of(i);
      out.assign(rays.size(), Out{});
      const auto start = std::chrono::steady_clock::now();
      if (!parallel) {
        trace(i, rays, std::span<Out>(out));
      } else {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 1024), [&](const auto& range) {
          trace(i, rays.subspan(range.begin(), range.size()), std::span<Out>(out).subspan(range.begin(), range.size()));
        });
      }
      mrays[j].push_back(double(rays.size()) / seconds_since(start) * 1e-6);
      if (r == 0) check(i, out);
    }
  std::vector<double> medians;
  for (const auto& m : mrays) medians.push_back(median(m));
  return medians;
}

std::vector<Ray> ao_workload(const Mesh& mesh, unsigned samples, std::size_t max_rays) {
  AoOptions opt;
  opt.samples = samples;
  const AoRayGenerator gen(mesh, opt);
  // Every k-th vertex so that at most max_rays rays are generated, in vertex order.
  const std::size_t stride = std::max<std::size_t>(1, (gen.points() * samples + max_rays - 1) / max_rays);
  std::vector<Ray> rays;
  std::vector<Ray> batch(samples);
  for (std::size_t p = 0; p < gen.points(); p += stride) {
    if (!gen.casts_rays(p)) continue;
    gen.rays(p, batch);
    rays.insert(rays.end(), batch.begin(), batch.end());
  }
  return rays;
}

std::vector<Ray> los_workload(const Mesh& mesh, std::size_t n) {
  // Segments between random points of the bounding box: unoccluded, blocked, inside, around.
  std::mt19937_64 rng(7);
  const Aabb b = bounds(mesh);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  auto point = [&] {
    const Vec3f e = b.extent();
    return Vec3f{b.lo.x + e.x * u(rng), b.lo.y + e.y * u(rng), b.lo.z + e.z * u(rng)};
  };
  std::vector<Ray> rays(n);
  for (Ray& r : rays) {
    r.origin = point();
    r.dir = point() - r.origin;
    r.tfar = 1.0f;
  }
  return rays;
}

/// A structure the bench builds, `repeat` times (once if `once`): build() makes one and says its
/// build time in ms; rows(structure, median ms) adds the backends that trace it.
struct Structure {
  std::function<std::shared_ptr<const Tracer>(double& ms)> build;
  std::function<void(const std::shared_ptr<const Tracer>&, double, std::vector<Backend>&)> rows;
  bool once = false;
};

/// The row of one of our trees (the quad-BVH, the binary BVH): its build time, and its size
/// and shape from its stats; `with_mesh` adds the Mesh's bytes (make_backends).
template <class WithMesh>
Backend tree_backend(std::string name, double ms, std::shared_ptr<const Tracer> tracer, const BvhStats& s,
                     const WithMesh& with_mesh) {
  Backend b;
  b.name = std::move(name);
  b.build_ms = ms;
  b.bytes_per_triangle = s.bytes_per_triangle();
  b.bytes_per_triangle_with_mesh = with_mesh(s.tracer_bytes());
  b.inner_nodes = (long long)s.inner_nodes;
  b.max_depth = (long long)s.max_leaf_depth;
  b.tracer = std::move(tracer);
  return b;
}

std::vector<Backend> make_backends(const Mesh& mesh, const std::string& list, std::size_t cgal_rays, unsigned repeat,
                                   std::vector<std::string>& notes) {
  (void)notes;  // only written when Embree is absent
  // A tracer's bytes and the Mesh's (mesh_bytes: positions, triangles, triangle → polygon, the
  // polygons, normals), per triangle of the mesh: what a run holds to trace it.
  const double mesh_b = double(mesh_bytes(mesh));
  const auto with_mesh = [mesh_b, &mesh](std::size_t tracer_bytes) {
    return (double(tracer_bytes) + mesh_b) / double(std::max<std::size_t>(1, mesh.triangle_count()));
  };
  std::vector<Structure> structures;
  std::stringstream ss(list);
  std::string name;
  while (std::getline(ss, name, ',')) {
    if (name == "qbvh") {
      for (Isa isa : available_isas())
        structures.push_back(
            {[&mesh, isa](double& ms) {
               auto q = Qbvh::build(mesh, {}, isa);
               ms = q->stats().build_ms;
               return std::shared_ptr<const Tracer>(std::move(q));
             },
             [isa, with_mesh](const std::shared_ptr<const Tracer>& t, double ms, std::vector<Backend>& out) {
               const auto q = std::static_pointer_cast<const Qbvh>(t);
               Backend b = tree_backend(std::string("qbvh-") + isa_name(isa), ms, q, q->stats(), with_mesh);
               out.push_back(b);
               // The reference's packets would only measure the reference; sse41 has no packet kernel.
               if (isa == Isa::scalar || !traces_packets(isa)) return;
               // The same tree through occluded_from_origin: runs of rays sharing an origin as packets.
               b.name += "-packet";
               b.occluded = [q](std::span<const Ray> r, std::span<std::uint8_t> o) { q->occluded_from_origin(r, o); };
               out.push_back(std::move(b));
             }});
    } else if (name == "bvh2") {
      structures.push_back({[&mesh](double& ms) {
                              auto t = Bvh2::build(mesh);
                              ms = t->stats().build_ms;
                              return std::shared_ptr<const Tracer>(std::move(t));
                            },
                            [with_mesh](const std::shared_ptr<const Tracer>& t, double ms, std::vector<Backend>& out) {
                              const auto x = std::static_pointer_cast<const Bvh2>(t);
                              out.push_back(tree_backend("bvh2", ms, x, x->stats(), with_mesh));
                            }});
    } else if (name == "cgal") {
      // Built once, not `repeat` times: it takes 2-4 times the others' build time, and is no
      // target.
      structures.push_back({[&mesh](double& ms) {
                              const auto start = std::chrono::steady_clock::now();
                              std::shared_ptr<const Tracer> t = check::make_cgal_tracer(mesh);
                              ms = seconds_since(start) * 1e3;
                              return t;
                            },
                            [cgal_rays](const std::shared_ptr<const Tracer>& t, double ms, std::vector<Backend>& out) {
                              Backend b;
                              b.name = "cgal";
                              b.build_ms = ms;
                              b.tracer = t;
                              b.ray_limit = cgal_rays;
                              out.push_back(std::move(b));
                            },
                            true});
    } else if (name == "embree") {
#ifdef QUADVIS_HAVE_EMBREE
      // "embree": the high-quality tree (spatial splits), Embree's fastest to trace, with its
      // single-ray and packet calls; "embree-medium": its default binned-SAH build, single rays.
      for (const bench::EmbreeQuality quality : {bench::EmbreeQuality::high, bench::EmbreeQuality::medium})
        structures.push_back(
            {[&mesh, quality](double& ms) {
               auto e = std::make_unique<bench::EmbreeTracer>(mesh, quality);
               ms = e->build_ms();
               return std::shared_ptr<const Tracer>(std::move(e));
             },
             [quality, with_mesh, &mesh](const std::shared_ptr<const Tracer>& t, double ms, std::vector<Backend>& out) {
               const auto e = std::static_pointer_cast<const bench::EmbreeTracer>(t);
               const bool high = quality == bench::EmbreeQuality::high;
               for (int width : {1, 8, 16}) {
                 if (!high && width > 1) continue;
                 Backend b;
                 b.name = std::string(high ? "embree" : "embree-medium") + (width == 1 ? "" : fmt::format("-packet{}", width));
                 b.build_ms = ms;
                 b.bytes_per_triangle = double(e->memory_bytes()) / double(std::max<std::size_t>(1, mesh.triangle_count()));
                 b.bytes_per_triangle_with_mesh = with_mesh(e->memory_bytes());
                 b.tracer = e;
                 if (width > 1)
                   b.occluded = [e, width](std::span<const Ray> r, std::span<std::uint8_t> o) { e->occluded_packets(r, o, width); };
                 out.push_back(std::move(b));
               }
             }});
#else
      notes.push_back("embree: not found at configure time (apt-get install libembree-dev), skipped");
#endif
    } else {
      throw InputError("--backends: unknown backend '" + name + "' (expected qbvh, bvh2, cgal, embree)");
    }
  }
  // The builds interleaved as the timed traces are (time_interleaved): round r builds every
  // structure once, starting from the r-th. A structure's previous build is freed first, so
  // the peak is every other structure and one build, what the memory check counts (bench_trees).
  std::vector<std::shared_ptr<const Tracer>> made(structures.size());
  std::vector<std::vector<double>> times(structures.size());
  for (unsigned r = 0; r < repeat; ++r)
    for (std::size_t k = 0; k < structures.size(); ++k) {
      const std::size_t i = (k + r) % structures.size();
      if (structures[i].once && r > 0) continue;
      double ms = 0;
      made[i].reset();
      made[i] = structures[i].build(ms);
      times[i].push_back(ms);
    }
  std::vector<Backend> out;
  for (std::size_t i = 0; i < structures.size(); ++i) structures[i].rows(made[i], median(times[i]), out);
  return out;
}

/// --end-to-end: the job `quadvis ao MESH -o OUT.vtp --samples S` runs, with each tracer in turn:
/// build, AO of every point on all threads (through occluded_from_origin, as `ao` calls it: the
/// quad-BVH's packets, Embree's rtcOccluded1), the .vtp write (to a temporary file, removed). The
/// mesh is read once (`load_seconds`), the same import for every tracer, and counted in each
/// total. Once, not repeated: these are the seconds a user waits. Returns the number of points
/// whose AO differs from the quad-BVH's (each difference an error).
std::size_t end_to_end(const std::string& path, const Mesh& mesh, double load_seconds, unsigned samples, bool quiet,
                       nlohmann::json& mesh_json) {
  AoOptions ao_opt;
  ao_opt.samples = samples;
  struct Job {
    std::string tracer;
    double build_s = 0, trace_s = 0, write_s = 0;
  };
  std::vector<Job> jobs;
  std::vector<float> reference;
  std::size_t differing = 0;
  std::size_t points = 0;
  const std::filesystem::path out =
      std::filesystem::temp_directory_path() / fmt::format("quadvis-bench-{}.vtp", std::uint64_t(::getpid()));
  const auto run = [&](const std::string& name, const std::function<std::unique_ptr<Tracer>()>& build) {
    Job job{name};
    auto start = std::chrono::steady_clock::now();
    const std::unique_ptr<Tracer> tracer = build();
    job.build_s = seconds_since(start);
    start = std::chrono::steady_clock::now();
    const AoResult result = ambient_occlusion(*tracer, mesh, ao_opt);
    job.trace_s = seconds_since(start);
    start = std::chrono::steady_clock::now();
    io::write_vtp(out, ao_polydata(mesh, ao_opt, std::numeric_limits<double>::infinity(), result));
    job.write_s = seconds_since(start);
    std::filesystem::remove(out);
    points = result.ao.size();
    if (reference.empty()) {
      reference = result.ao;
    } else {
      std::size_t d = 0;
      for (std::size_t i = 0; i < reference.size(); ++i) d += std::bit_cast<std::uint32_t>(reference[i]) != std::bit_cast<std::uint32_t>(result.ao[i]);
      if (d)
        fmt::print(stderr, "quadvis: error: {}: end to end, {} gives another AO than {} at {} of {} points\n", path, name,
                   jobs.front().tracer, d, points);
      differing += d;
    }
    jobs.push_back(job);
  };
  const Isa isa = default_isa();
  run(std::string("qbvh-") + isa_name(isa), [&] { return Qbvh::build(mesh, {}, isa); });
#ifdef QUADVIS_HAVE_EMBREE
  run("embree", [&] { return std::make_unique<bench::EmbreeTracer>(mesh, bench::EmbreeQuality::high); });
  run("embree-medium", [&] { return std::make_unique<bench::EmbreeTracer>(mesh, bench::EmbreeQuality::medium); });
#endif
  const auto total = [&](const Job& j) { return load_seconds + j.build_s + j.trace_s + j.write_s; };
  const Job* embree = nullptr;
  for (const Job& j : jobs)
    if (j.tracer == "embree") embree = &j;
  nlohmann::json e{{"samples", samples}, {"points", points}, {"load_seconds", load_seconds}, {"jobs", nlohmann::json::array()}};
  for (const Job& j : jobs)
    e["jobs"].push_back({{"tracer", j.tracer}, {"build_seconds", j.build_s}, {"trace_seconds", j.trace_s},
                         {"write_seconds", j.write_s}, {"total_seconds", total(j)},
                         {"speed_vs_embree", embree ? total(*embree) / total(j) : 0.0}});
  e["ao_differing_points"] = differing;
  mesh_json["end_to_end"] = e;
  if (!quiet) {
    fmt::print("  end to end (quadvis ao -o OUT.vtp, {} samples, {} points): load {:.3f} s, the same for every tracer\n",
               samples, points, load_seconds);
    fmt::print("  {:<20}{:>9}{:>9}{:>9}{:>9} | {:>9}\n", "tracer", "build s", "trace s", "write s", "total s", "vs embree");
    for (const Job& j : jobs)
      fmt::print("  {:<20}{:>9.3f}{:>9.3f}{:>9.3f}{:>9.3f} | {:>9}\n", j.tracer, j.build_s, j.trace_s, j.write_s, total(j),
                 embree ? fmt::format("{:.2f}x", total(*embree) / total(j)) : std::string("-"));
    fmt::print("  (vs embree: Embree's total time over this one's; above 1 is faster)\n");
  }
  return differing;
}

/// The quad-BVH's work per ray on the timed rays, from its counting kernels (Qbvh::count_occluded
/// / count_intersect: the single-ray loop of q's path compiled with counters, the SSE4.1 one over
/// 4-wide nodes or the AVX2 one over 8-wide nodes; untimed, one thread): AO any hit, AO closest hit
/// and LOS, into the mesh's JSON record ("qbvh_traversal", with the tree's mean leaf depth, or
/// "qbvh_traversal_wide8" for the 8-wide loop) and, unless quiet, a small table. Their answers
/// must be the reference's (`ref_*`, the first backend's, as for every row); returns the rays
/// that differ.
std::size_t traversal_counts(const std::string& path, const Qbvh& q, std::span<const Ray> ao, std::span<const Ray> los,
                             std::span<const std::uint8_t> ref_ao_occ, std::span<const Hit> ref_ao_hit,
                             std::span<const std::uint8_t> ref_los_occ, bool quiet, nlohmann::json& mesh_json) {
  std::vector<std::uint8_t> occ(ao.size()), los_occ(los.size());
  std::vector<Hit> hits(ao.size());
  const TraversalCounts any = q.count_occluded(ao, occ);
  const TraversalCounts closest = q.count_intersect(ao, hits);
  const TraversalCounts seg = q.count_occluded(los, los_occ);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < ao.size(); ++i) {
    differ += i < ref_ao_occ.size() && occ[i] != ref_ao_occ[i];
    differ += i < ref_ao_hit.size() && hits[i].hit() != ref_ao_hit[i].hit();
  }
  for (std::size_t i = 0; i < los.size() && i < ref_los_occ.size(); ++i) differ += los_occ[i] != ref_los_occ[i];
  if (differ)
    fmt::print(stderr, "quadvis: error: {}: the quad-BVH's counting kernels disagree with the reference on {} rays\n",
               path, differ);
  const auto record = [](const TraversalCounts& c) {
    return nlohmann::json{{"rays", c.rays},
                          {"hits", c.hits},
                          {"hit_fraction", c.hit_fraction()},
                          {"nodes", c.nodes},
                          {"blocks", c.blocks},
                          {"candidates", c.candidates},
                          {"nodes_per_ray", c.nodes_per_ray()},
                          {"blocks_per_ray", c.blocks_per_ray()},
                          {"candidates_per_ray", c.candidates_per_ray()}};
  };
  const bool wide8 = any.node_width == 8;
  nlohmann::json t = {{"kernel", wide8 ? "avx2" : "sse41"},
                      {"node_width", any.node_width},
                      {"ao_occluded_fraction", any.hit_fraction()},
                      {"ao_any_hit", record(any)},
                      {"ao_closest", record(closest)},
                      {"los", record(seg)},
                      {"disagreements", differ}};
  // The quad-BVH's depth (BvhStats are the 4-wide tree's; the 8-wide nodes are fewer levels).
  if (!wide8) t["mean_leaf_depth"] = q.stats().mean_leaf_depth;
  mesh_json[wide8 ? "qbvh_traversal_wide8" : "qbvh_traversal"] = t;
  if (!quiet) {
    if (wide8)
      fmt::print("  qbvh work per ray (8-wide AVX2 loop with counters, untimed): AO occluded {:.3f}\n",
                 any.hit_fraction());
    else
      fmt::print("  qbvh work per ray (4-wide SSE4.1 loop with counters, untimed): AO occluded {:.3f}, mean leaf "
                 "depth {:.2f}\n",
                 any.hit_fraction(), q.stats().mean_leaf_depth);
    fmt::print("  {:<20}{:>9}{:>9}{:>9}\n", "workload", "nodes", "blocks", "cand.");
    const auto line = [](const char* name, const TraversalCounts& c) {
      fmt::print("  {:<20}{:>9.2f}{:>9.2f}{:>9.3f}\n", name, c.nodes_per_ray(), c.blocks_per_ray(), c.candidates_per_ray());
    };
    line("AO any hit", any);
    line("AO closest hit", closest);
    line("LOS", seg);
    fmt::print("  (nodes = {}-wide slab tests, blocks = 4-wide triangle tests, cand. = lanes past the float sign test "
               "and the skip rule, computed in double)\n",
               any.node_width);
  }
  return differ;
}

/// What the backends of --backends keep at once over one mesh, and the workloads' rays, for the
/// memory check before the mesh is read (memory.hpp).
JobTrees bench_trees(const BenchOptions& opt) {
  JobTrees t;
  t.qbvh_built = 0;
  t.writes_mesh = false;
  std::stringstream ss(opt.backends);
  std::string name;
  while (std::getline(ss, name, ',')) {
    if (name == "qbvh") {
      const std::vector<Isa> isas = available_isas();
      t.qbvh_built = unsigned(isas.size());
      t.qbvh_wide8 = unsigned(std::count(isas.begin(), isas.end(), Isa::avx2));
    }
    if (name == "bvh2") t.bvh2 = 1;
    if (name == "cgal") t.cgal = true;
    if (name == "embree") t.embree = 2;  // its HIGH and MEDIUM scenes
  }
  // AO and LOS rays, and per backend run the occlusion bytes and closest hits of each workload.
  const std::uint64_t rays = std::uint64_t(opt.max_rays);
  t.other_bytes = rays * (2 * sizeof(Ray) + 3 * (2 + sizeof(Hit)));
  return t;
}

int run_bench(const BenchOptions& opt) {
  const ThreadLimit limit(opt.threads);
  nlohmann::json record{{"samples", opt.samples}, {"threads", limit.threads()}, {"repeat", opt.repeat},
                        {"meshes", nlohmann::json::array()}};
  int status = 0;
  for (const std::string& path : opt.meshes) {
    const auto load_start = std::chrono::steady_clock::now();
    const Mesh mesh = read_traceable_mesh(path, bench_trees(opt));
    const double load_seconds = seconds_since(load_start);
    std::vector<std::string> notes;
    std::vector<Backend> backends = make_backends(mesh, opt.backends, opt.cgal_rays, opt.repeat, notes);
    const std::vector<Ray> ao = ao_workload(mesh, opt.samples, opt.max_rays);
    const std::vector<Ray> los = los_workload(mesh, std::min<std::size_t>(opt.max_rays, ao.size()));
    if (!opt.quiet)
      fmt::print("{}: {} triangles, {} AO rays ({} samples), {} LOS segments, {} threads\n", path, mesh.triangle_count(),
                 ao.size(), opt.samples, los.size(), limit.threads());
    for (const auto& n : notes) fmt::print("  note: {}\n", n);

    nlohmann::json mesh_json{{"file", path}, {"triangles", mesh.triangle_count()}, {"mesh_bytes", mesh_bytes(mesh)},
                             {"mesh_bytes_per_triangle", double(mesh_bytes(mesh)) / double(std::max<std::size_t>(1, mesh.triangle_count()))},
                             {"ao_rays", ao.size()},
                             {"los_rays", los.size()}, {"backends", nlohmann::json::array()}};
    struct Row {
      std::string name;
      double occ1 = 0, occn = 0, hit1 = 0, hitn = 0, los1 = 0, losn = 0;
      std::size_t occ_hits = 0, occ_diff = 0, los_hits = 0, los_diff = 0, hit_hits = 0, hit_diff = 0;
    };
    std::vector<Row> rows(backends.size());
    std::vector<std::size_t> every, closest;  // closest hit: not the packet rows, which measure occlusion only
    for (std::size_t i = 0; i < backends.size(); ++i) {
      rows[i].name = backends[i].name;
      every.push_back(i);
      if (!backends[i].occluded) closest.push_back(i);
    }
    const auto limited = [&](const std::vector<Ray>& rays) {
      return [&backends, all = std::span<const Ray>(rays)](std::size_t i) {
        const std::size_t limit = backends[i].ray_limit;
        return all.first(limit ? std::min(limit, all.size()) : all.size());
      };
    };
    const auto occluded = [&](std::size_t i, std::span<const Ray> r, std::span<std::uint8_t> o) {
      if (backends[i].occluded) backends[i].occluded(r, o); else backends[i].tracer->occluded(r, o);
    };
    const auto intersect = [&](std::size_t i, std::span<const Ray> r, std::span<Hit> o) { backends[i].tracer->intersect(r, o); };
    // The reference answers: the first backend's (the quad-BVH's), compared ray by ray with every
    // backend's, on the runs on all threads.
    std::vector<std::uint8_t> ref_ao_occ, ref_los_occ;
    std::vector<Hit> ref_ao_hit;
    // The answers: occlusion bytes as they are, hits by whether they hit.
    const auto compare = [](auto& ref, const auto& out, std::size_t& hits, std::size_t& diff, auto answer) {
      if (ref.empty()) ref = out;
      for (std::size_t k = 0; k < out.size(); ++k) {
        hits += answer(out[k]) != 0;
        diff += k < ref.size() && answer(out[k]) != answer(ref[k]);
      }
    };
    const auto occ_byte = [](std::uint8_t o) { return unsigned(o); };
    const auto hit_of = [](const Hit& h) { return h.hit(); };
    const auto no_check_occ = [](std::size_t, const std::vector<std::uint8_t>&) {};
    const auto put = [&](double Row::*field, const std::vector<std::size_t>& who, const std::vector<double>& mrays) {
      for (std::size_t k = 0; k < who.size(); ++k) rows[who[k]].*field = mrays[k];
    };
    put(&Row::occ1, every, time_interleaved<std::uint8_t>(every, false, opt.repeat, limited(ao), occluded, no_check_occ));
    put(&Row::occn, every, time_interleaved<std::uint8_t>(every, true, opt.repeat, limited(ao), occluded,
                                                          [&](std::size_t i, const std::vector<std::uint8_t>& out) {
                                                            compare(ref_ao_occ, out, rows[i].occ_hits, rows[i].occ_diff, occ_byte);
                                                          }));
    put(&Row::los1, every, time_interleaved<std::uint8_t>(every, false, opt.repeat, limited(los), occluded, no_check_occ));
    put(&Row::losn, every, time_interleaved<std::uint8_t>(every, true, opt.repeat, limited(los), occluded,
                                                          [&](std::size_t i, const std::vector<std::uint8_t>& out) {
                                                            compare(ref_los_occ, out, rows[i].los_hits, rows[i].los_diff, occ_byte);
                                                          }));
    put(&Row::hit1, closest, time_interleaved<Hit>(closest, false, opt.repeat, limited(ao), intersect,
                                                   [](std::size_t, const std::vector<Hit>&) {}));
    put(&Row::hitn, closest, time_interleaved<Hit>(closest, true, opt.repeat, limited(ao), intersect,
                                                   [&](std::size_t i, const std::vector<Hit>& out) {
                                                     compare(ref_ao_hit, out, rows[i].hit_hits, rows[i].hit_diff, hit_of);
                                                   }));
    for (std::size_t i = 0; i < backends.size(); ++i) {
      const Backend& b = backends[i];
      const Row& row = rows[i];
      const std::size_t n_ao = limited(ao)(i).size(), n_los = limited(los)(i).size();
      if (row.occ_diff || row.los_diff || row.hit_diff) {
        fmt::print(stderr, "quadvis: error: {}: {} disagrees with {} on {} AO occlusion, {} closest-hit and {} LOS rays\n",
                   path, b.name, backends.front().name, row.occ_diff, row.hit_diff, row.los_diff);
        status = 1;
      }
      mesh_json["backends"].push_back({{"name", b.name},
                                       {"build_ms", b.build_ms},
                                       {"mtris_per_s", double(mesh.triangle_count()) / (b.build_ms * 1e3)},
                                       {"bytes_per_triangle", b.bytes_per_triangle},
                                       {"bytes_per_triangle_with_mesh", b.bytes_per_triangle_with_mesh},
                                       {"inner_nodes", b.inner_nodes},
                                       {"max_leaf_depth", b.max_depth},
                                       {"ao_rays", n_ao},
                                       {"los_rays", n_los},
                                       {"occluded_mrays_1t", row.occ1},
                                       {"occluded_mrays_nt", row.occn},
                                       {"closest_mrays_1t", row.hit1},
                                       {"closest_mrays_nt", row.hitn},
                                       {"los_mrays_1t", row.los1},
                                       {"los_mrays_nt", row.losn},
                                       {"ao_occluded_hits", row.occ_hits},
                                       {"ao_closest_hits", row.hit_hits},
                                       {"los_hits", row.los_hits},
                                       {"disagreements", {{"ao_occluded", row.occ_diff}, {"ao_closest", row.hit_diff}, {"los", row.los_diff}}}});
    }
    // Ratios to Embree's single-ray calls and to its 16-ray packets, computed in this run.
    const Row *embree = nullptr, *embree16 = nullptr;
    for (const Row& r : rows) {
      if (r.name == "embree") embree = &r;
      if (r.name == "embree-packet16") embree16 = &r;
    }
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const Row& r = rows[i];
      mesh_json["backends"][i]["occluded_1t_vs_embree"] = embree ? r.occ1 / embree->occ1 : 0.0;
      mesh_json["backends"][i]["occluded_1t_vs_embree_packet16"] = embree16 ? r.occ1 / embree16->occ1 : 0.0;
      mesh_json["backends"][i]["closest_1t_vs_embree"] = embree && r.hit1 > 0 ? r.hit1 / embree->hit1 : 0.0;
    }
    if (!opt.quiet) {
      fmt::print("  {:<20}{:>9}{:>8}{:>9}{:>8}{:>7} | {:>9}{:>9} | {:>9}{:>9} | {:>9}{:>9} | {:>9}{:>8}\n", "backend",
                 "build ms", "B/tri", "+mesh", "nodes", "depth", "occ 1T", "occ NT", "hit 1T", "hit NT", "los 1T", "los NT",
                 "vs embree", "vs e16");
      for (std::size_t i = 0; i < rows.size(); ++i) {
        const Row& r = rows[i];
        const Backend& b = backends[i];
        auto num = [](double v) { return v > 0 ? fmt::format("{:.2f}", v) : std::string("-"); };
        fmt::print("  {:<20}{:>9.1f}{:>8}{:>9}{:>8}{:>7} | {:>9}{:>9} | {:>9}{:>9} | {:>9}{:>9} | {:>9}{:>8}\n", r.name,
                   b.build_ms, b.bytes_per_triangle >= 0 ? fmt::format("{:.1f}", b.bytes_per_triangle) : "-",
                   b.bytes_per_triangle_with_mesh >= 0 ? fmt::format("{:.1f}", b.bytes_per_triangle_with_mesh) : "-",
                   b.inner_nodes >= 0 ? fmt::format("{}", b.inner_nodes) : "-",
                   b.max_depth >= 0 ? fmt::format("{}", b.max_depth) : "-", num(r.occ1), num(r.occn), num(r.hit1),
                   num(r.hitn), num(r.los1), num(r.losn),
                   embree ? fmt::format("{:.2f}x", r.occ1 / embree->occ1) : std::string("-"),
                   embree16 ? fmt::format("{:.2f}x", r.occ1 / embree16->occ1) : std::string("-"));
      }
      fmt::print("  (Mrays/s, median of {}; occ = AO any-hit, hit = AO closest hit, los = segments; cgal on the first "
                 "{} rays of each workload)\n",
                 opt.repeat, opt.cgal_rays);
      fmt::print("  (B/tri: the tracer's own structure per triangle: nodes and triangle blocks; Embree's BVH and "
                 "triangle data from its memory monitor, without its vertex and index buffers. +mesh: that and the "
                 "mesh's arrays, {:.1f} B/tri here, which every tracer needs beside it)\n",
                 double(mesh_bytes(mesh)) / double(std::max<std::size_t>(1, mesh.triangle_count())));
    }
    // The quad-BVH's work per ray, on the rays just timed (every qbvh row built the same tree): the
    // 4-wide loop's, and the avx2 path's 8-wide loop's where it ran.
    for (const bool wide8 : {false, true})
      for (const Backend& b : backends)
        if (const auto q = std::dynamic_pointer_cast<const Qbvh>(b.tracer); q && (q->isa() == Isa::avx2) == wide8) {
          if (traversal_counts(path, *q, ao, los, ref_ao_occ, ref_ao_hit, ref_los_occ, opt.quiet, mesh_json)) status = 1;
          break;
        }
    backends.clear();  // before the end-to-end jobs build their own
    if (opt.end_to_end && end_to_end(path, mesh, load_seconds, opt.samples, opt.quiet, mesh_json)) status = 1;
    record["meshes"].push_back(mesh_json);
  }
  if (!opt.json.empty()) {
    io::write_atomically(opt.json, [&](const std::filesystem::path& tmp) {
      std::ofstream out(tmp);
      out << record.dump(2) << "\n";
      if (!out) throw RunError(opt.json + ": cannot write");
    });
  }
  return status;
}

}  // namespace

void add_bench(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<BenchOptions>();
  CLI::App* cmd = app.add_subcommand("bench", "build time, memory, tree shape and Mrays/s of every tracer on identical rays");
  cmd->add_option("MESH", opt->meshes, "mesh files")->required();
  cmd->add_option("--samples", opt->samples, "AO directions per vertex")->check(CLI::PositiveNumber);
  add_threads_option(*cmd, opt->threads);
  cmd->add_option("--repeat", opt->repeat, "timed runs per figure, interleaved across the backends (the median is reported)")->check(CLI::PositiveNumber);
  cmd->add_option("--max-rays", opt->max_rays, "at most this many AO rays (vertices taken at a stride)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--cgal-rays", opt->cgal_rays, "CGAL traces only the first N rays of each workload")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--json", opt->json, "write the full record as JSON to FILE");
  cmd->add_option("--backends", opt->backends, "comma-separated: qbvh,bvh2,cgal,embree");
  cmd->add_flag("--quiet", opt->quiet, "no table on stdout");
  cmd->add_flag("--end-to-end", opt->end_to_end,
                "also time the whole ao job (load, build, AO of every point, .vtp write) with the quad-BVH and with Embree");
  cmd->callback([opt, &run] { run = [opt] { return run_bench(*opt); }; });
}

}  // namespace quadvis::cli
