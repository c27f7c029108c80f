// Distributed runs (tools/quadvis/distributed.hpp): `mpirun -n 2` and `-n 3` of ao, los (pairs and
// all pairs) and visibility write the very bytes the same command writes in one process, with
// the tree built by every rank or loaded with --bvh; a bad input, or a failure on one rank
// only, gives one message and the exit status, and writes nothing.
#include "support/run.hpp"

#include <quadvis/io.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <bit>
#include <cmath>
#include <random>
#include <string>
#include <variant>
#include <vector>

namespace quadvis {
namespace {

using test::data_file;
using test::read_file;
using test::RunResult;
using test::TempDir;

/// `quadvis args` under mpirun with `ranks` processes (more than the cores: --oversubscribe).
RunResult run_ranks(int ranks, const std::vector<std::string>& args) {
  test::RunOptions o;
  o.launcher = {QUADVIS_MPIEXEC, "--oversubscribe"};
  if (::geteuid() == 0) o.launcher.push_back("--allow-run-as-root");
  o.launcher.insert(o.launcher.end(), {"-n", std::to_string(ranks)});
  return test::run_quadvis(args, o);
}

/// Open MPI's multiple-program form: rank 0 runs `first`, rank 1 `second`.
RunResult run_two_programs(const std::vector<std::string>& first, const std::vector<std::string>& second) {
  test::RunOptions o;
  o.launcher = {QUADVIS_MPIEXEC, "--oversubscribe"};
  if (::geteuid() == 0) o.launcher.push_back("--allow-run-as-root");
  o.launcher.insert(o.launcher.end(), {"-n", "1"});
  std::vector<std::string> args = first;
  args.insert(args.end(), {":", "-n", "1", QUADVIS_BINARY});
  args.insert(args.end(), second.begin(), second.end());
  return test::run_quadvis(args, o);
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

/// Runs `args` (whose output names contain "@") in one process and with 2 and 3 ranks, each
/// writing its own files ("@" → one, two, three), and expects every output byte-identical.
void expect_same_bytes(const TempDir& dir, const std::vector<std::string>& args, const std::vector<std::string>& outputs) {
  const auto with = [&](const std::string& tag) {
    std::vector<std::string> a = args;
    for (std::string& s : a)
      if (const auto at = s.find('@'); at != std::string::npos) s = (dir / s.replace(at, 1, tag)).string();
    return a;
  };
  const RunResult one = test::run_quadvis(with("one"));
  ASSERT_EQ(one.status, 0) << one.err;
  for (const int ranks : {2, 3}) {
    const std::string tag = ranks == 2 ? "two" : "three";
    const RunResult r = run_ranks(ranks, with(tag));
    ASSERT_EQ(r.status, 0) << r.err;
    for (std::string name : outputs) {
      std::string other = name;
      const std::string a = read_file(dir / name.replace(name.find('@'), 1, "one"));
      const std::string b = read_file(dir / other.replace(other.find('@'), 1, tag));
      ASSERT_FALSE(a.empty()) << name;
      EXPECT_TRUE(a == b) << other << " differs from " << name << " (" << ranks << " ranks)";
    }
  }
}

std::string point(std::mt19937& rng, float lo, float hi, float zlo, float zhi) {
  std::uniform_real_distribution<float> xy(lo, hi), z(zlo, zhi);
  return std::to_string(xy(rng)) + "," + std::to_string(xy(rng)) + "," + std::to_string(z(rng));
}

// data/city_block.off: boxes on a ground plane, [0,10]² × [0,5].
TEST(MpiRun, AoIsByteIdenticalToOneProcess) {
  const TempDir dir;
  const std::string mesh = data_file("city_block.off").string();
  expect_same_bytes(dir, {"ao", mesh, "-o", "@.vtp", "--samples", "32", "--bent-normals", "--quiet"}, {"@.vtp"});
  expect_same_bytes(dir, {"ao", mesh, "-o", "@.csv", "--samples", "16", "--per-face", "--bent-normals", "--quiet"},
                    {"@.csv"});
  expect_same_bytes(dir, {"ao", mesh, "-o", "@.ply", "--samples", "16", "--quiet"}, {"@.ply"});
}

TEST(MpiRun, LosPairsAreByteIdenticalToOneProcess) {
  const TempDir dir;
  std::mt19937 rng(7);
  std::string pairs = "x0,y0,z0,x1,y1,z1\n";
  // Between the streets and over the roofs: about half are blocked.
  for (int i = 0; i < 3000; ++i) pairs += point(rng, -1, 11, 0.1f, 6) + "," + point(rng, -1, 11, 0.1f, 6) + "\n";
  const std::string p = dir.write("pairs.csv", pairs).string();
  const std::string mesh = data_file("city_block.off").string();
  expect_same_bytes(dir, {"los", mesh, "--pairs", p, "-o", "@.csv", "--quiet"}, {"@.csv"});
  expect_same_bytes(dir, {"los", mesh, "--pairs", p, "-o", "@.vtp", "--quiet"}, {"@.vtp", "@_hits.vtp"});
  const std::string csv = read_file(dir / "one.csv");
  EXPECT_GT(count_of(csv, ",0,"), 500u) << "the test needs blocked segments";
}

TEST(MpiRun, LosAllPairsAreByteIdenticalToOneProcess) {
  const TempDir dir;
  std::mt19937 rng(11);
  std::string from = "x,y,z\n", to = "x,y,z\n";
  for (int i = 0; i < 100; ++i) from += point(rng, -1, 11, 0.2f, 6) + "\n";
  for (int i = 0; i < 40; ++i) to += point(rng, -1, 11, 0.2f, 6) + "\n";
  const std::string a = dir.write("from.csv", from).string(), b = dir.write("to.csv", to).string();
  const std::string mesh = data_file("city_block.off").string();
  expect_same_bytes(dir, {"los", mesh, "--from", a, "--to", b, "-o", "@.vtp", "--quiet"}, {"@.vtp"});
  expect_same_bytes(dir, {"los", mesh, "--from", a, "--to", b, "-o", "@.csv", "--quiet"}, {"@.csv"});
}

TEST(MpiRun, VisibilityIsByteIdenticalToOneProcess) {
  const TempDir dir;
  std::mt19937 rng(5);
  std::string few = "x,y,z\n", many = "x,y,z\n";
  for (int i = 0; i < 6; ++i) few += point(rng, -2, 12, 1, 8) + "\n";
  for (int i = 0; i < 70; ++i) many += point(rng, -2, 12, 1, 8) + "\n";  // > 64: counts only
  const std::string mesh = data_file("city_block.off").string();
  const std::string f = dir.write("few.csv", few).string(), m = dir.write("many.csv", many).string();
  expect_same_bytes(dir, {"visibility", mesh, "--viewpoints", f, "-o", "@.vtp", "--quiet"}, {"@.vtp", "@_viewpoints.vtp"});
  expect_same_bytes(dir, {"visibility", mesh, "--viewpoints", m, "-o", "@m.vtp", "--quiet"},
                    {"@m.vtp", "@m_viewpoints.vtp"});
}

const io::DataArray& array_of(const io::PolyData& d, const std::string& name, bool cells = false) {
  for (const io::DataArray& a : cells ? d.cell_data : d.point_data)
    if (a.name == name) return a;
  throw std::runtime_error("no array " + name);
}

/// The bit pattern of tuple component `i` of `a`, whatever its type.
std::uint32_t bits_at(const io::DataArray& a, std::size_t i) {
  return std::visit(
      [&](const auto& v) -> std::uint32_t {
        using T = typename std::decay_t<decltype(v)>::value_type;
        if constexpr (sizeof(T) == 4) return std::bit_cast<std::uint32_t>(v[i]);
        else return std::uint32_t(v[i]);
      },
      a.values);
}

/// `pvtp` (BASE.pvtp, BASE_<k>.vtp for k < ranks) against the single-process file `whole`: the
/// index names every piece and declares `arrays`; each piece's values of `arrays` at its VertexId
/// are the whole's, bit for bit, its points and polygons too; every polygon is in exactly one
/// piece, every vertex in at least one.
void expect_pieces_match(const TempDir& dir, const std::string& whole_file, const std::string& base, int ranks,
                         const std::vector<std::string>& arrays) {
  const std::string index = read_file(dir / (base + ".pvtp"));
  EXPECT_NE(index.find("<VTKFile type=\"PPolyData\""), std::string::npos);
  const io::PolyData whole = io::read_vtp(dir / whole_file);
  std::vector<int> vertex_seen(whole.points.size(), 0), polygon_seen(whole.polys.size(), 0);
  for (int k = 0; k < ranks; ++k) {
    const std::string name = base + "_" + std::to_string(k) + ".vtp";
    EXPECT_NE(index.find("<Piece Source=\"" + name + "\"/>"), std::string::npos) << name;
    const io::PolyData piece = io::read_vtp(dir / name);
    const auto& ids = std::get<std::vector<std::int32_t>>(array_of(piece, "VertexId").values);
    const auto& polys = std::get<std::vector<std::int32_t>>(array_of(piece, "PolygonId", true).values);
    ASSERT_EQ(ids.size(), piece.points.size());
    for (const std::string& a_name : arrays) {
      EXPECT_NE(index.find("Name=\"" + a_name + "\""), std::string::npos) << a_name;
      const io::DataArray& a = array_of(piece, a_name);
      const io::DataArray& w = array_of(whole, a_name);
      ASSERT_EQ(a.components, w.components);
      const std::size_t c = std::size_t(a.components);
      for (std::size_t i = 0; i < ids.size(); ++i)
        for (std::size_t j = 0; j < c; ++j)
          ASSERT_EQ(bits_at(a, i * c + j), bits_at(w, std::size_t(ids[i]) * c + j))
              << a_name << " of vertex " << ids[i] << " in piece " << k;
    }
    for (std::size_t i = 0; i < ids.size(); ++i) {
      ++vertex_seen[std::size_t(ids[i])];
      EXPECT_EQ(piece.points[i], whole.points[std::size_t(ids[i])]);
    }
    for (std::size_t c = 0; c < polys.size(); ++c) {
      ++polygon_seen[std::size_t(polys[c])];
      const std::size_t wc = std::size_t(polys[c]);
      ASSERT_EQ(piece.polys.offsets[c + 1] - piece.polys.offsets[c], whole.polys.offsets[wc + 1] - whole.polys.offsets[wc]);
      for (std::uint32_t j = 0; j < piece.polys.offsets[c + 1] - piece.polys.offsets[c]; ++j)
        EXPECT_EQ(std::uint32_t(ids[piece.polys.indices[piece.polys.offsets[c] + j]]), whole.polys.indices[whole.polys.offsets[wc] + j]);
    }
  }
  for (std::size_t v = 0; v < vertex_seen.size(); ++v) ASSERT_GE(vertex_seen[v], 1) << "vertex " << v;
  for (std::size_t c = 0; c < polygon_seen.size(); ++c) ASSERT_EQ(polygon_seen[c], 1) << "polygon " << c;
}

TEST(MpiRun, AoPvtpPiecesHoldTheValuesOfTheSingleFile) {
  // -o OUT.pvtp: one piece per rank (OUT_<rank>.vtp) and the index.
  const TempDir dir;
  const std::string mesh = data_file("city_block.off").string();
  const std::vector<std::string> opts{"--samples", "16", "--bent-normals", "--quiet"};
  std::vector<std::string> one{"ao", mesh, "-o", (dir / "one.vtp").string()}, three{"ao", mesh, "-o", (dir / "p.pvtp").string()};
  one.insert(one.end(), opts.begin(), opts.end());
  three.insert(three.end(), opts.begin(), opts.end());
  ASSERT_EQ(test::run_quadvis(one).status, 0);
  const RunResult r = run_ranks(3, three);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"one.vtp", "p.pvtp", "p_0.vtp", "p_1.vtp", "p_2.vtp"}));
  expect_pieces_match(dir, "one.vtp", "p", 3, {"AmbientOcclusion", "Normals", "BentNormal"});
}

