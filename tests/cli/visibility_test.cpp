// End-to-end: `quadvis visibility` runs the binary; the mesh, viewpoint and mask files are read
// back and checked number by number; bad input exits 2 with its message and writes nothing.
#include "los/cli_helpers.hpp"
#include "los/los_fixtures.hpp"
#include "support/run.hpp"

#include <quadvis/io.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <bit>
#include <string>
#include <variant>
#include <vector>

namespace quadvis {
namespace {

using test::csv_rows;
using test::run_quadvis;
using test::slurp;
using test::TempDir;

const io::DataArray* find(const std::vector<io::DataArray>& arrays, const std::string& name) {
  for (const io::DataArray& a : arrays)
    if (a.name == name) return &a;
  return nullptr;
}

template <class T>
const std::vector<T>& values(const std::vector<io::DataArray>& arrays, const std::string& name) {
  const io::DataArray* a = find(arrays, name);
  if (!a) throw std::runtime_error("no array " + name);
  return std::get<std::vector<T>>(a->values);
}

// data/icosphere.off is the unit sphere, 2562 vertices, 5120 triangles.
constexpr std::size_t kVertices = 2562;

TEST(VisibilityCli, WritesViewCountVisibleArraysNormalsAndTheViewpoints) {
  TempDir dir;
  dir.write("views.csv", "# above, inside, beside\nx,y,z\n0,0,5\n0,0,0\n5,0,0\n");
  const std::string mesh = test::data_file("icosphere.off").string();
  const auto r = run_quadvis({"visibility", mesh, "--viewpoints", "views.csv", "-o", "vis.vtp"}, dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"views.csv", "vis.vtp", "vis_viewpoints.vtp"}));

  const io::PolyData data = io::read_vtp(dir / "vis.vtp");
  ASSERT_EQ(data.points.size(), kVertices);
  EXPECT_EQ(data.polys.size(), 5120u);
  const auto& count = values<std::int32_t>(data.point_data, "ViewCount");
  ASSERT_EQ(count.size(), kVertices);
  const io::DataArray* normals = find(data.point_data, "Normals");
  ASSERT_NE(normals, nullptr);
  EXPECT_EQ(normals->components, 3);
  EXPECT_EQ(normals->tuples(), kVertices);
  std::vector<std::int32_t> per_view(3, 0);
  for (std::size_t v = 0; v < kVertices; ++v) {
    int sum = 0;
    for (int k = 0; k < 3; ++k) {
      const auto& visible = values<std::uint8_t>(data.point_data, "Visible_" + std::to_string(k));
      ASSERT_EQ(visible.size(), kVertices);
      sum += visible[v];
      per_view[std::size_t(k)] += visible[v];
    }
    ASSERT_EQ(count[v], sum) << "vertex " << v;
  }
  EXPECT_EQ(find(data.point_data, "Visible_3"), nullptr);
  EXPECT_EQ(per_view[1], 0);  // inside the sphere, every vertex faces away
  // Above and beside at distance 5: the cap beyond z (or x) = 0.2, 40–42% of the vertices.
  for (const int k : {0, 2}) {
    EXPECT_GT(per_view[std::size_t(k)], int(0.385 * kVertices)) << k;
    EXPECT_LT(per_view[std::size_t(k)], int(0.4375 * kVertices)) << k;
  }

  const io::PolyData views = io::read_vtp(dir / "vis_viewpoints.vtp");
  ASSERT_EQ(views.points.size(), 3u);
  EXPECT_EQ(views.verts.size(), 3u);
  EXPECT_EQ(views.points[0], (Vec3f{0, 0, 5}));
  EXPECT_EQ(values<std::int32_t>(views.point_data, "Viewpoint"), (std::vector<std::int32_t>{0, 1, 2}));
  EXPECT_EQ(values<std::int32_t>(views.point_data, "SeenVertices"), per_view);

  // Without the facing test the inside viewpoint sees the whole (convex) inner side.
  const auto nf = run_quadvis({"visibility", mesh, "--viewpoints", "views.csv", "-o", "nf.vtp", "--no-facing"}, dir.path());
  ASSERT_EQ(nf.status, 0) << nf.err;
  const io::PolyData no_facing = io::read_vtp(dir / "nf.vtp");
  const auto& inside = values<std::uint8_t>(no_facing.point_data, "Visible_1");
  EXPECT_EQ(std::count(inside.begin(), inside.end(), 1), std::ptrdiff_t(kVertices));
}

