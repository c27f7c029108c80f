// ParaView opens every output: quadvis writes an ao, a los and a visibility result; the real
// ParaView (pvbatch under xvfb-run, tools/paraview/show.py) reads each one, reports its arrays as
// it sees them (type, components, tuples, range) and saves a screenshot coloured by an array.
// The test checks those against what quadvis wrote, and that the screenshot shows the data.
#include "support/run.hpp"

#include <quadvis/io.hpp>
#include <quadvis/png.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <set>
#include <string>
#include <tuple>
#include <vector>

extern char** environ;

namespace quadvis {
namespace {

using test::run_quadvis;
using test::TempDir;

struct Shown {
  int status = -1;
  std::string err;
  nlohmann::json info;
  render::Image shot;
};

/// Runs `xvfb-run -a pvbatch show.py FILE ARGS… --json J -o S --bare --size 400x300` in `dir`,
/// with ParaView's Python modules on PYTHONPATH, once.
Shown show_once(const TempDir& dir, const std::string& file, const std::vector<std::string>& args) {
  std::vector<std::string> argv_s{QUADVIS_XVFB_RUN, "-a", QUADVIS_PVBATCH, QUADVIS_SHOW_PY, file};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  const std::string json = file + ".json", shot = file + ".png";
  for (const char* a : {"--json", json.c_str(), "-o", shot.c_str(), "--bare", "--size", "400x300"}) argv_s.push_back(a);
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e)
    if (std::string(*e).rfind("PYTHONPATH=", 0) != 0) env_s.emplace_back(*e);
  const std::string pythonpath = QUADVIS_PARAVIEW_PYTHONPATH;
  if (!pythonpath.empty()) env_s.push_back("PYTHONPATH=" + pythonpath);
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  const std::string err_path = (dir / (file + ".err")).string();
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addchdir_np(&fa, dir.path().c_str());
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  Shown s;
  if (rc != 0) return s;
  int status = 0;
  ::waitpid(pid, &status, 0);
  s.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  s.err = test::read_file(err_path);
  const std::string text = test::read_file(dir / json);
  if (!text.empty()) s.info = nlohmann::json::parse(text);
  if (std::filesystem::exists(dir / shot)) s.shot = io::read_png(dir / shot);
  return s;
}

/// show_once, run again (up to three times in all) when the X server it got was not there: two
/// `xvfb-run -a` started at the same moment on one machine (other builds' tests) can pick the
/// same display number, and the loser's pvbatch aborts with this message. Any other failure is
/// the test's answer.
Shown show(const TempDir& dir, const std::string& file, const std::vector<std::string>& args) {
  Shown s;
  for (int attempt = 0; attempt < 3; ++attempt) {
    s = show_once(dir, file, args);
    if (s.err.find("bad X server connection") == std::string::npos && s.err.find("Xvfb failed to start") == std::string::npos)
      break;
  }
  return s;
}

/// Pixels that are not the white background, and distinct colours among them.
std::pair<double, std::size_t> coverage(const render::Image& img) {
  std::size_t drawn = 0;
  std::set<std::tuple<int, int, int>> colours;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const render::Rgb8 c = img.at(x, y);
      if (c == render::Rgb8{255, 255, 255}) continue;
      ++drawn;
      colours.insert({c.r, c.g, c.b});
    }
  return {double(drawn) / double(img.width * img.height), colours.size()};
}

void expect_array(const nlohmann::json& arrays, const std::string& name, const std::string& type, int components,
                  std::size_t tuples) {
  ASSERT_TRUE(arrays.contains(name)) << name << " missing from " << arrays.dump();
  EXPECT_EQ(arrays[name]["type"], type) << name;
  EXPECT_EQ(arrays[name]["components"], components) << name;
  EXPECT_EQ(arrays[name]["tuples"], tuples) << name;
}

std::pair<double, double> range_of(const nlohmann::json& arrays, const std::string& name) {
  return {arrays[name]["range"][0].get<double>(), arrays[name]["range"][1].get<double>()};
}

