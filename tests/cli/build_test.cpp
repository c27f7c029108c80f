// `quadvis build` and `--bvh` end to end: the real binary builds and saves a tree, every query
// command given the file answers with the same bytes as when it builds the tree itself, and a
// file that is damaged, of another format version or built for another mesh is refused with exit
// status 2 and one line naming it, before anything is written.
#include "bvh/qbvh_impl.hpp"  // XxHash64, to forge a file with correct checksums
#include "support/run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace quadvis::test {
namespace {

namespace fs = std::filesystem;

const std::string& city() {
  static const std::string path = data_file("city_block.off").string();
  return path;
}

RunResult run_ok(const std::vector<std::string>& args, const fs::path& cwd) {
  RunResult r = run_quadvis(args, cwd);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  return r;
}

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), std::streamsize(bytes.size()));
}

/// Exit status 2, one line "quadvis: error: <file>: ...<part>...", and the folder unchanged.
void expect_refused(const std::vector<std::string>& args, const TempDir& dir, const std::string& file,
                    const std::string& part) {
  const std::vector<std::string> before = dir.files();
  const RunResult r = run_quadvis(args, dir.path());
  SCOPED_TRACE(args.front() + " " + part);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_EQ(r.err.rfind("quadvis: error: " + file + ": ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(dir.files(), before) << "an output was written";
}

/// Every query command, on `mesh` with `--bvh bvh`, writing into the folder (files as below).
std::vector<std::vector<std::string>> query_commands(const std::string& mesh, const std::string& bvh) {
  return {
      {"ao", mesh, "--bvh", bvh, "-o", "ao.vtp", "--samples", "8", "--quiet"},
      {"los", mesh, "--bvh", bvh, "--pairs", "pairs.csv", "-o", "los.csv", "--quiet"},
      {"visibility", mesh, "--bvh", bvh, "--viewpoints", "views.csv", "-o", "vis.vtp", "--quiet"},
      {"check", mesh, "--bvh", bvh, "--rays", "2000", "--quiet"},
      {"render", mesh, "--bvh", bvh, "-o", "img.png", "--width", "64", "--height", "48", "--quiet"},
      {"info", mesh, "--bvh", bvh},
  };
}

void write_query_inputs(const TempDir& dir) {
  dir.write("pairs.csv", "x0,y0,z0,x1,y1,z1\n-1,-1,5,11,11,0.5\n5,5,20,5,5,-1\n0.5,0.5,0.2,9.5,9.5,0.2\n");
  dir.write("views.csv", "x,y,z\n5,5,30\n-5,-5,3\n5,5,0.3\n");
}

// ------------------------------------------------------------------------------ build

TEST(CliBuild, WritesTheSameBytesForAnyThreadCountAndInfoReadsIt) {
  TempDir dir;
  const RunResult one = run_ok({"build", city(), "-o", "one.qbvh", "--threads", "1"}, dir.path());
  EXPECT_NE(one.out.find("written to one.qbvh"), std::string::npos) << one.out;
  const RunResult two = run_ok({"build", city(), "-o", "two.qbvh", "--threads", "2", "--json"}, dir.path());
  EXPECT_TRUE(read_file(dir / "one.qbvh") == read_file(dir / "two.qbvh"));
  const auto j = nlohmann::json::parse(two.out);
  EXPECT_EQ(j["format_version"], 1);
  EXPECT_EQ(j["triangles"], 12672);
  EXPECT_EQ(j["file_bytes"], fs::file_size(dir / "two.qbvh"));
  EXPECT_EQ(j["file_bytes"].get<std::size_t>(), 128 + j["node_bytes"].get<std::size_t>() + j["triangle_bytes"].get<std::size_t>());
  EXPECT_EQ(run_ok({"build", city(), "-o", "q.qbvh", "--quiet"}, dir.path()).out, "");
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"one.qbvh", "q.qbvh", "two.qbvh"}));

  // info on the file alone: its header and tree, equal to the tree info builds from the mesh.
  const auto file_info = nlohmann::json::parse(run_ok({"info", "one.qbvh", "--json"}, dir.path()).out);
  EXPECT_EQ(file_info["format_version"], 1);
  EXPECT_EQ(file_info["mesh"]["triangles"], 12672);
  EXPECT_EQ(file_info["mesh"]["vertices"], 6417);
  EXPECT_EQ(file_info["mapped"], true);
  const auto mesh_info = nlohmann::json::parse(run_ok({"info", city(), "--json"}, dir.path()).out);
  const auto loaded_info = nlohmann::json::parse(run_ok({"info", city(), "--bvh", "one.qbvh", "--json"}, dir.path()).out);
  for (const char* key : {"triangles", "inner_nodes", "leaves", "max_leaf_depth", "mean_leaf_depth", "sah_cost",
                          "node_bytes", "triangle_bytes"}) {
    EXPECT_EQ(file_info["qbvh"][key], mesh_info["bvh"]["qbvh"][key]) << key;
    EXPECT_EQ(loaded_info["bvh"]["qbvh"][key], mesh_info["bvh"]["qbvh"][key]) << key;
  }
  EXPECT_EQ(loaded_info["bvh"]["qbvh"]["build_ms"], 0.0);
  EXPECT_EQ(loaded_info["bvh_file"], "one.qbvh");
  const RunResult text = run_ok({"info", "one.qbvh"}, dir.path());
  for (const char* word : {"format version 1", "12672 triangles", "6417 vertices", "inner nodes", "bytes per triangle"})
    EXPECT_NE(text.out.find(word), std::string::npos) << word << " in " << text.out;
}