TEST(VisibilityCli, ManyViewpointsGiveViewCountOnlyAndTheMaskHoldsEveryBit) {
  TempDir dir;
  const std::vector<Vec3f> views = test::random_points(70, {-4, -4, -4}, {4, 4, 4}, 61);
  dir.write("views.csv", test::points_csv(views));
  dir.write("first3.csv", test::points_csv({views[0], views[1], views[2]}));
  const std::string mesh = test::data_file("icosphere.off").string();
  const auto r = run_quadvis({"visibility", mesh, "--viewpoints", "views.csv", "-o", "vis.vtp", "--mask", "mask.csv", "--json"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["viewpoints"], 70);
  EXPECT_EQ(j["vertices"], kVertices);
  EXPECT_EQ(j["pairs"], 70 * kVertices);
  EXPECT_LE(j["segments_traced"].get<std::size_t>(), 70 * kVertices);
  EXPECT_GE(j["mrays_per_second"].get<double>(), 0.0);

  const io::PolyData data = io::read_vtp(dir / "vis.vtp");
  const auto& count = values<std::int32_t>(data.point_data, "ViewCount");
  EXPECT_EQ(find(data.point_data, "Visible_0"), nullptr);  // more than 64 viewpoints: no per-viewpoint arrays

  const std::string text = slurp(dir / "mask.csv");
  EXPECT_EQ(text.rfind("# bit k of mask", 0), 0u);
  const auto rows = csv_rows(text);
  ASSERT_EQ(rows.size(), 1 + kVertices);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"vertex", "mask"}));
  std::int64_t seen = 0;
  std::vector<std::vector<bool>> bits(kVertices);
  for (std::size_t v = 0; v < kVertices; ++v) {
    const auto& row = rows[1 + v];
    ASSERT_EQ(row.size(), 2u);
    EXPECT_EQ(row[0], std::to_string(v));
    ASSERT_EQ(row[1].size(), 18u);  // ceil(70 / 4) hexadecimal digits
    ASSERT_LE(row[1][0], '3');      // bits 70 and 71 of the top digit are always clear
    int ones = 0;
    for (std::size_t k = 0; k < 70; ++k) {
      const char digit = row[1][17 - k / 4];
      const int value = digit <= '9' ? digit - '0' : digit - 'a' + 10;
      bits[v].push_back((value >> (k % 4)) & 1);
      ones += bits[v].back();
    }
    ASSERT_EQ(ones, count[v]) << "vertex " << v;
    seen += ones;
  }
  EXPECT_EQ(j["visible"], seen);
  EXPECT_DOUBLE_EQ(j["visible_fraction"].get<double>(), double(seen) / double(70 * kVertices));
  // Bits 0–2 are what a run with those three viewpoints writes as Visible_0..2.
  const auto three = run_quadvis({"visibility", mesh, "--viewpoints", "first3.csv", "-o", "three.vtp"}, dir.path());
  ASSERT_EQ(three.status, 0) << three.err;
  const io::PolyData d3 = io::read_vtp(dir / "three.vtp");
  for (std::size_t k = 0; k < 3; ++k) {
    const auto& visible = values<std::uint8_t>(d3.point_data, "Visible_" + std::to_string(k));
    for (std::size_t v = 0; v < kVertices; ++v) ASSERT_EQ(visible[v] != 0, bits[v][k]) << k << " " << v;
  }
}

TEST(VisibilityCli, SameBytesForOneAndTwoThreads) {
  TempDir dir;
  dir.write("views.csv", test::points_csv(test::random_points(80, {-2, -2, 0.5f}, {12, 12, 9}, 62)));
  const std::string mesh = test::data_file("city_block.off").string();
  for (const std::string t : {"1", "2"})
    ASSERT_EQ(run_quadvis({"visibility", mesh, "--viewpoints", "views.csv", "-o", "v" + t + ".vtp", "--mask", "m" + t + ".csv",
                           "--threads", t},
                          dir.path())
                  .status,
              0);
  for (const auto& [one, two] : {std::pair{"v1.vtp", "v2.vtp"}, {"v1_viewpoints.vtp", "v2_viewpoints.vtp"}, {"m1.csv", "m2.csv"}}) {
    const std::string x = slurp(dir / one);
    EXPECT_FALSE(x.empty()) << one;
    EXPECT_EQ(x, slurp(dir / two)) << one;
  }
}

TEST(VisibilityCli, BadInputExitsTwoWithItsMessageAndWritesNothing) {
  TempDir dir;
  dir.write("views.csv", "x,y,z\n0,0,5\n");
  dir.write("bad.csv", "x,y,z\n0,0,5\n1,2\n");
  dir.write("inf.csv", "x,y,z\n0,inf,5\n");
  const std::string mesh = test::data_file("icosphere.off").string();
  struct Case {
    std::string what;
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases{
      {"csv output", {"--viewpoints", "views.csv", "-o", "vis.csv"}, "quadvis: error: vis.csv: visibility writes the mesh"},
      {"mask extension", {"--viewpoints", "views.csv", "-o", "vis.vtp", "--mask", "m.txt"},
       "quadvis: error: m.txt: --mask writes CSV; give it a .csv name\n"},
      {"wrong count", {"--viewpoints", "bad.csv", "-o", "vis.vtp"}, "quadvis: error: bad.csv:3: expected 3 numbers, got 2\n"},
      {"infinite", {"--viewpoints", "inf.csv", "-o", "vis.vtp"}, "quadvis: error: inf.csv:2: non-finite value 'inf'\n"},
      {"missing viewpoints", {"--viewpoints", "nope.csv", "-o", "vis.vtp"}, "quadvis: error: nope.csv: no such file\n"},
      {"no viewpoints option", {"-o", "vis.vtp"}, "--viewpoints is required"},
      {"missing folder", {"--viewpoints", "views.csv", "-o", "no/vis.vtp"}, "quadvis: error: no/vis.vtp: output folder does not exist\n"},
      {"mask is the input", {"--viewpoints", "views.csv", "-o", "vis.vtp", "--mask", "views.csv"},
       "quadvis: error: views.csv: is an input of this run; choose another output file\n"},
      {"nan epsilon", {"--viewpoints", "views.csv", "-o", "vis.vtp", "--epsilon", "nan"}, "--epsilon"},
  };
  const std::vector<std::string> before = dir.files();
  for (const Case& c : cases) {
    std::vector<std::string> args{"visibility", mesh};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const auto r = run_quadvis(args, dir.path());
    EXPECT_EQ(r.status, 2) << c.what << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.what << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.what << ": " << r.err;
    EXPECT_EQ(dir.files(), before) << c.what << ": something was written";
  }
  const auto missing_mesh = run_quadvis({"visibility", "nope.off", "--viewpoints", "views.csv", "-o", "vis.vtp"}, dir.path());
  EXPECT_EQ(missing_mesh.status, 2);
  EXPECT_NE(missing_mesh.err.find("nope.off"), std::string::npos) << missing_mesh.err;
  EXPECT_EQ(dir.files(), before);
}

}  // namespace
}  // namespace quadvis