TEST(ParaView, OpensAnAoResultWithItsArraysAndShowsIt) {
  TempDir dir;
  const auto r = run_quadvis({"ao", test::data_file("city_block.off").string(), "-o", "ao.vtp", "--samples", "32",
                              "--bent-normals", "--quiet"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const io::PolyData ours = io::read_vtp(dir / "ao.vtp");
  const Shown s = show(dir, "ao.vtp", {"--array", "AmbientOcclusion"});
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_EQ(s.info["points"], ours.points.size());
  EXPECT_EQ(s.info["polys"], ours.polys.size());
  const nlohmann::json& pd = s.info["point_data"];
  expect_array(pd, "AmbientOcclusion", "float32", 1, ours.points.size());
  expect_array(pd, "Normals", "float32", 3, ours.points.size());
  expect_array(pd, "BentNormal", "float32", 3, ours.points.size());
  const auto [lo, hi] = range_of(pd, "AmbientOcclusion");
  const auto& ao = std::get<std::vector<float>>(ours.point_data[0].values);
  EXPECT_EQ(lo, double(*std::min_element(ao.begin(), ao.end())));  // ParaView sees our very values
  EXPECT_EQ(hi, double(*std::max_element(ao.begin(), ao.end())));
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(lo, 0.3);  // the streets' corners are dark
  EXPECT_EQ(hi, 1.0);  // the roofs are open
  EXPECT_EQ(s.info["coloured_by"], (nlohmann::json{"POINTS", "AmbientOcclusion"}));
  ASSERT_EQ(s.shot.width, 400);
  ASSERT_EQ(s.shot.height, 300);
  const auto [drawn, colours] = coverage(s.shot);
  EXPECT_GT(drawn, 0.15) << "the city covers a good part of the picture";
  EXPECT_GT(colours, 100u) << "coloured by a varying array, shaded";
}

TEST(ParaView, OpensThePiecesOfADistributedRunAsOneDataset) {
  // The pieces and index `mpirun -n 3 quadvis ao … -o ao.pvtp` writes (io::polydata_piece,
  // io::write_pvtp, as tools/quadvis/cmd_ao.cpp calls them), made here from a one-process result.
  TempDir dir;
  const auto r = run_quadvis({"ao", test::data_file("city_block.off").string(), "-o", "ao.vtp", "--samples", "16",
                              "--quiet"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const io::PolyData whole = io::read_vtp(dir / "ao.vtp");
  std::size_t points = 0;
  io::PolyData piece;
  for (std::size_t k = 0; k < 3; ++k) {
    piece = io::polydata_piece(whole, k, 3);
    points += piece.points.size();
    io::write_vtp(io::piece_path(dir / "ao.pvtp", k), piece);
  }
  io::write_pvtp(dir / "ao.pvtp", piece, 3);
  const Shown s = show(dir, "ao.pvtp", {"--array", "AmbientOcclusion"});
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_EQ(s.info["points"], points);  // the pieces' shared boundary points, once per piece
  EXPECT_EQ(s.info["polys"], whole.polys.size());
  const nlohmann::json& pd = s.info["point_data"];
  expect_array(pd, "AmbientOcclusion", "float32", 1, points);
  expect_array(pd, "VertexId", "int32", 1, points);
  expect_array(s.info["cell_data"], "PolygonId", "int32", 1, whole.polys.size());
  const auto& ao = std::get<std::vector<float>>(whole.point_data[0].values);
  EXPECT_EQ(range_of(pd, "AmbientOcclusion"),
            (std::pair<double, double>{*std::min_element(ao.begin(), ao.end()), *std::max_element(ao.begin(), ao.end())}));
  EXPECT_EQ(range_of(pd, "VertexId"), (std::pair<double, double>{0.0, double(whole.points.size() - 1)}));
  const auto [drawn, colours] = coverage(s.shot);
  EXPECT_GT(drawn, 0.15);
  EXPECT_GT(colours, 100u);
}

TEST(ParaView, OpensALineOfSightResultWithVisibleAndHitArraysAndShowsTheLines) {
  TempDir dir;
  // Over the city (visible), through the tallest towers (blocked), along a street at ground level.
  dir.write("pairs.csv",
            "x0,y0,z0,x1,y1,z1\n"
            "0,0,20,10,10,20\n"
            "-1,5,1,11,5,1\n"
            "-1,1.5,2,11,8.5,2\n"
            "5,-1,12,5,11,12\n"
            "1,1,0.2,9,9,9\n");
  const auto r = run_quadvis({"los", test::data_file("city_block.off").string(), "--pairs", "pairs.csv", "-o", "los.vtp",
                              "--quiet"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const io::PolyData ours = io::read_vtp(dir / "los.vtp");
  const auto& visible = std::get<std::vector<std::uint8_t>>(ours.cell_data[0].values);
  ASSERT_EQ(visible.size(), 5u);
  ASSERT_EQ(*std::min_element(visible.begin(), visible.end()), 0);  // the fixture has both answers
  ASSERT_EQ(*std::max_element(visible.begin(), visible.end()), 1);

  const Shown s = show(dir, "los.vtp", {"--array", "Visible"});
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_EQ(s.info["lines"], 5);
  EXPECT_EQ(s.info["polys"], 0);
  const nlohmann::json& cd = s.info["cell_data"];
  expect_array(cd, "Visible", "uint8", 1, 5);
  expect_array(cd, "HitDistance", "float32", 1, 5);
  expect_array(cd, "HitTriangle", "int32", 1, 5);
  expect_array(cd, "HitFace", "int32", 1, 5);
  EXPECT_EQ(range_of(cd, "Visible"), (std::pair{0.0, 1.0}));
  EXPECT_EQ(range_of(cd, "HitTriangle").first, -1.0);  // -1 for the visible ones
  EXPECT_GT(range_of(cd, "HitDistance").first, 0.0);   // NaN (visible) is left out of the range
  EXPECT_EQ(s.info["coloured_by"], (nlohmann::json{"CELLS", "Visible"}));
  const auto [drawn, colours] = coverage(s.shot);
  EXPECT_GT(drawn, 0.005) << "five lines, 3 pixels wide";
  EXPECT_GE(colours, 2u) << "visible and blocked in two colours";
}

TEST(ParaView, OpensAVisibilityResultWithViewCountAndMasksAndShowsIt) {
  TempDir dir;
  dir.write("views.csv", "x,y,z\n5,-3,6\n12,5,4\n-2,12,8\n");
  const auto r = run_quadvis({"visibility", test::data_file("city_block.off").string(), "--viewpoints", "views.csv", "-o",
                              "vis.vtp", "--quiet"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const io::PolyData ours = io::read_vtp(dir / "vis.vtp");
  const Shown s = show(dir, "vis.vtp", {"--array", "ViewCount"});
  ASSERT_EQ(s.status, 0) << s.err;
  const nlohmann::json& pd = s.info["point_data"];
  expect_array(pd, "ViewCount", "int32", 1, ours.points.size());
  for (const char* mask : {"Visible_0", "Visible_1", "Visible_2"}) {
    expect_array(pd, mask, "uint8", 1, ours.points.size());
    EXPECT_EQ(range_of(pd, mask), (std::pair{0.0, 1.0})) << mask;
  }
  EXPECT_FALSE(pd.contains("Visible_3"));
  const auto [lo, hi] = range_of(pd, "ViewCount");
  EXPECT_EQ(lo, 0.0);  // street corners no viewpoint sees
  EXPECT_GE(hi, 2.0);
  EXPECT_LE(hi, 3.0);
  const auto [drawn, colours] = coverage(s.shot);
  EXPECT_GT(drawn, 0.15);
  EXPECT_GT(colours, 50u);

  // Its viewpoints file opens too: three points with their ids.
  const Shown v = show(dir, "vis_viewpoints.vtp", {"--array", "SeenVertices"});
  ASSERT_EQ(v.status, 0) << v.err;
  EXPECT_EQ(v.info["verts"], 3);
  expect_array(v.info["point_data"], "Viewpoint", "int32", 1, 3);
  EXPECT_EQ(range_of(v.info["point_data"], "Viewpoint"), (std::pair{0.0, 2.0}));
}

TEST(ParaView, ShowRefusesAnUnknownArrayNamingTheOnesThereAre) {
  TempDir dir;
  const auto r = run_quadvis({"ao", test::data_file("torus.off").string(), "-o", "t.vtp", "--samples", "4", "--quiet"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const Shown s = show(dir, "t.vtp", {"--array", "Occlusion"});
  EXPECT_EQ(s.status, 2);
  EXPECT_NE(s.err.find("show.py: error: t.vtp: has no array 'Occlusion' (its arrays: AmbientOcclusion, Normals)"),
            std::string::npos)
      << s.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "t.vtp.png"));
}

}  // namespace
}  // namespace quadvis
