// End-to-end: `quadvis los` runs the binary; its outputs are read back (CSV as text, VTK through
// io::read_vtp) and checked number by number; bad input exits 2 with its message and writes nothing.
#include "los/cli_helpers.hpp"
#include "los/los_fixtures.hpp"
#include "support/run.hpp"

#include <quadvis/io.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <string>
#include <variant>
#include <vector>

namespace quadvis {
namespace {

namespace fs = std::filesystem;
using test::csv_rows;
using test::run_quadvis;
using test::slurp;
using test::TempDir;
using test::text_of;

const io::DataArray& array(const std::vector<io::DataArray>& arrays, const std::string& name) {
  for (const io::DataArray& a : arrays)
    if (a.name == name) return a;
  throw std::runtime_error("no array " + name);
}

template <class T>
const std::vector<T>& values(const std::vector<io::DataArray>& arrays, const std::string& name) {
  return std::get<std::vector<T>>(array(arrays, name).values);
}

/// Four segments against data/icosphere.off (unit sphere): through it along the x axis, beside it,
/// zero length, and from a vertex of the mesh straight out.
std::string sphere_pairs() {
  const Mesh mesh = io::read_mesh(test::data_file("icosphere.off"));
  const Vec3f v = mesh.positions[7], out = v * 3.0f;
  return "# id, from, to\nid,x0,y0,z0,x1,y1,z1\n10,-3,0,0,3,0,0\n20,-3,1.5,0,3,1.5,0\n30,0.5,0.5,0.5,0.5,0.5,0.5\n40," +
         text_of(v.x) + "," + text_of(v.y) + "," + text_of(v.z) + "," + text_of(out.x) + "," + text_of(out.y) + "," +
         text_of(out.z) + "\n";
}

TEST(LosCli, PairsCsvGivesOneRowPerSegmentWithTheHitOfBlockedOnes) {
  TempDir dir;
  dir.write("pairs.csv", sphere_pairs());
  const auto r = run_quadvis({"los", test::data_file("icosphere.off").string(), "--pairs", "pairs.csv", "-o", "out.csv"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("4 segments, 3 visible"), std::string::npos) << r.out;
  const auto rows = csv_rows(slurp(dir / "out.csv"));
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"id", "visible", "hit_distance", "hit_x", "hit_y", "hit_z", "triangle", "face"}));
  ASSERT_EQ(rows[1].size(), 8u);
  EXPECT_EQ(rows[1][0], "10");
  EXPECT_EQ(rows[1][1], "0");
  // The sphere's surface along -x: 2 from the start (the tessellation is within 0.002 inside it).
  EXPECT_NEAR(std::stod(rows[1][2]), 2.0, 2e-3);
  EXPECT_NEAR(std::stod(rows[1][3]), -1.0, 2e-3);
  EXPECT_EQ(std::stod(rows[1][4]), 0.0);
  EXPECT_EQ(std::stod(rows[1][5]), 0.0);
  EXPECT_LT(std::stoi(rows[1][6]), 5120);
  EXPECT_EQ(rows[1][6], rows[1][7]);  // a triangle mesh: face = triangle
  EXPECT_EQ(rows[2], (std::vector<std::string>{"20", "1", "", "", "", "", "", ""}));
  EXPECT_EQ(rows[3], (std::vector<std::string>{"30", "1", "", "", "", "", "", ""}));
  EXPECT_EQ(rows[4], (std::vector<std::string>{"40", "1", "", "", "", "", "", ""}));
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"out.csv", "pairs.csv"}));
}

