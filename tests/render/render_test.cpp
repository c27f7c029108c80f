// The renderer (render.hpp) on the analytic scenes: camera geometry against closed-form answers,
// the picture of a sphere against its projected disc, determinism across thread counts, field
// interpolation, AO darkening, depth-tested lines, and the inputs it refuses.
#include <quadvis/bvh.hpp>
#include <quadvis/error.hpp>
#include <quadvis/render.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

namespace quadvis::render {
namespace {

int luminance(Rgb8 c) { return int(c.r) + int(c.g) + int(c.b); }

template <class F>
void expect_input_error(F&& f, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no InputError; expected one containing '" << fragment << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(RenderSize, RefusesZeroNegativeAndHugeSizesWithTheirNames) {
  expect_input_error([] { check_image_size(0, 768); }, "--width must be at least 1, got 0");
  expect_input_error([] { check_image_size(1024, -3); }, "--height must be at least 1, got -3");
  expect_input_error([] { check_image_size(16385, 10); }, "--width must be at most 16384, got 16385");
  expect_input_error([] { check_image_size(16384, 16384); }, "16384 x 16384 = 268435456 pixels is more than the limit");
  EXPECT_NO_THROW(check_image_size(1, 1));
  EXPECT_NO_THROW(check_image_size(16384, 4096));  // exactly the pixel budget
}

TEST(RenderCamera, RefusesDegenerateCameras) {
  Camera c;
  c.eye = c.target = {1, 2, 3};
  expect_input_error([&] { check_camera(c); }, "the eye and the target are the same point");
  c = Camera{};
  c.up = {0, 1, 0};  // the default camera looks along +y
  expect_input_error([&] { check_camera(c); }, "parallel to the view direction");
  c = Camera{};
  c.up = {};
  expect_input_error([&] { check_camera(c); }, "the up vector is zero");
  c = Camera{};
  c.fov_degrees = 180;
  expect_input_error([&] { check_camera(c); }, "--fov must be");
  c = Camera{};
  c.eye.x = NAN;
  expect_input_error([&] { check_camera(c); }, "finite");
}

TEST(RenderCamera, PrimaryRaysAndProjectionAreInverse) {
  Camera c;
  c.eye = {3, -4, 2};
  c.target = {0, 0, 0.5f};
  c.up = {0, 0, 1};
  c.fov_degrees = 50;
  const Projection proj(c, 640, 480);
  // The image centre looks at the target; t along a primary ray is the view depth.
  const Ray centre = proj.primary(320, 240);
  const Vec3f view = c.target - c.eye;
  EXPECT_NEAR(length(cross(normalize(centre.dir), normalize(view))), 0.0f, 1e-6f);
  EXPECT_NEAR(dot(centre.dir, proj.forward()), 1.0f, 1e-6f);
  EXPECT_NEAR(proj.depth(c.target), length(view), 1e-5f);
  // The top edge of the image is fov/2 above the view axis.
  const Ray top = proj.primary(320, 0);
  const float angle = std::acos(dot(normalize(top.dir), normalize(view))) * 180.0f / std::numbers::pi_v<float>;
  EXPECT_NEAR(angle, 25.0f, 1e-3f);
  // Up in the world is up in the picture: a point above the target projects above the centre.
  float x, y;
  proj.project(c.target + Vec3f{0, 0, 1}, x, y);
  EXPECT_LT(y, 240.0f);
  // project(origin + t·dir) gives back the image point the ray was made for.
  for (const auto& [px, py] : {std::pair{10.5f, 20.25f}, std::pair{600.0f, 470.0f}, std::pair{320.0f, 1.0f}}) {
    const Ray r = proj.primary(px, py);
    proj.project(r.origin + r.dir * 7.0f, x, y);
    EXPECT_NEAR(x, px, 1e-3f);
    EXPECT_NEAR(y, py, 1e-3f);
  }
}

TEST(RenderCamera, AutoCameraFramesEveryPointCentredFromAboveTheFront) {
  const Mesh mesh = scenes::city_block(3);
  for (const auto& [up, front] : {std::pair{Vec3f{0, 0, 1}, Vec3f{0, -1, 0}}, std::pair{Vec3f{0, 1, 0}, Vec3f{0, 0, 1}}}) {
    const Camera c = auto_camera(mesh.positions, up, 40, 4.0f / 3.0f);
    const Vec3f dir = normalize(c.eye - c.target);
    EXPECT_NEAR(dot(dir, up), std::sin(25.0f * std::numbers::pi_v<float> / 180.0f), 1e-4f);  // 25° above
    EXPECT_GT(dot(dir, front), 0.5f);                                                       // from the front
    const Projection proj(c, 800, 600);
    float lo_x = 1e9f, hi_x = -1e9f, lo_y = 1e9f, hi_y = -1e9f;
    for (const Vec3f& p : mesh.positions) {
      ASSERT_GT(proj.depth(p), 0.0f);
      float x, y;
      proj.project(p, x, y);
      lo_x = std::min(lo_x, x), hi_x = std::max(hi_x, x), lo_y = std::min(lo_y, y), hi_y = std::max(hi_y, y);
    }
    EXPECT_GE(lo_x, 0.0f);
    EXPECT_LE(hi_x, 800.0f);
    EXPECT_GE(lo_y, 0.0f);
    EXPECT_LE(hi_y, 600.0f);
    // Tight on the limiting side (margin 0.92: 4% of the picture on each side) and centred.
    EXPECT_GT(std::max((hi_x - lo_x) / 800.0f, (hi_y - lo_y) / 600.0f), 0.88f);
    EXPECT_NEAR(0.5f * (lo_x + hi_x), 400.0f, 8.0f);
    EXPECT_NEAR(0.5f * (lo_y + hi_y), 300.0f, 8.0f);
  }
}

TEST(RenderColour, MapsHaveTheirEndsClampAndMarkNaN) {
  EXPECT_EQ(map_colour(ColourMap::grey, 0), (Rgb8{16, 16, 16}));
  EXPECT_EQ(map_colour(ColourMap::grey, 1), (Rgb8{240, 240, 240}));
  EXPECT_EQ(map_colour(ColourMap::grey, -5), map_colour(ColourMap::grey, 0));
  EXPECT_EQ(map_colour(ColourMap::viridis, 0), (Rgb8{68, 1, 84}));     // #440154
  EXPECT_EQ(map_colour(ColourMap::viridis, 0.5f), (Rgb8{33, 144, 141}));  // #21908d
  EXPECT_EQ(map_colour(ColourMap::viridis, 1), (Rgb8{253, 231, 37}));   // #fde725
  EXPECT_EQ(map_colour(ColourMap::viridis, 7), map_colour(ColourMap::viridis, 1));
  EXPECT_EQ(map_colour(ColourMap::viridis, NAN), kNanColour);
  // Viridis gets lighter all the way (perceptual: no false edges in the picture).
  int last = -1;
  for (int i = 0; i <= 64; ++i) {
    const Rgb8 c = map_colour(ColourMap::viridis, float(i) / 64.0f);
    const int l = 2 * c.r + 7 * c.g + c.b;
    EXPECT_GT(l, last) << i;
    last = l;
  }
}

/// The unit sphere from distance 4 on the −y axis, looking at its centre.
RenderOptions sphere_view(int w, int h) {
  RenderOptions o;
  o.width = w;
  o.height = h;
  o.camera.eye = {0, -4, 0};
  o.camera.target = {0, 0, 0};
  o.camera.up = {0, 0, 1};
  o.camera.fov_degrees = 40;
  o.aa = 1;
  return o;
}

TEST(Render, SphereCoversItsProjectedDiscAndTheRestIsBackground) {
  const Mesh mesh = scenes::icosphere(5);
  const auto bvh = Qbvh::build(mesh);
  const RenderOptions o = sphere_view(320, 240);
  const RenderResult r = render(bvh.get(), mesh, o);
  ASSERT_EQ(r.image.width, 320);
  ASSERT_EQ(r.image.height, 240);
  ASSERT_EQ(r.image.rgb.size(), 320u * 240u * 3u);
  // The sphere's silhouette is a circle of angular radius asin(1/4) around the view axis:
  // tan(asin(1/4)) / tan(20°) of the half height = 0.7094 · 120 = 85.1 pixels in radius.
  const double radius = std::tan(std::asin(0.25)) / std::tan(20.0 * std::numbers::pi / 180.0) * 120.0;
  const double disc = std::numbers::pi * radius * radius;
  EXPECT_NEAR(double(r.surface_pixels), disc, 2 * std::numbers::pi * radius * 0.6) << radius;  // ± the rim
  EXPECT_EQ(r.primary_rays, 320u * 240u);
  EXPECT_EQ(r.ao_rays, 16 * r.surface_pixels);
  // Inside the disc: the surface; well outside it: exactly the background.
  EXPECT_NE(r.image.at(160, 120), background(120, 240));
  EXPECT_GT(luminance(r.image.at(160, 120)), 300);  // facing the camera and open to the sky: bright
  for (const auto& [x, y] : {std::pair{2, 2}, std::pair{317, 5}, std::pair{5, 237}, std::pair{160, 15}, std::pair{270, 120}})
    EXPECT_EQ(r.image.at(x, y), background(y, 240)) << x << "," << y;
  EXPECT_NE(r.image.at(160, 120 - int(radius) + 6), background(120 - int(radius) + 6, 240));
}

TEST(Render, SameBytesForOneAndTwoThreadsAndEveryRerun) {
  const Mesh mesh = scenes::city_block(3);
  const auto bvh = Qbvh::build(mesh);
  RenderOptions o;
  o.width = 203;  // not a multiple of the tile size
  o.height = 97;
  o.camera = auto_camera(mesh.positions, {0, 0, 1}, 40, float(o.width) / float(o.height));
  o.seed = 7;
  std::vector<std::uint8_t> one, two, again;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = render(bvh.get(), mesh, o).image.rgb;
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = render(bvh.get(), mesh, o).image.rgb;
    again = render(bvh.get(), mesh, o).image.rgb;
  }
  EXPECT_EQ(one, two);
  EXPECT_EQ(two, again);
  o.seed = 8;  // the seed does reach the samples
  EXPECT_NE(render(bvh.get(), mesh, o).image.rgb, one);
}

/// The plane [0,1]² seen from straight above (x to the right of the picture).
RenderOptions plane_from_above(int w, int h) {
  RenderOptions o;
  o.width = w;
  o.height = h;
  o.camera.eye = {0.5f, 0.5f, 2};
  o.camera.target = {0.5f, 0.5f, 0};
  o.camera.up = {0, 1, 0};
  o.camera.fov_degrees = 20;
  o.aa = 1;
  return o;
}

TEST(Render, FieldIsInterpolatedAcrossTrianglesAndShownInItsBar) {
  const Mesh mesh = scenes::grid_plane(4);
  const auto bvh = Qbvh::build(mesh);
  ScalarField f;
  f.name = "x";
  f.map = ColourMap::grey;
  for (const Vec3f& p : mesh.positions) f.values.push_back(p.x);  // linear: exact under interpolation
  RenderOptions o = plane_from_above(200, 200);
  o.field = &f;
  o.colour_bar = false;
  const RenderResult r = render(bvh.get(), mesh, o);
  EXPECT_EQ(r.ao_rays, 0u);  // a field replaces the AO shading
  // Across the middle row, x grows to the right: so does the grey, pixel by pixel (in the
  // plane's image, 65 pixels either side of the centre), not in steps of the 4×4 grid.
  int last = -1, rises = 0;
  for (int x = 36; x <= 164; ++x) {
    const int l = luminance(r.image.at(x, 100));
    EXPECT_GE(l, last) << x;
    rises += l > last;
    last = l;
  }
  EXPECT_GT(rises, 60);
  // The bar: on by default, in the right margin, the map's top colour at its top.
  o.colour_bar = true;
  const RenderResult with_bar = render(bvh.get(), mesh, o);
  const int bar_x = 200 - std::max(8, 200 / 40) - 3, bar_top = (200 - int(0.4f * 200)) / 2;
  const int bar_bottom = bar_top + int(0.4f * 200) - 1;
  EXPECT_EQ(with_bar.image.at(bar_x, bar_top), map_colour(ColourMap::grey, 1.0f - 0.5f / 80.0f));
  EXPECT_EQ(with_bar.image.at(bar_x, bar_bottom), map_colour(ColourMap::grey, 0.5f / 80.0f));
  EXPECT_NE(r.image.at(bar_x, bar_top), with_bar.image.at(bar_x, bar_top));
  EXPECT_NE(r.image.at(bar_x, bar_bottom), with_bar.image.at(bar_x, bar_bottom));
  EXPECT_EQ(r.image.at(100, 100), with_bar.image.at(100, 100));  // the rest of the picture is the same
}

TEST(Render, PerPolygonFieldIsFlatOverEachPolygon) {
  const Mesh mesh = scenes::grid_plane(2);  // 4 quads, 8 triangles
  const auto bvh = Qbvh::build(mesh);
  ScalarField f;
  f.name = "face";
  f.per_polygon = true;
  f.values = {0, 1, 2, 3};
  f.lo = 0;
  f.hi = 3;
  RenderOptions o = plane_from_above(200, 200);
  o.field = &f;
  o.colour_bar = false;
  const RenderResult r = render(bvh.get(), mesh, o);
  // Polygon 0 is the quad at x, y < 0.5: the lower left of the picture; polygon 3 the upper right.
  const Rgb8 low = r.image.at(70, 130), high = r.image.at(130, 70);
  EXPECT_EQ(r.image.at(60, 140), low);
  EXPECT_LT(luminance(low), luminance(high));
  EXPECT_GT(high.r, high.b);  // viridis' yellow end
}

TEST(Render, AoDarkensTheFloorAtTheFootOfTheWall) {
  const Mesh mesh = scenes::floor_with_wall(16);  // floor [-1,1]×[0,1], wall x = 0
  const auto bvh = Qbvh::build(mesh);
  RenderOptions o;
  o.width = 160;
  o.height = 120;
  o.camera.eye = {0.5f, 0.5f, 3};  // above the floor's x > 0 half, the wall seen edge-on
  o.camera.target = {0.5f, 0.5f, 0};
  o.camera.up = {0, 1, 0};
  o.camera.fov_degrees = 25;
  o.ao_samples = 64;
  o.ao_distance = INFINITY;
  const RenderResult r = render(bvh.get(), mesh, o);
  float x_near, x_far, y;
  const Projection proj(o.camera, o.width, o.height);
  proj.project({0.04f, 0.5f, 0}, x_near, y);
  proj.project({0.9f, 0.5f, 0}, x_far, y);
  // AO 0.5 at the foot against 0.9 at x = 0.9 (floor_with_wall's formula).
  EXPECT_LT(luminance(r.image.at(int(x_near), int(y))) + 60, luminance(r.image.at(int(x_far), int(y))));
}

TEST(Render, CameraInsideAClosedMeshSeesOnlyTheMesh) {
  const Mesh mesh = scenes::icosphere(3);
  const auto bvh = Qbvh::build(mesh);
  RenderOptions o = sphere_view(64, 48);
  o.camera.eye = {0, -0.2f, 0};
  const RenderResult r = render(bvh.get(), mesh, o);
  EXPECT_EQ(r.surface_pixels, 64u * 48u);
  EXPECT_NE(r.image.at(0, 0), background(0, 48));
}

TEST(Render, LinesAreDrawnInFrontAndHiddenBehindTheSurface) {
  const Mesh mesh = scenes::grid_plane(2, 2.0f);  // [0,2]² at z = 0
  const auto bvh = Qbvh::build(mesh);
  RenderOptions o = plane_from_above(200, 200);
  o.camera.eye = {1, 1, 4};
  o.camera.target = {1, 1, 0};
  o.ao_samples = 4;
  const std::vector<std::uint8_t> plain = render(bvh.get(), mesh, o).image.rgb;
  // Below the plane: hidden everywhere, the picture does not change by a byte.
  o.lines = {{{0.5f, 1, -0.5f}, {1.5f, 1, -0.5f}, {0, 255, 0}, 3.0f}};
  EXPECT_EQ(render(bvh.get(), mesh, o).image.rgb, plain);
  // Above it: green across the middle row.
  o.lines = {{{0.5f, 1, 0.5f}, {1.5f, 1, 0.5f}, {0, 255, 0}, 3.0f}};
  const Image above = render(bvh.get(), mesh, o).image;
  EXPECT_EQ(above.at(100, 100), (Rgb8{0, 255, 0}));
  Image reference;
  reference.width = 200;
  reference.height = 200;
  reference.rgb = plain;
  EXPECT_EQ(above.at(100, 130), reference.at(100, 130));  // away from the line: untouched
  // A line lying on the surface (a los endpoint on the mesh) is not lost to depth rounding.
  o.lines = {{{0.5f, 1, 0}, {1.5f, 1, 0}, {255, 0, 0}, 3.0f}};
  EXPECT_EQ(render(bvh.get(), mesh, o).image.at(100, 100), (Rgb8{255, 0, 0}));
}

// A line from just in front of the eye and a marker beside the eye project some 10^11 pixels off
// the image: the line is drawn where it crosses the picture, the marker nowhere, and the pixel
// coordinates are clamped before they become ints (converting such floats is undefined: the
// asan build's float-cast-overflow check would stop here).
TEST(Render, LinesAndMarkersProjectedFarOffTheImageAreClipped) {
  Mesh empty;
  RenderOptions o;
  o.width = 100;
  o.height = 50;
  o.camera = Camera{};  // eye (0, -1, 0), looking at the origin; the near plane 1e-5 away
  const std::vector<std::uint8_t> blank = render(nullptr, empty, o).image.rgb;
  const Vec3f beside_eye{1e5f, -1.0f + 2e-5f, 0.0f};
  o.markers = {{beside_eye, {0, 0, 255}, 3.0f}};
  EXPECT_EQ(render(nullptr, empty, o).image.rgb, blank);
  o.markers.clear();
  o.lines = {{beside_eye, {0, 0, 0}, {255, 0, 0}, 3.0f}};
  const Image drawn = render(nullptr, empty, o).image;
  const Projection proj(o.camera, 100, 50);
  float x, y;
  proj.project({0, 0, 0}, x, y);
  EXPECT_EQ(drawn.at(int(x), int(y)), (Rgb8{255, 0, 0}));       // its end, at the centre
  EXPECT_EQ(drawn.at(int(x) + 30, int(y)), (Rgb8{255, 0, 0}));  // on its way in from the right
  Image reference;
  reference.width = 100;
  reference.height = 50;
  reference.rgb = blank;
  EXPECT_EQ(drawn.at(int(x) - 30, int(y)), reference.at(int(x) - 30, int(y)));  // past its end: untouched
}

TEST(Render, LinesAloneNeedNoTracer) {
  Mesh empty;
  RenderOptions o;
  o.width = 100;
  o.height = 50;
  o.lines = {{{-1, 0, 0}, {1, 0, 0}, {255, 0, 0}, 3.0f}};
  o.markers = {{{0, 0, 1}, {0, 0, 255}, 3.0f}};
  std::vector<Vec3f> drawn{{-1, 0, 0}, {1, 0, 0}, {0, 0, 1}};
  o.camera = auto_camera(drawn, {0, 0, 1}, 40, 2.0f);
  const RenderResult r = render(nullptr, empty, o);
  EXPECT_EQ(r.primary_rays, 0u);
  EXPECT_EQ(r.surface_pixels, 0u);
  const Projection proj(o.camera, 100, 50);
  float x, y;
  proj.project({0, 0, 0}, x, y);
  EXPECT_EQ(r.image.at(int(x), int(y)), (Rgb8{255, 0, 0}));
  proj.project({0, 0, 1}, x, y);
  EXPECT_EQ(r.image.at(int(x), int(y)), (Rgb8{0, 0, 255}));
  EXPECT_EQ(r.image.at(1, 1), background(1, 50));
}

TEST(Render, RefusesAFieldOfTheWrongSize) {
  const Mesh mesh = scenes::grid_plane(2);
  const auto bvh = Qbvh::build(mesh);
  ScalarField f;
  f.name = "short";
  f.values = {1, 2};
  RenderOptions o = plane_from_above(20, 20);
  o.field = &f;
  expect_input_error([&] { render(bvh.get(), mesh, o); }, "array short: 2 values for 9 points");
  o.field = nullptr;
  o.width = 0;
  expect_input_error([&] { render(bvh.get(), mesh, o); }, "--width must be at least 1");
}

}  // namespace
}  // namespace quadvis::render
