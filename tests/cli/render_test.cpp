// `quadvis render` end to end: the real binary on the shipped scenes and on results of ao, los
// and visibility; the PNG read back pixel by pixel (size, a pixel known to show the mesh, one
// known to miss it), byte-identical pictures for one and two threads, the JSON summary; and every
// bad input refused with its exit status, a one-line message and no file left behind.
#include "support/run.hpp"

#include <quadvis/png.hpp>
#include <quadvis/render.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

#include <unistd.h>

namespace quadvis {
namespace {

using render::background;
using render::Rgb8;
using test::run_quadvis;
using test::TempDir;

std::string data(const std::string& name) { return test::data_file(name).string(); }

// data/icosphere.off is the unit sphere. From (0,-4,0) with a 40° vertical field of view its
// silhouette is a circle of tan(asin(1/4)) / tan(20°) = 0.709 of the half height around the centre.
const std::vector<std::string> kSphereView{"--camera", "0,-4,0:0,0,0:0,0,1", "--fov", "40"};

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(RenderCli, DrawsTheMeshWhereItIsAndTheBackgroundWhereItIsNot) {
  TempDir dir;
  const auto r = run_quadvis(with({"render", data("icosphere.off"), "-o", "s.png", "--width", "160", "--height", "120"},
                                  kSphereView),
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("160 x 120, AO 16 samples"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("written to s.png"), std::string::npos) << r.out;
  EXPECT_EQ(dir.files(), std::vector<std::string>{"s.png"});
  const render::Image img = io::read_png(dir / "s.png");
  ASSERT_EQ(img.width, 160);
  ASSERT_EQ(img.height, 120);
  // Centre: the sphere (radius 42.6 px); corners and the ring beyond 50 px: the background.
  EXPECT_NE(img.at(80, 60), background(60, 120));
  EXPECT_NE(img.at(80 + 36, 60), background(60, 120));
  for (const auto& [x, y] : {std::pair{0, 0}, std::pair{159, 0}, std::pair{0, 119}, std::pair{159, 119},
                             std::pair{80 + 50, 60}, std::pair{80, 60 - 50}})
    EXPECT_EQ(img.at(x, y), background(y, 120)) << x << "," << y;
}

TEST(RenderCli, DefaultSizeIs1024By768AndTheAutoCameraFramesTheMesh) {
  TempDir dir;
  const auto r = run_quadvis({"render", data("torus.off"), "-o", "t.png", "--ao-samples", "1", "--aa", "1", "--json"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["width"], 1024);
  EXPECT_EQ(j["height"], 768);
  EXPECT_EQ(j["camera"]["auto"], true);
  const render::Image img = io::read_png(dir / "t.png");
  EXPECT_EQ(img.width, 1024);
  EXPECT_EQ(img.height, 768);
  // The torus fills the picture's width (less the margin); above and below it, the background.
  const auto surface = j["surface_pixels"].get<double>();
  EXPECT_GT(surface, 0.15 * 1024 * 768);
  EXPECT_LT(surface, 0.7 * 1024 * 768);
  EXPECT_NE(img.at(512, 500), background(500, 768));  // the near side of the ring
  EXPECT_EQ(img.at(512, 10), background(10, 768));
  EXPECT_EQ(img.at(512, 760), background(760, 768));
  int first = -1, last = -1;
  for (int x = 0; x < 1024; ++x)
    if (img.at(x, 384) != background(384, 768)) last = x, first = first < 0 ? x : first;
  EXPECT_LT(first, 1024 * 0.1);
  EXPECT_GT(last, 1024 * 0.9);
}

TEST(RenderCli, SameBytesForOneAndTwoThreadsAndTheSeedMatters) {
  TempDir dir;
  const auto base_with_seed = [](const char* seed) {
    return std::vector<std::string>{"render", data("city_block.off"), "--width", "200", "--height", "150", "--seed", seed, "--quiet"};
  };
  const std::vector<std::string> base = base_with_seed("5");
  ASSERT_EQ(run_quadvis(with(base, {"-o", "one.png", "--threads", "1"}), dir.path()).status, 0);
  ASSERT_EQ(run_quadvis(with(base, {"-o", "two.png", "--threads", "2"}), dir.path()).status, 0);
  ASSERT_EQ(run_quadvis(with(base, {"-o", "again.png", "--threads", "2"}), dir.path()).status, 0);
  const std::string one = test::read_file(dir / "one.png");
  ASSERT_GT(one.size(), 1000u);
  EXPECT_EQ(one, test::read_file(dir / "two.png"));
  EXPECT_EQ(one, test::read_file(dir / "again.png"));
  ASSERT_EQ(run_quadvis(with(base_with_seed("6"), {"-o", "other.png"}), dir.path()).status, 0);
  EXPECT_NE(one, test::read_file(dir / "other.png"));
}

TEST(RenderCli, JsonSummaryCountsTheRays) {
  TempDir dir;
  const auto r = run_quadvis(with({"render", data("icosphere.off"), "-o", "s.png", "--width", "64", "--height", "48",
                                   "--aa", "1", "--ao-samples", "8", "--json", "--threads", "2"},
                                  kSphereView),
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["input"], data("icosphere.off"));
  EXPECT_EQ(j["output"], "s.png");
  EXPECT_EQ(j["primary_rays"], 64 * 48);
  EXPECT_EQ(j["ao_rays"], 8 * j["surface_pixels"].get<int>());
  EXPECT_EQ(j["threads"], 2);
  EXPECT_EQ(j["array"], nullptr);
  EXPECT_EQ(j["camera"]["eye"], (nlohmann::json{0.0, -4.0, 0.0}));
  EXPECT_EQ(j["camera"]["auto"], false);
  EXPECT_GT(j["surface_pixels"].get<int>(), 400);  // π·(0.709·24)² = 909
  EXPECT_LT(j["surface_pixels"].get<int>(), 1100);
}

TEST(RenderCli, ColoursAnAoResultGreyAndAVisibilityResultByViewCount) {
  TempDir dir;
  ASSERT_EQ(run_quadvis({"ao", data("icosphere.off"), "-o", "ao.vtp", "--samples", "8", "--quiet"}, dir.path()).status, 0);
  auto r = run_quadvis(with({"render", "ao.vtp", "-o", "ao.png", "--width", "160", "--height", "120", "--json"}, kSphereView),
                       dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["array"], "AmbientOcclusion");
  EXPECT_EQ(j["colour_map"], "grey");
  EXPECT_EQ(j["range"], (nlohmann::json{0.0, 1.0}));
  EXPECT_EQ(j["ao_rays"], 0);
  render::Image img = io::read_png(dir / "ao.png");
  const Rgb8 c = img.at(80, 60);  // a convex sphere: AO 1 everywhere, a light grey
  EXPECT_EQ(c.r, c.g);
  EXPECT_EQ(c.g, c.b);
  EXPECT_GT(int(c.r), 150);
  // --array none shades it like a mesh instead (AO rays traced).
  r = run_quadvis(with({"render", "ao.vtp", "-o", "plain.png", "--width", "160", "--height", "120", "--json", "--array", "none"},
                       kSphereView),
                  dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["ao_rays"].get<int>(), 0);

  dir.write("views.csv", "x,y,z\n0,-5,0\n5,0,0\n");
  ASSERT_EQ(run_quadvis({"visibility", data("icosphere.off"), "--viewpoints", "views.csv", "-o", "vis.vtp", "--quiet"}, dir.path())
                .status,
            0);
  r = run_quadvis(with({"render", "vis.vtp", "-o", "vis.png", "--width", "160", "--height", "120", "--json", "--overlay",
                        "vis_viewpoints.vtp"},
                       kSphereView),
                  dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["array"], "ViewCount");
  EXPECT_EQ(j["colour_map"], "viridis");
  EXPECT_EQ(j["range"], (nlohmann::json{0.0, 2.0}));
  EXPECT_EQ(j["points"], 2);
  img = io::read_png(dir / "vis.png");
  // Facing the camera at (0,-4,0): seen by the viewpoint at (0,-5,0) but not by (5,0,0) on the
  // left half: ViewCount 1, the middle of viridis, a blue-green; not grey.
  const Rgb8 left = img.at(60, 60);
  EXPECT_GT(left.g, left.r + 30) << int(left.r) << "," << int(left.g) << "," << int(left.b);
  // --array Visible_1 picks the mask of the viewpoint at (5,0,0): on the right half, seen.
  r = run_quadvis(with({"render", "vis.vtp", "-o", "v1.png", "--width", "160", "--height", "120", "--array", "Visible_1",
                        "--json"},
                       kSphereView),
                  dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["range"], (nlohmann::json{0.0, 1.0}));
  img = io::read_png(dir / "v1.png");
  EXPECT_GT(int(img.at(110, 60).r) + int(img.at(110, 60).g), int(img.at(50, 60).r) + int(img.at(50, 60).g));
}

TEST(RenderCli, DrawsLineOfSightOverTheRecordedMeshOrTheGivenOneOrAlone) {
  TempDir dir;
  // Through the sphere (blocked) and beside it (visible).
  dir.write("pairs.csv", "x0,y0,z0,x1,y1,z1\n-3,0,0,3,0,0\n-3,0,2,3,0,2\n");
  // A relative mesh path, as the result records it: found from the folder it was run in.
  std::filesystem::copy_file(data("icosphere.off"), dir / "sphere.off");
  ASSERT_EQ(run_quadvis({"los", "sphere.off", "--pairs", "pairs.csv", "-o", "los.vtp", "--quiet"}, dir.path()).status, 0);
  const std::vector<std::string> view{"--camera", "0,-8,1:0,0,1:0,0,1", "--width", "200", "--height", "150", "--json"};
  auto r = run_quadvis(with({"render", "los.vtp", "-o", "a.png"}, view), dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["surface"], "sphere.off");  // the mesh the result records
  EXPECT_EQ(j["lines"], 3);               // the visible one; the blocked one up to the hit, and faint beyond
  EXPECT_EQ(j["points"], 1);              // the hit
  render::Image img = io::read_png(dir / "a.png");
  // The visible line at z = 2, 1 unit above the image centre at depth 8: y = 75 − 1/8/tan(20°)·75.
  const int y_visible = 75 - int(1.0 / 8.0 / 0.36397 * 75.0 + 0.5);
  const Rgb8 green = img.at(40, y_visible);
  EXPECT_GT(green.g, green.r + 80) << int(green.r) << "," << int(green.g) << "," << int(green.b);
  // The blocked one at z = 0, left of the sphere (red, from its start to the hit).
  const int y_blocked = 75 + int(1.0 / 8.0 / 0.36397 * 75.0 + 0.5);
  const Rgb8 red = img.at(40, y_blocked);
  EXPECT_GT(red.r, red.g + 80) << int(red.r) << "," << int(red.g) << "," << int(red.b);
  EXPECT_NE(img.at(100, y_blocked), background(y_blocked, 150));  // the sphere, hiding the rest of the blocked line
  EXPECT_LT(std::abs(int(img.at(100, y_blocked).r) - int(img.at(100, y_blocked).g)), 12);  // clay grey, not red

  // --mesh gives the surface explicitly: the same picture.
  r = run_quadvis(with({"render", "los.vtp", "-o", "b.png", "--mesh", "sphere.off"}, view), dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(test::read_file(dir / "a.png"), test::read_file(dir / "b.png"));

  // Moved away from its mesh: the lines alone, with a note saying why.
  std::filesystem::create_directory(dir / "away");
  std::filesystem::copy_file(dir / "los.vtp", dir / "away" / "los.vtp");
  r = run_quadvis({"render", "los.vtp", "-o", "c.png", "--width", "200", "--height", "150"}, dir.path() / "away");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("quadvis: note: los.vtp was made from sphere.off, which is not found"), std::string::npos) << r.err;
  img = io::read_png(dir / "away" / "c.png");
  std::size_t drawn = 0;
  for (int y = 0; y < 150; ++y)
    for (int x = 0; x < 200; ++x) drawn += img.at(x, y) != background(y, 150);
  EXPECT_GT(drawn, 200u);     // the lines
  EXPECT_LT(drawn, 200u * 40u);  // and nothing else
}

TEST(RenderCli, CameraInsideTheMeshIsAllowedAndSeesOnlyTheMesh) {
  TempDir dir;
  const auto r = run_quadvis({"render", data("icosphere.off"), "-o", "in.png", "--camera", "0,0,0:1,0,0", "--width", "80",
                              "--height", "60", "--json"},
                             dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["surface_pixels"], 80 * 60);
  const render::Image img = io::read_png(dir / "in.png");
  EXPECT_NE(img.at(0, 0), background(0, 60));
}

struct BadCase {
  std::vector<std::string> args;
  int status;
  std::string message;  ///< part of the one-line error
};

TEST(RenderCli, BadInputIsRefusedWithItsStatusAndMessageAndWritesNothing) {
  TempDir dir;
  ASSERT_EQ(run_quadvis({"ao", data("icosphere.off"), "-o", "ao.vtp", "--samples", "4", "--quiet"}, dir.path()).status, 0);
  std::filesystem::create_directory(dir / "folder.png");
  const std::string sphere = data("icosphere.off");
  const std::vector<BadCase> cases{
      {{"render", "ao.vtp", "-o", "x.png", "--array", "Occlusion"}, 2,
       "ao.vtp: has no array 'Occlusion' (its arrays: AmbientOcclusion, Normals)"},
      {{"render", "ao.vtp", "-o", "x.png", "--array", "Normals"}, 2,
       "ao.vtp: array 'Normals' has 3 components; --array takes a scalar array"},
      {{"render", sphere, "-o", "x.png", "--array", "AmbientOcclusion"}, 2, "a mesh file has no arrays"},
      {{"render", sphere, "-o", "x.png", "--width", "0"}, 2, "--width must be at least 1, got 0"},
      {{"render", sphere, "-o", "x.png", "--height", "-5"}, 2, "--height must be at least 1, got -5"},
      {{"render", sphere, "-o", "x.png", "--width", "20000"}, 2, "--width must be at most 16384, got 20000"},
      {{"render", sphere, "-o", "x.png", "--width", "16384", "--height", "16384"}, 2,
       "16384 x 16384 = 268435456 pixels is more than the limit of 67108864"},
      {{"render", sphere, "-o", "no/such/folder/x.png"}, 2, "output folder does not exist"},
      {{"render", sphere, "-o", "folder.png"}, 2, "folder.png"},
      {{"render", sphere, "-o", "x.jpg"}, 2, "x.jpg: render writes PNG; give -o a .png name"},
      // Root may write into /proc's folder as far as access() knows: then the write itself fails (1).
      {{"render", sphere, "-o", "/proc/quadvis-render-test.png"}, ::access("/proc", W_OK) == 0 ? 1 : 2,
       "/proc/quadvis-render-test.png"},
      {{"render", "missing.off", "-o", "x.png"}, 2, "missing.off: no such file"},
      {{"render", sphere, "-o", "x.png", "--camera", "1,2:0,0,0"}, 2, "--camera must be auto or EYE:TARGET[:UP]"},
      {{"render", sphere, "-o", "x.png", "--camera", "1,1,1:1,1,1"}, 2, "the eye and the target are the same point"},
      {{"render", sphere, "-o", "x.png", "--camera", "0,0,5:0,0,0:0,0,1"}, 2, "parallel to the view direction"},
      {{"render", sphere, "-o", "x.png", "--fov", "0"}, 2, "--fov must be between 1 and 170 degrees, got 0"},
      {{"render", sphere, "-o", "x.png", "--ao-samples", "-1"}, 2, "--ao-samples must be at least 0, got -1"},
      {{"render", sphere, "-o", "x.png", "--aa", "0"}, 2, "--aa must be between 1 and 8, got 0"},
      {{"render", sphere, "-o", "x.png", "--ao-distance", "0"}, 2, "--ao-distance must be positive, got 0"},
      {{"render", sphere, "-o", "x.png", "--up", "w"}, 2, "--up must be an axis"},
      {{"render", "ao.vtp", "-o", "x.png", "--range", "1:0"}, 2, "--range: HI must be greater than LO"},
      {{"render", "ao.vtp", "-o", "x.png", "--mesh", sphere}, 2, "--mesh is for results without a surface of their own"},
      {{"render", sphere, "-o", "x.png", "--range", "0:1"}, 2, "--range sets the colour map of an array"},
      {{"render", sphere, "-o", "x.png", "--overlay", sphere}, 2, "--overlay takes a .vtp file"},
      {{"render", sphere, "-o", "x.png", "--threads", "0"}, 2, "--threads"},
      {{"render", "ao.vtp", "-o", "ao.vtp"}, 2, "render writes PNG"},
  };
  for (const BadCase& c : cases) {
    const auto r = run_quadvis(c.args, dir.path());
    std::string joined;
    for (const auto& a : c.args) joined += a + " ";
    EXPECT_EQ(r.status, c.status) << joined << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("quadvis: error: ", 0), 0u) << joined << "\n" << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << joined << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << joined << "\n" << r.err;
    EXPECT_EQ(r.out, "") << joined;
    EXPECT_EQ(dir.files(), (std::vector<std::string>{"ao.vtp", "folder.png"})) << joined;
  }
  EXPECT_FALSE(std::filesystem::exists("/proc/quadvis-render-test.png"));
}

}  // namespace
}  // namespace quadvis