TEST(LosCli, PairsVtpHasOneLineCellPerSegmentAndTheHitPointsBesideIt) {
  TempDir dir;
  dir.write("pairs.csv", sphere_pairs());
  const auto r = run_quadvis({"los", test::data_file("icosphere.off").string(), "--pairs", "pairs.csv", "-o", "out.vtp",
                              "--quiet"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "");
  const io::PolyData lines = io::read_vtp(dir / "out.vtp");
  ASSERT_EQ(lines.points.size(), 8u);
  ASSERT_EQ(lines.lines.size(), 4u);
  EXPECT_EQ(lines.verts.size(), 0u);
  EXPECT_EQ(lines.points[0], (Vec3f{-3, 0, 0}));
  EXPECT_EQ(lines.points[1], (Vec3f{3, 0, 0}));
  EXPECT_EQ(lines.lines.indices, (std::vector<std::uint32_t>{0, 1, 2, 3, 4, 5, 6, 7}));
  EXPECT_EQ(values<std::uint8_t>(lines.cell_data, "Visible"), (std::vector<std::uint8_t>{0, 1, 1, 1}));
  const auto& distance = values<float>(lines.cell_data, "HitDistance");
  ASSERT_EQ(distance.size(), 4u);
  EXPECT_NEAR(distance[0], 2.0f, 2e-3f);
  for (int k = 1; k < 4; ++k) EXPECT_TRUE(std::isnan(distance[k]));
  const auto& triangle = values<std::int32_t>(lines.cell_data, "HitTriangle");
  ASSERT_EQ(triangle.size(), 4u);
  EXPECT_GE(triangle[0], 0);
  EXPECT_EQ(triangle[1], -1);
  EXPECT_EQ(values<std::int32_t>(lines.cell_data, "HitFace"), triangle);

  const io::PolyData hits = io::read_vtp(dir / "out_hits.vtp");
  ASSERT_EQ(hits.points.size(), 1u);
  EXPECT_EQ(hits.verts.size(), 1u);
  EXPECT_NEAR(hits.points[0].x, -1.0f, 2e-3f);
  EXPECT_EQ(values<std::int32_t>(hits.point_data, "Segment"), (std::vector<std::int32_t>{0}));
  EXPECT_EQ(values<float>(hits.point_data, "HitDistance")[0], distance[0]);
  EXPECT_EQ(values<std::int32_t>(hits.point_data, "HitTriangle")[0], triangle[0]);
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"out.vtp", "out_hits.vtp", "pairs.csv"}));
}