TEST(MpiRun, VisibilityPvtpPiecesHoldTheValuesOfTheSingleFile) {
  const TempDir dir;
  const std::string mesh = data_file("city_block.off").string();
  const std::string vp = dir.write("vp.csv", "x,y,z\n1,1,7\n9,9,7\n5,-3,2\n").string();
  ASSERT_EQ(test::run_quadvis({"visibility", mesh, "--viewpoints", vp, "-o", (dir / "one.vtp").string(), "--quiet"}).status, 0);
  const RunResult r = run_ranks(2, {"visibility", mesh, "--viewpoints", vp, "-o", (dir / "p.pvtp").string(), "--quiet"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"one.vtp", "one_viewpoints.vtp", "p.pvtp", "p_0.vtp", "p_1.vtp",
                                                   "p_viewpoints.vtp", "vp.csv"}));
  expect_pieces_match(dir, "one.vtp", "p", 2, {"ViewCount", "Normals", "Visible_0", "Visible_1", "Visible_2"});
  EXPECT_TRUE(read_file(dir / "one_viewpoints.vtp") == read_file(dir / "p_viewpoints.vtp"));
}

TEST(MpiRun, SavedTreeOnEveryRankGivesTheSameBytes) {
  const TempDir dir;
  const std::string mesh = data_file("torus.off").string(), tree = (dir / "torus.qbvh").string();
  ASSERT_EQ(test::run_quadvis({"build", mesh, "-o", tree}).status, 0);
  expect_same_bytes(dir, {"ao", mesh, "--bvh", tree, "-o", "@.vtp", "--samples", "32", "--quiet"}, {"@.vtp"});
}

