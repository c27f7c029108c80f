// Meshes too large for the memory a process may use are refused before they are read (memory.hpp):
// exit status 2, one line saying what the job needs, what the process may still use and which limit
// says so, no output, and fast — instead of a run killed midway. And every command that traces
// refuses a mesh outside the traceable scale, bench and render included.
#include "support/sanitizer.hpp"
#include "support/run.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/io.hpp>
#include <quadvis/memory.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace quadvis::test {
namespace {

/// A binary PLY of an n × n grid of squares in z = 0, two triangles each: 2 n² triangles.
void write_grid_ply(const std::filesystem::path& path, std::uint32_t n) {
  std::ofstream out(path, std::ios::binary);
  const std::uint64_t nv = std::uint64_t(n + 1) * (n + 1), nf = 2ull * n * n;
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << nv
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << nf
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::vector<char> buf;
  buf.reserve(std::size_t(nv) * 12);
  auto put = [&](const void* p, std::size_t size) { buf.insert(buf.end(), (const char*)p, (const char*)p + size); };
  for (std::uint32_t j = 0; j <= n; ++j)
    for (std::uint32_t i = 0; i <= n; ++i) {
      const float p[3] = {float(i), float(j), 0.0f};
      put(p, sizeof p);
    }
  out.write(buf.data(), std::streamsize(buf.size()));
  buf.clear();
  const unsigned char three = 3;
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::int32_t a = std::int32_t(j * (n + 1) + i), b = a + 1, c = a + std::int32_t(n) + 1, d = c + 1;
      const std::int32_t t0[3] = {a, b, d}, t1[3] = {a, d, c};
      put(&three, 1), put(t0, sizeof t0), put(&three, 1), put(t1, sizeof t1);
    }
  out.write(buf.data(), std::streamsize(buf.size()));
}

struct LimitedRun {
  int status = -1;
  std::string err;
  long peak_kib = 0;     ///< getrusage of the child
  double seconds = 0;
  long peak_vm_kib = 0;  ///< VmSize, sampled from /proc every few milliseconds
  long peak_data_kib = 0;
};

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Runs the quadvis binary in `cwd` with RLIMIT_AS at `as_bytes` (0: unlimited), sampling its
/// address space while it runs.
LimitedRun run_limited(const std::vector<std::string>& args, const std::filesystem::path& cwd, std::uint64_t as_bytes) {
  std::vector<std::string> argv_s{QUADVIS_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string err_path = (cwd / ".stderr").string(), out_path = (cwd / ".stdout").string(), dir = cwd.string();
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    const int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out < 0 || err < 0 || ::dup2(out, 1) < 0 || ::dup2(err, 2) < 0 || ::chdir(dir.c_str()) != 0) ::_exit(126);
    if (as_bytes) {
      const rlimit lim{rlim_t(as_bytes), rlim_t(as_bytes)};
      if (::setrlimit(RLIMIT_AS, &lim) != 0) ::_exit(126);
    }
    ::execve(argv[0], argv.data(), environ);
    ::_exit(127);
  }
  LimitedRun r;
  int status = 0;
  rusage usage{};
  for (;;) {
    const pid_t done = ::wait4(pid, &status, WNOHANG, &usage);
    if (done == pid) break;
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("VmSize:", 0) == 0) r.peak_vm_kib = std::max(r.peak_vm_kib, std::atol(line.c_str() + 7));
      if (line.rfind("VmData:", 0) == 0) r.peak_data_kib = std::max(r.peak_data_kib, std::atol(line.c_str() + 7));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.peak_kib = usage.ru_maxrss;
  r.err = slurp(err_path);
  std::filesystem::remove(err_path);
  std::filesystem::remove(out_path);
  return r;
}

/// 2 × 708² = 1,002,528 triangles, 19 MB: its `ao` needs about 260 MB of address space (297 MB
/// with the 8-wide nodes of avx2).
constexpr std::uint32_t kGrid = 708;
/// Below that: with one thread quadvis starts at about 90 MB of address space.
constexpr std::uint64_t kLowAddressSpace = 250'000'000;