TEST(LosCli, JsonSummaryCountsSegmentsTracedAndVisible) {
  TempDir dir;
  dir.write("pairs.csv", sphere_pairs());
  const auto r = run_quadvis({"los", test::data_file("icosphere.off").string(), "--pairs", "pairs.csv", "-o", "out.csv",
                              "--json", "--epsilon", "1e-5", "--threads", "1"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["segments"], 4);
  EXPECT_EQ(j["segments_traced"], 3);  // the zero-length one needs no ray
  EXPECT_EQ(j["rays"], 5);             // 1 for the one blocked in its first half, 2 a visible one
  EXPECT_EQ(j["visible"], 3);
  EXPECT_DOUBLE_EQ(j["visible_fraction"].get<double>(), 0.75);
  EXPECT_FLOAT_EQ(j["epsilon"].get<float>(), 1e-5f);
  EXPECT_EQ(j["threads"], 1);
  EXPECT_GE(j["seconds"].get<double>(), 0.0);
  EXPECT_GE(j["mrays_per_second"].get<double>(), 0.0);
}

TEST(LosCli, AllPairsCountsAndMatrixEqualThePairwiseAnswers) {
  TempDir dir;
  const std::vector<Vec3f> observers = test::random_points(30, {0, 0, 0.1f}, {10, 10, 8}, 31);
  const std::vector<Vec3f> targets = test::random_points(40, {0, 0, 0}, {10, 10, 5}, 32);
  dir.write("a.csv", test::points_csv(observers));
  // Targets with an id column, to see the ids come through.
  std::string b = "id,x,y,z\n", pairs = "x0,y0,z0,x1,y1,z1\n";
  for (std::size_t t = 0; t < targets.size(); ++t)
    b += std::to_string(100 + t) + "," + text_of(targets[t].x) + "," + text_of(targets[t].y) + "," + text_of(targets[t].z) + "\n";
  for (const Vec3f& o : observers)
    for (const Vec3f& t : targets)
      pairs += text_of(o.x) + "," + text_of(o.y) + "," + text_of(o.z) + "," + text_of(t.x) + "," + text_of(t.y) + "," +
               text_of(t.z) + "\n";
  dir.write("b.csv", b);
  dir.write("pairs.csv", pairs);
  const std::string mesh = test::data_file("city_block.off").string();
  const auto all = run_quadvis({"los", mesh, "--from", "a.csv", "--to", "b.csv", "-o", "counts.csv", "--matrix", "m.csv"}, dir.path());
  ASSERT_EQ(all.status, 0) << all.err;
  const auto each = run_quadvis({"los", mesh, "--pairs", "pairs.csv", "-o", "pairs_out.csv"}, dir.path());
  ASSERT_EQ(each.status, 0) << each.err;

  const auto answers = csv_rows(slurp(dir / "pairs_out.csv"));
  const auto matrix = csv_rows(slurp(dir / "m.csv"));
  const auto counts = csv_rows(slurp(dir / "counts.csv"));
  ASSERT_EQ(answers.size(), 1 + observers.size() * targets.size());
  ASSERT_EQ(matrix.size(), 1 + observers.size());
  ASSERT_EQ(counts.size(), 1 + observers.size() + targets.size());
  EXPECT_EQ(matrix[0][0], "observer");
  EXPECT_EQ(matrix[0][1], "target_100");
  EXPECT_EQ(matrix[0].back(), "target_139");
  EXPECT_EQ(counts[0], (std::vector<std::string>{"role", "id", "x", "y", "z", "sees", "seen_by"}));
  std::vector<int> seen_by(targets.size(), 0);
  int visible = 0;
  for (std::size_t o = 0; o < observers.size(); ++o) {
    ASSERT_EQ(matrix[1 + o].size(), 1 + targets.size());
    EXPECT_EQ(matrix[1 + o][0], std::to_string(o));
    int sees = 0;
    for (std::size_t t = 0; t < targets.size(); ++t) {
      const std::string& want = answers[1 + o * targets.size() + t][1];
      ASSERT_EQ(matrix[1 + o][1 + t], want) << o << "," << t;
      sees += want == "1";
      seen_by[t] += want == "1";
    }
    visible += sees;
    const auto& row = counts[1 + o];
    EXPECT_EQ(row[0], "observer");
    EXPECT_EQ(row[1], std::to_string(o));
    EXPECT_EQ(std::stof(row[2]), observers[o].x);
    EXPECT_EQ(row[5], std::to_string(sees));
    EXPECT_EQ(row[6], "");
  }
  for (std::size_t t = 0; t < targets.size(); ++t) {
    const auto& row = counts[1 + observers.size() + t];
    EXPECT_EQ(row[0], "target");
    EXPECT_EQ(row[1], std::to_string(100 + t));
    EXPECT_EQ(row[5], "");
    EXPECT_EQ(row[6], std::to_string(seen_by[t]));
  }
  EXPECT_GT(visible, 100);  // both answers are common in this scene
  EXPECT_LT(visible, 1100);

  const auto vtp = run_quadvis({"los", mesh, "--from", "a.csv", "--to", "b.csv", "-o", "counts.vtp", "--json"}, dir.path());
  ASSERT_EQ(vtp.status, 0) << vtp.err;
  const auto j = nlohmann::json::parse(vtp.out);
  EXPECT_EQ(j["segments"], 1200);
  EXPECT_EQ(j["visible"], visible);
  EXPECT_EQ(j["observers"], 30);
  EXPECT_EQ(j["targets"], 40);
  const io::PolyData data = io::read_vtp(dir / "counts.vtp");
  ASSERT_EQ(data.points.size(), 70u);
  EXPECT_EQ(data.verts.size(), 70u);
  EXPECT_EQ(data.points[30], targets[0]);
  const auto& role = values<std::uint8_t>(data.point_data, "Role");
  const auto& sees = values<std::int32_t>(data.point_data, "Sees");
  const auto& seen = values<std::int32_t>(data.point_data, "SeenBy");
  ASSERT_EQ(role.size(), 70u);
  for (std::size_t i = 0; i < 70; ++i) {
    EXPECT_EQ(role[i], i < 30 ? 0 : 1);
    if (i < 30) {
      EXPECT_EQ(std::to_string(sees[i]), counts[1 + i][5]);
      EXPECT_EQ(seen[i], -1);
    } else {
      EXPECT_EQ(sees[i], -1);
      EXPECT_EQ(seen[i], seen_by[i - 30]);
    }
  }
}

TEST(LosCli, SameBytesForOneAndTwoThreads) {
  TempDir dir;
  const std::vector<Vec3f> a = test::random_points(50, {-1, -1, 0.1f}, {11, 11, 7}, 41);
  const std::vector<Vec3f> b = test::random_points(60, {0, 0, 0}, {10, 10, 5}, 42);
  dir.write("a.csv", test::points_csv(a));
  dir.write("b.csv", test::points_csv(b));
  std::string pairs = "x0,y0,z0,x1,y1,z1\n";
  for (std::size_t i = 0; i < a.size(); ++i)
    pairs += text_of(a[i].x) + "," + text_of(a[i].y) + "," + text_of(a[i].z) + "," + text_of(b[i].x) + "," +
             text_of(b[i].y) + "," + text_of(b[i].z) + "\n";
  dir.write("p.csv", pairs);
  const std::string mesh = test::data_file("city_block.off").string();
  for (const char* threads : {"1", "2"}) {
    const std::string t = threads;
    ASSERT_EQ(run_quadvis({"los", mesh, "--pairs", "p.csv", "-o", "p" + t + ".csv", "--threads", t}, dir.path()).status, 0);
    ASSERT_EQ(run_quadvis({"los", mesh, "--pairs", "p.csv", "-o", "p" + t + ".vtp", "--threads", t}, dir.path()).status, 0);
    ASSERT_EQ(run_quadvis({"los", mesh, "--from", "a.csv", "--to", "b.csv", "-o", "c" + t + ".vtp", "--matrix",
                           "m" + t + ".csv", "--threads", t},
                          dir.path())
                  .status,
              0);
  }
  for (const char* name : {"p?.csv", "p?.vtp", "p?_hits.vtp", "c?.vtp", "m?.csv"}) {
    std::string one = name, two = name;
    one[one.find('?')] = '1';
    two[two.find('?')] = '2';
    const std::string x = slurp(dir / one);
    EXPECT_FALSE(x.empty()) << one;
    EXPECT_EQ(x, slurp(dir / two)) << one << " vs " << two;
  }
}

struct BadCase {
  std::string what;
  std::vector<std::string> args;  ///< after "los MESH"; files are in the temp folder
  std::string message;            ///< expected in stderr
};

TEST(LosCli, BadInputExitsTwoWithItsMessageAndWritesNothing) {
  TempDir dir;
  dir.write("good.csv", "x0,y0,z0,x1,y1,z1\n-3,0,0,3,0,0\n");
  dir.write("short.csv", "x0,y0,z0,x1,y1,z1\n-3,0,0,3,0,0\n# fine so far\n1,2,3,4,5\n");
  dir.write("word.csv", "x0,y0,z0,x1,y1,z1\n-3,0,0,3,0,abc\n");
  dir.write("nan.csv", "-3,0,0,3,0,0\n-3,0,nan,3,0,0\n");
  dir.write("empty.csv", "");
  dir.write("points.csv", "x,y,z\n0,0,3\n");
  dir.write("huge.csv", "-3e38,0,0,3e38,0,0\n");
  dir.write("h_hits.vtp", "x0,y0,z0,x1,y1,z1\n-3,0,0,3,0,0\n");  // a CSV input, whatever its name
  const std::string mesh = test::data_file("icosphere.off").string();
  const std::vector<BadCase> cases{
      {"wrong count", {"--pairs", "short.csv", "-o", "o.csv"}, "quadvis: error: short.csv:4: expected 6 numbers, got 5\n"},
      {"not a number", {"--pairs", "word.csv", "-o", "o.csv"}, "quadvis: error: word.csv:2: 'abc' is not a number\n"},
      {"NaN", {"--pairs", "nan.csv", "-o", "o.csv"}, "quadvis: error: nan.csv:2: non-finite value 'nan'\n"},
      {"empty file", {"--pairs", "empty.csv", "-o", "o.csv"}, "quadvis: error: empty.csv: no rows\n"},
      {"missing file", {"--pairs", "nope.csv", "-o", "o.csv"}, "quadvis: error: nope.csv: no such file\n"},
      {"overflowing segment", {"--pairs", "huge.csv", "-o", "o.csv"}, "quadvis: error: huge.csv:1: segment too long"},
      {"missing folder", {"--pairs", "good.csv", "-o", "no/o.csv"}, "quadvis: error: no/o.csv: output folder does not exist\n"},
      {"unknown extension", {"--pairs", "good.csv", "-o", "o.txt"}, "quadvis: error: o.txt: unknown output extension '.txt'"},
      {"output is the input", {"--pairs", "good.csv", "-o", "good.csv"}, "good.csv: is an input of this run"},
      // OUT_hits.vtp beside OUT.vtp is an output too: it must not overwrite an input either.
      {"hits file is the input", {"--pairs", "h_hits.vtp", "-o", "h.vtp"}, "h_hits.vtp: is an input of this run"},
      {"negative epsilon", {"--pairs", "good.csv", "-o", "o.csv", "--epsilon", "-1"},
       "quadvis: error: --epsilon must be a finite number >= 0, got -1\n"},
      {"zero threads", {"--pairs", "good.csv", "-o", "o.csv", "--threads", "0"}, "--threads"},
      {"no mode", {"-o", "o.csv"}, "quadvis: error: los needs --pairs P.csv, or --from A.csv and --to B.csv\n"},
      {"both modes", {"--pairs", "good.csv", "--from", "points.csv", "--to", "points.csv", "-o", "o.csv"}, "excludes"},
      {"--from without --to", {"--from", "points.csv", "-o", "o.csv"}, "requires"},
      {"--matrix without --from", {"--pairs", "good.csv", "--matrix", "m.csv", "-o", "o.csv"}, "requires"},
      {"matrix extension", {"--from", "points.csv", "--to", "points.csv", "-o", "o.csv", "--matrix", "m.txt"},
       "quadvis: error: m.txt: --matrix writes CSV; give it a .csv name\n"},
      {"matrix = output", {"--from", "points.csv", "--to", "points.csv", "-o", "o.csv", "--matrix", "o.csv"},
       "quadvis: error: o.csv: written twice by this run (also as o.csv)\n"},
      {"bad points", {"--from", "points.csv", "--to", "word.csv", "-o", "o.csv"}, "quadvis: error: word.csv:1: header has 6 names"},
  };
  const std::vector<std::string> before = dir.files();
  for (const BadCase& c : cases) {
    std::vector<std::string> args{"los", mesh};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const auto r = run_quadvis(args, dir.path());
    EXPECT_EQ(r.status, 2) << c.what << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.what << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.what << ": one line, got " << r.err;
    EXPECT_EQ(r.out, "") << c.what;
    EXPECT_EQ(dir.files(), before) << c.what << ": something was written";
  }
  const auto missing_mesh = run_quadvis({"los", "nope.off", "--pairs", "good.csv", "-o", "o.csv"}, dir.path());
  EXPECT_EQ(missing_mesh.status, 2);
  EXPECT_NE(missing_mesh.err.find("nope.off"), std::string::npos) << missing_mesh.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "o.csv"));
}