TEST(CliBuild, BadArgumentsExitTwoBeforeAnyWork) {
  TempDir dir;
  dir.write("old.qbvh", "old\n");
  expect_refused({"build", city(), "-o", "out.vtp"}, dir, "out.vtp", "a saved BVH is written to a .qbvh file");
  expect_refused({"build", city(), "-o", "missing/out.qbvh"}, dir, "missing/out.qbvh", "output folder does not exist");
  expect_refused({"build", "nothing.off", "-o", "out.qbvh"}, dir, "nothing.off", "no such file");
  fs::create_directory(dir / "folder.qbvh");
  expect_refused({"build", city(), "-o", "folder.qbvh"}, dir, "folder.qbvh", "is a folder");
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"build", city()}, {"build", city(), "-o", "x.qbvh", "--threads", "0"}, {"build"}}) {
    const RunResult r = run_quadvis(args, dir.path());
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_EQ(r.err.rfind("quadvis: error: ", 0), 0u) << r.err;
  }
  EXPECT_EQ(read_file(dir / "old.qbvh"), "old\n");
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"folder.qbvh", "old.qbvh"}));
}

TEST(CliBuild, FullDiskFailsWithExitOneAndKeepsTheOldFile) {
  TempDir dir;
  dir.write("tree.qbvh", "old tree\n");
  // The city block's tree is about 700 kB.
  const RunResult r = run_quadvis({"build", city(), "-o", "tree.qbvh", "--quiet"},
                                  {.cwd = dir.path(), .file_size_limit = 64 * 1024});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_EQ(r.err.rfind("quadvis: error: tree.qbvh: cannot write the file", 0), 0u) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(dir.files(), std::vector<std::string>{"tree.qbvh"});
  EXPECT_EQ(read_file(dir / "tree.qbvh"), "old tree\n");
}

// ------------------------------------------------------------------------------ --bvh