class CliMemory : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    write_grid_ply(*dir_ / "grid.ply", kGrid);
    std::ofstream(*dir_ / "p.csv") << "x0,y0,z0,x1,y1,z1\n1,1,1,2,2,1\n";
    std::ofstream(*dir_ / "v.csv") << "x,y,z\n5,5,5\n";
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  /// Runs `args` under the low limit: refused with the message, fast, before the tree is built.
  static void expect_refused(const std::vector<std::string>& args) {
    const std::vector<std::string> before = dir_->files();
    const LimitedRun r = run_limited(args, dir_->path(), kLowAddressSpace);
    EXPECT_EQ(r.status, 2) << args[0] << ": " << r.err;
    EXPECT_EQ(r.err.rfind("quadvis: error: grid.ply: needs about ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(" of address space at its peak ("), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("for 1002528 triangles), more than the "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("this process may still use (RLIMIT_AS (ulimit -v): 250 MB, "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("refused before reading it"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(dir_->files(), before) << args[0] << " wrote something";
    // Before the tree: building it takes over a second here (3.5 s on one thread) and a resident
    // 150 MB; the refusal takes the pre-check's read of the 19 MB file (0.2 s).
    EXPECT_LT(r.seconds, 3.0) << args[0];
    EXPECT_LT(r.peak_kib, 60 * 1024) << args[0];
  }
  static TempDir* dir_;
};
TempDir* CliMemory::dir_ = nullptr;

TEST_F(CliMemory, AMeshTooLargeForRlimitAsIsRefusedBeforeItIsReadWithWhatItNeedsAndTheLimit) {
  QUADVIS_SKIP_UNDER_ASAN();
  expect_refused({"ao", "grid.ply", "-o", "ao.vtp", "--threads", "1"});
}

TEST_F(CliMemory, EveryCommandThatReadsAMeshRefusesItTheSameWay) {
  QUADVIS_SKIP_UNDER_ASAN();
  expect_refused({"los", "grid.ply", "--pairs", "p.csv", "-o", "los.csv", "--threads", "1"});
  expect_refused({"visibility", "grid.ply", "--viewpoints", "v.csv", "-o", "vis.vtp", "--threads", "1"});
  expect_refused({"check", "grid.ply", "--threads", "1", "--rays", "100"});
  expect_refused({"build", "grid.ply", "-o", "grid.qbvh", "--threads", "1"});
  expect_refused({"render", "grid.ply", "-o", "grid.png", "--threads", "1", "--width", "64", "--height", "48"});
  expect_refused({"info", "grid.ply", "--threads", "1"});
  expect_refused({"bench", "grid.ply", "--backends", "qbvh", "--threads", "1", "--repeat", "1", "--quiet"});
}

TEST_F(CliMemory, ARunThatFitsIsNotRefused) {
  QUADVIS_SKIP_UNDER_ASAN();
  // A small mesh under the same low limit.
  TempDir small;
  const LimitedRun a = run_limited({"ao", data_file("torus.off").string(), "-o", "ao.csv", "--threads", "1",
                                    "--samples", "4", "--quiet"},
                                   small.path(), kLowAddressSpace);
  EXPECT_EQ(a.status, 0) << a.err;
  EXPECT_TRUE(std::filesystem::exists(small / "ao.csv"));
  // The large one under a limit that holds it: 1 GB.
  const LimitedRun b = run_limited({"build", (*dir_ / "grid.ply").string(), "-o", "grid.qbvh", "--threads", "1",
                                    "--quiet"},
                                   small.path(), 1'000'000'000);
  EXPECT_EQ(b.status, 0) << b.err;
  EXPECT_TRUE(std::filesystem::exists(small / "grid.qbvh"));
  // Told to try anyway, the refused run goes on (and here, with room enough below 1 GB, succeeds).
  ::setenv("QUADVIS_NO_MEMORY_CHECK", "1", 1);
  const LimitedRun c = run_limited({"build", (*dir_ / "grid.ply").string(), "-o", "again.qbvh", "--threads", "1",
                                    "--quiet"},
                                   small.path(), 1'000'000'000);
  ::unsetenv("QUADVIS_NO_MEMORY_CHECK");
  EXPECT_EQ(c.status, 0) << c.err;
}

/// Peaks against the estimate, for the README's "Memory" table: for each mesh of
/// QUADVIS_MEMORY_MESHES (colon-separated), `ao MESH -o OUT.vtp --samples 1`, `build` and `info` on
/// QUADVIS_MEMORY_THREADS threads (default 2). Peak RSS is the whole process's; the address space
/// is compared above the same command's on a 4096-triangle mesh (what is in use when the estimate
/// is made: the binary, its libraries, the worker threads' stacks and malloc arenas).
TEST(CliMemoryMeasure, DISABLED_EstimateVersusMeasuredPeak) {
  const char* list = std::getenv("QUADVIS_MEMORY_MESHES");
  if (!list) GTEST_SKIP() << "set QUADVIS_MEMORY_MESHES=a.off:b.ply";
  const char* threads_env = std::getenv("QUADVIS_MEMORY_THREADS");
  const std::string threads = threads_env ? threads_env : "2";
  TempDir dir;
  struct Command {
    const char* name;
    JobTrees trees;
    std::vector<std::string> args;
  };
  JobTrees info_trees;
  info_trees.bvh2 = 1;
  info_trees.writes_mesh = false;
  info_trees.diagnoses_mesh = true;
  // As the commands count them (load_scene, cmd_info.cpp): the 8-wide nodes where the CPU has AVX2.
  JobTrees ao_trees, build_trees;
  build_trees.writes_mesh = false;
  ao_trees.qbvh_wide8 = build_trees.qbvh_wide8 = info_trees.qbvh_wide8 = default_isa() == Isa::avx2 ? 1 : 0;
  const std::vector<Command> commands{
      {"ao", ao_trees, {"ao", "MESH", "-o", "ao.vtp", "--samples", "1", "--quiet", "--threads", threads}},
      {"build", build_trees, {"build", "MESH", "-o", "t.qbvh", "--quiet", "--threads", threads}},
      {"info", info_trees, {"info", "MESH", "--threads", threads}}};
  auto run = [&](const Command& c, const std::string& mesh) {
    std::vector<std::string> args = c.args;
    std::replace(args.begin(), args.end(), std::string("MESH"), mesh);
    return run_limited(args, dir.path(), 0);
  };
  std::printf("| mesh | triangles | command | phase | estimate resident | peak RSS | estimate / peak | peak RSS above a "
              "small run | estimate / that | estimate address space | peak VmSize above a small run | peak VmData above it | estimate / VmData |\n");
  std::stringstream ss(list);
  std::string mesh;
  while (std::getline(ss, mesh, ':')) {
    mesh = std::filesystem::absolute(mesh).string();
    MeshCounts counts;
    (void)io::read_mesh(mesh, [&](const MeshCounts& c) { counts = c; });
    for (const Command& c : commands) {
      const MemoryEstimate e = estimate_job_memory(counts, c.trees, unsigned(std::stoul(threads)));
      const LimitedRun small = run(c, data_file("torus.off").string());
      const LimitedRun r = run(c, mesh);
      ASSERT_EQ(r.status, 0) << r.err;
      const double above = double(r.peak_kib - small.peak_kib) * 1024;
      const double peak = double(r.peak_kib) * 1024, vm = double(r.peak_vm_kib - small.peak_vm_kib) * 1024,
                   data = double(r.peak_data_kib - small.peak_data_kib) * 1024;
      std::printf("| %s | %llu | %s | %s | %.0f MB | %.0f MB | %.2f | %.0f MB | %.2f | %.0f MB | %.0f MB | %.0f MB | %.2f |\n",
                  std::filesystem::path(mesh).filename().c_str(), (unsigned long long)counts.triangles(), c.name,
                  e.peak_phase.c_str(), double(e.resident) / 1e6, peak / 1e6, double(e.resident) / peak, above / 1e6,
                  double(e.resident) / above,
                  double(e.virtual_bytes) / 1e6, vm / 1e6, data / 1e6, double(e.virtual_bytes) / data);
      std::fflush(stdout);
    }
  }
}

/// The torus of data/: 2048 vertices, 2048 quads (8192 corners), 4096 triangles, no normals.
constexpr std::uint64_t kTorusMeshBytes = 2048 * 12 + 4096 * 12 + 4096 * 4 + 2049 * 4 + 8192 * 4;

TEST(CliBytesPerTriangle, InfoReportsTheMeshsBytesAndBothTreesBytesPerTriangleWithTheMesh) {
  const RunResult r = run_quadvis({"info", data_file("torus.off").string(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["mesh_bytes"].get<std::uint64_t>(), kTorusMeshBytes);
  for (const char* tree : {"qbvh", "bvh2"}) {
    const auto& s = j["bvh"][tree];
    // The nodes it holds (a quad-BVH built on avx2 holds its 8-wide nodes instead of its 4-wide).
    const double nodes = double(s["holds_nodes"].get<bool>() ? s["node_bytes"].get<std::uint64_t>() : 0) +
                         double(s["wide8_node_bytes"].get<std::uint64_t>());
    const double tree_only = nodes + double(s["triangle_bytes"].get<std::uint64_t>());
    EXPECT_DOUBLE_EQ(s["bytes_per_triangle_with_mesh"].get<double>(), (tree_only + double(kTorusMeshBytes)) / 4096.0) << tree;
    EXPECT_GT(s["bytes_per_triangle_with_mesh"].get<double>(), s["bytes_per_triangle"].get<double>() + 30) << tree;
  }
  const RunResult text = run_quadvis({"info", data_file("torus.off").string()});
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("  mesh bytes                    131076        131076\n"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("\n  B/tri with mesh       "), std::string::npos) << text.out;
  // On avx2 the quad-BVH also holds its 8-wide nodes, and says so.
  EXPECT_EQ(text.out.find("\n  8-wide node bytes     ") != std::string::npos, default_isa() == Isa::avx2) << text.out;
  EXPECT_NE(text.out.find("with mesh: those and the\n   mesh's positions, triangles"), std::string::npos) << text.out;
}

TEST(CliBytesPerTriangle, BenchReportsEveryTracersBytesPerTriangleWithTheMeshInItsJsonAndTable) {
  TempDir dir;
  const RunResult r = run_quadvis({"bench", data_file("torus.off").string(), "--samples", "4", "--max-rays", "2000",
                                   "--repeat", "1", "--backends", "qbvh,bvh2,embree", "--json", (dir / "b.json").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream in(dir / "b.json");
  const auto j = nlohmann::json::parse(in);
  const auto& m = j["meshes"][0];
  EXPECT_EQ(m["mesh_bytes"].get<std::uint64_t>(), kTorusMeshBytes);
  EXPECT_DOUBLE_EQ(m["mesh_bytes_per_triangle"].get<double>(), double(kTorusMeshBytes) / 4096.0);
  for (const auto& b : m["backends"]) {
    // Every tracer's own bytes (for Embree: its memory monitor's) and the mesh's, per mesh triangle.
    const double with_mesh = b["bytes_per_triangle_with_mesh"].get<double>();
    EXPECT_GT(with_mesh, b["bytes_per_triangle"].get<double>() + 30) << b["name"];
    if (b["name"].get<std::string>().rfind("embree", 0) == 0) {
      EXPECT_DOUBLE_EQ(with_mesh, b["bytes_per_triangle"].get<double>() + double(kTorusMeshBytes) / 4096.0);
    }
  }
  EXPECT_NE(r.out.find("B/tri    +mesh"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("+mesh: that and the mesh's arrays, 32.0 B/tri here"), std::string::npos) << r.out;
}

/// A closed tetrahedron, every coordinate multiplied by `scale`.
std::string tetra_off(const char* one) {
  return std::string("OFF\n4 4 0\n0 0 0\n") + one + " 0 0\n0 " + one + " 0\n0 0 " + one +
         "\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
}

TEST(CliScale, BenchAndRenderRefuseCoordinatesBeyondTenToTheEleven) {
  TempDir dir;
  dir.write("huge.off", tetra_off("1e30"));
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"bench", "huge.off", "--backends", "qbvh", "--repeat", "1", "--quiet"},
        std::vector<std::string>{"render", "huge.off", "-o", "huge.png", "--width", "32", "--height", "24"}}) {
    const RunResult r = run_quadvis(args, dir.path());
    EXPECT_EQ(r.status, 2) << args[0] << ": " << r.err;
    EXPECT_EQ(r.err.rfind("quadvis: error: huge.off: vertex 1 has coordinate 1e+30, beyond +-1e+11: quadvis traces in "
                          "32-bit floats",
                          0),
              0u)
        << args[0] << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(dir.files(), std::vector<std::string>{"huge.off"}) << args[0];
  }
}

TEST(CliScale, RenderRefusesAResultWhoseSurfaceIsBeyondTenToTheEleven) {
  TempDir dir;
  io::PolyData data;
  data.points = {{0, 0, 0}, {1e30f, 0, 0}, {0, 1e30f, 0}, {0, 0, 1e30f}};
  data.polys.add({0, 2, 1});
  data.polys.add({0, 1, 3});
  data.polys.add({0, 3, 2});
  data.polys.add({1, 2, 3});
  data.point_data.push_back({"AmbientOcclusion", 1, std::vector<float>{1, 1, 1, 1}});
  io::write_vtp(dir / "huge.vtp", data);
  const RunResult r = run_quadvis({"render", "huge.vtp", "-o", "huge.png", "--width", "32", "--height", "24"}, dir.path());
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_EQ(r.err.rfind("quadvis: error: huge.vtp: vertex 1 has coordinate 1e+30, beyond +-1e+11", 0), 0u) << r.err;
  EXPECT_EQ(dir.files(), std::vector<std::string>{"huge.vtp"});
}

TEST(CliScale, BenchAndRenderRefuseAMeshLessThanTenToTheMinusTwelveAcross) {
  TempDir dir;
  dir.write("tiny.off", tetra_off("1e-30"));
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"bench", "tiny.off", "--backends", "qbvh", "--repeat", "1", "--quiet"},
        std::vector<std::string>{"render", "tiny.off", "-o", "tiny.png", "--width", "32", "--height", "24"}}) {
    const RunResult r = run_quadvis(args, dir.path());
    EXPECT_EQ(r.status, 2) << args[0] << ": " << r.err;
    EXPECT_EQ(r.err.rfind("quadvis: error: tiny.off: the mesh is only 1.73205e-30 across (its bounding-box diagonal); "
                          "below 1e-12",
                          0),
              0u)
        << args[0] << ": " << r.err;
    EXPECT_EQ(dir.files(), std::vector<std::string>{"tiny.off"}) << args[0];
  }
}

}  // namespace
}  // namespace quadvis::test