TEST(LosCli, AllPairsStreamsInBoundedMemory) {
  // 10,000 observers × 6,000 targets = 60 million pairs. Holding them would take 60 MB as bytes,
  // 2.4 GB as rays: the run must stay within 24 MB of a 10 × 10 run's peak. The observers and
  // targets are far from the small mesh, so most rays leave its box at once and the run is quick.
  TempDir dir;
  dir.write("a.csv", test::points_csv(test::random_points(10000, {-50, -50, 20}, {50, 50, 30}, 51)));
  dir.write("b.csv", test::points_csv(test::random_points(6000, {-50, -50, -30}, {50, 50, -20}, 52)));
  dir.write("a10.csv", test::points_csv(test::random_points(10, {-50, -50, 20}, {50, 50, 30}, 53)));
  dir.write("b10.csv", test::points_csv(test::random_points(10, {-50, -50, -30}, {50, 50, -20}, 54)));
  const std::string mesh = test::data_file("icosphere.off").string();
  const auto small = test::run_quadvis({"los", mesh, "--from", "a10.csv", "--to", "b10.csv", "-o", "small.csv"}, dir.path());
  ASSERT_EQ(small.status, 0) << small.err;
  const auto large = test::run_quadvis({"los", mesh, "--from", "a.csv", "--to", "b.csv", "-o", "large.csv"}, dir.path());
  ASSERT_EQ(large.status, 0) << large.err;
  const long small_kib = small.peak_kib, large_kib = large.peak_kib;
  EXPECT_LT(large_kib - small_kib, 24 * 1024) << "peak " << large_kib << " KiB vs " << small_kib << " KiB";
  const auto counts = csv_rows(slurp(dir / "large.csv"));
  ASSERT_EQ(counts.size(), 1u + 10000 + 6000);
  // Some sight lines pass the sphere (radius 1 at the origin), a few do not.
  long seen = 0;
  for (std::size_t i = 1; i <= 10000; ++i) seen += std::stol(counts[i][5]);
  EXPECT_GT(seen, 50000000L);
  EXPECT_LT(seen, 60000000L);
}

}  // namespace
}  // namespace quadvis