TEST(CliBuild, EveryQueryCommandAnswersTheSameWithTheSavedTree) {
  TempDir dir;
  write_query_inputs(dir);
  run_ok({"build", city(), "-o", "city.qbvh", "--quiet"}, dir.path());
  const fs::path built = dir / "built", loaded = dir / "loaded";
  fs::create_directory(built);
  fs::create_directory(loaded);
  // The same commands with and without --bvh, each writing into its own folder.
  const auto both = [&](std::vector<std::string> args, const std::string& output) -> std::pair<RunResult, RunResult> {
    SCOPED_TRACE(args.front() + " " + output);
    std::vector<std::string> with = args;
    with.insert(with.begin() + 2, {"--bvh", (dir / "city.qbvh").string()});
    for (std::string& a : args) a = a == "IN/pairs.csv" || a == "IN/views.csv" ? (dir / a.substr(3)).string() : a;
    for (std::string& a : with) a = a == "IN/pairs.csv" || a == "IN/views.csv" ? (dir / a.substr(3)).string() : a;
    const RunResult a = run_ok(args, built);
    const RunResult b = run_ok(with, loaded);
    if (!output.empty()) {
      EXPECT_TRUE(fs::exists(built / output));
      EXPECT_TRUE(read_file(built / output) == read_file(loaded / output)) << output << " differs";
    }
    return {a, b};
  };
  both({"ao", city(), "-o", "ao.vtp", "--samples", "16", "--quiet"}, "ao.vtp");
  both({"ao", city(), "-o", "ao.csv", "--samples", "16", "--bent-normals", "--quiet"}, "ao.csv");
  both({"ao", city(), "-o", "face.csv", "--samples", "16", "--per-face", "--quiet"}, "face.csv");
  both({"los", city(), "--pairs", "IN/pairs.csv", "-o", "los.csv", "--quiet"}, "los.csv");
  both({"visibility", city(), "--viewpoints", "IN/views.csv", "-o", "vis.vtp", "--quiet"}, "vis.vtp");
  both({"render", city(), "-o", "img.png", "--width", "96", "--height", "64", "--quiet"}, "img.png");
  {
    const auto [a, b] = both({"check", city(), "--rays", "3000", "--json"}, "");
    const auto ja = nlohmann::json::parse(a.out);
    const auto jb = nlohmann::json::parse(b.out);
    for (const char* key : {"rays", "occlusion_agree", "closest_agree", "ties", "t_agree", "grazing", "genuine"})
      EXPECT_EQ(ja["total"][key], jb["total"][key]) << key;
    EXPECT_EQ(jb["total"]["genuine"], 0);
  }
  {
    // The JSON summaries say where the tree came from.
    const RunResult r = run_ok({"ao", city(), "--bvh", "city.qbvh", "-o", "ao2.csv", "--samples", "4", "--json"}, dir.path());
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["bvh_file"], "city.qbvh");
    EXPECT_EQ(j["build_seconds"], 0.0);
    EXPECT_GT(j["bvh_load_seconds"].get<double>(), 0.0);
  }
}

TEST(CliBuild, ATreeOfAnotherMeshIsRefusedByEveryCommand) {
  TempDir dir;
  write_query_inputs(dir);
  run_ok({"build", data_file("torus.off").string(), "-o", "torus.qbvh", "--quiet"}, dir.path());
  for (const auto& args : query_commands(city(), "torus.qbvh"))
    expect_refused(args, dir, "torus.qbvh",
                   "stale: built for another mesh (triangle count differs: the file's mesh had 4096, this one has 12672)");
}

TEST(CliBuild, DamagedFilesAreRefusedByEveryCommand) {
  TempDir dir;
  write_query_inputs(dir);
  run_ok({"build", city(), "-o", "city.qbvh", "--quiet"}, dir.path());
  const std::string good = read_file(dir / "city.qbvh");
  ASSERT_GT(good.size(), 100000u);

  write_bytes(dir / "cut.qbvh", good.substr(0, good.size() / 2));
  std::string flipped = good;
  flipped[good.size() / 3] = char(flipped[good.size() / 3] ^ 0x10);
  write_bytes(dir / "flipped.qbvh", flipped);
  std::string v2 = good;  // a later format version, its checksums correct
  const std::uint32_t two = 2;
  std::memcpy(v2.data() + 12, &two, 4);
  const std::uint64_t header_sum = bvh::XxHash64::of(v2.data(), 120);
  std::memcpy(v2.data() + 120, &header_sum, 8);
  write_bytes(dir / "v2.qbvh", v2);
  fs::copy_file(city(), dir / "mesh.qbvh");
  fs::create_directory(dir / "dir.qbvh");

  const std::vector<std::pair<std::string, std::string>> cases = {
      {"cut.qbvh", "truncated (expected " + std::to_string(good.size()) + " bytes, file has " +
                       std::to_string(good.size() / 2) + ")"},
      {"flipped.qbvh", "checksum mismatch in the nodes and triangle blocks (the file is corrupted)"},
      {"v2.qbvh", "unsupported .qbvh format version 2 (this quadvis reads version 1); rebuild it with `quadvis build`"},
      {"mesh.qbvh", "not a quadvis BVH file"},
      {"missing.qbvh", "no such file"},
      {"dir.qbvh", "is a directory"},
  };
  for (const auto& [file, message] : cases)
    for (const auto& args : query_commands(city(), file)) expect_refused(args, dir, file, message);
  // Refused before the mesh is read (an import can take minutes): with a mesh that cannot be
  // read either, the message names the .qbvh.
  dir.write("broken.off", "OFF\n3 1 0\n0 0 0\n");
  for (const auto& [file, message] : cases)
    for (const auto& args : query_commands("broken.off", file)) expect_refused(args, dir, file, message);
  // info on a damaged file alone.
  for (const auto& [file, message] : cases) expect_refused({"info", file}, dir, file, message);
}

}  // namespace
}  // namespace quadvis::test