TEST(MpiRun, JsonIsRankZerosAndSaysHowManyRanks) {
  const TempDir dir;
  const RunResult r = run_ranks(2, {"ao", data_file("torus.off").string(), "-o", (dir / "t.vtp").string(),
                                    "--samples", "8", "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // one JSON object: rank 0's only
  EXPECT_EQ(j.at("ranks"), 2);
  EXPECT_GT(j.at("build_seconds").get<double>(), 0.0);
  EXPECT_EQ(j.at("rays").get<std::uint64_t>(), j.at("points").get<std::uint64_t>() * 8u);
  // Every rank's share of the work: the points add up, each rank took chunks.
  const nlohmann::json& work = j.at("ranks_work");
  ASSERT_EQ(work.size(), 2u);
  std::uint64_t items = 0;
  for (std::size_t r = 0; r < 2; ++r) {
    EXPECT_EQ(work[r].at("rank"), r);
    EXPECT_GE(work[r].at("busy_seconds").get<double>(), 0.0);
    items += work[r].at("items").get<std::uint64_t>();
  }
  EXPECT_EQ(items, j.at("points").get<std::uint64_t>());
  EXPECT_EQ(work[0].at("chunks").get<std::uint64_t>() + work[1].at("chunks").get<std::uint64_t>(), 32u);
}

TEST(MpiRun, BadInputGivesOneMessageAndTheExitStatus) {
  const TempDir dir;
  const std::string out = (dir / "x.vtp").string();
  const RunResult missing = run_ranks(3, {"ao", (dir / "missing.off").string(), "-o", out});
  EXPECT_EQ(missing.status, 2);
  EXPECT_EQ(count_of(missing.err, "quadvis: error: " + (dir / "missing.off").string() + ": no such file"), 1u)
      << missing.err;
  const RunResult samples = run_ranks(2, {"ao", data_file("torus.off").string(), "-o", out, "--samples", "0"});
  EXPECT_EQ(samples.status, 2);
  EXPECT_EQ(count_of(samples.err, "quadvis: error: --samples must be at least 1, got 0"), 1u) << samples.err;
  const RunResult parse = run_ranks(2, {"ao", data_file("torus.off").string(), "-o", out, "--no-such-option"});
  EXPECT_EQ(parse.status, 2);
  EXPECT_EQ(count_of(parse.err, "quadvis: error:"), 1u) << parse.err;
  EXPECT_TRUE(dir.files().empty());
}

TEST(MpiRun, StreamedOutputsAreRefusedWithTheReason) {
  const TempDir dir;
  const std::string mesh = data_file("city_block.off").string();
  const std::string pts = dir.write("p.csv", "x,y,z\n1,1,6\n9,9,6\n").string();
  const RunResult mask = run_ranks(2, {"visibility", mesh, "--viewpoints", pts, "-o", (dir / "v.vtp").string(),
                                       "--mask", (dir / "m.csv").string()});
  EXPECT_EQ(mask.status, 2);
  EXPECT_EQ(count_of(mask.err, "quadvis: error: --mask is written vertex by vertex by one process, in bounded "
                               "memory: run it without mpirun"), 1u) << mask.err;
  const RunResult matrix = run_ranks(2, {"los", mesh, "--from", pts, "--to", pts, "-o", (dir / "a.csv").string(),
                                         "--matrix", (dir / "m.csv").string()});
  EXPECT_EQ(matrix.status, 2);
  EXPECT_EQ(count_of(matrix.err, "quadvis: error: --matrix is written row by row by one process, in bounded "
                                 "memory: run it without mpirun"), 1u) << matrix.err;
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"p.csv"}));
}

TEST(MpiRun, AFailureOnOneRankStopsEveryRankWithItsMessage) {
  // Rank 1 cannot read its mesh; rank 0 can, builds the tree and would wait for rank 1 forever
  // if the failure were not shared. Rank 1's message is the only one, the run exits 2, no output.
  const TempDir dir;
  const std::string out = (dir / "x.vtp").string(), missing = (dir / "gone.off").string();
  const RunResult r = run_two_programs({"ao", data_file("torus.off").string(), "-o", out, "--samples", "8"},
                                       {"ao", missing, "-o", out, "--samples", "8"});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(count_of(r.err, "quadvis: error: " + missing + ": no such file"), 1u) << r.err;
  EXPECT_EQ(count_of(r.err, "quadvis: error:"), 1u) << r.err;
  EXPECT_TRUE(dir.files().empty());
}

}  // namespace
}  // namespace quadvis
