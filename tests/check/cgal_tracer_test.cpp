// The CGAL oracle tracer (check.hpp) against answers known in advance: analytic scenes with
// exact t, ids and barycentrics, the self-intersection rule of ray.hpp, malformed rays, a
// brute-force double-precision oracle on a random triangle soup, and a real scanned mesh.
//
// Meshes are built here from raw arrays (not through Mesh::add_polygon or the importer), so
// this test depends on nothing but the tracer.

#include <quadvis/check.hpp>
#include <quadvis/mesh.hpp>
#include <quadvis/ray.hpp>
#include <quadvis/tracer.hpp>

#include "support/meshes.hpp"
#include "support/real_meshes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace quadvis {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// A mesh whose every triangle is its own polygon: all the arrays the tracer may read.
Mesh make_mesh(std::vector<Vec3f> positions, std::vector<Triangle> triangles) {
  Mesh mesh;
  mesh.positions = std::move(positions);
  mesh.triangles = std::move(triangles);
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
    mesh.triangle_polygon.push_back(t);
    mesh.polygon_indices.insert(mesh.polygon_indices.end(), mesh.triangles[t].begin(), mesh.triangles[t].end());
    mesh.polygon_offsets.push_back(static_cast<std::uint32_t>(mesh.polygon_indices.size()));
  }
  return mesh;
}

Ray make_ray(Vec3f origin, Vec3f dir, float tnear = 0.0f, float tfar = kInf) {
  Ray r;
  r.origin = origin;
  r.dir = dir;
  r.tnear = tnear;
  r.tfar = tfar;
  return r;
}

Ray with_skip_vertex(Ray r, std::uint32_t v) {
  r.skip_vertex = v;
  return r;
}

Ray with_skip_triangle(Ray r, std::uint32_t t) {
  r.skip_triangle = t;
  return r;
}

/// The triangle (0,0,0), (1,0,0), (0,1,0) in the plane z = 0: p = (u, v, 0).
Mesh unit_triangle() { return make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}); }

/// The cube [0,1]³, 8 vertices (vertex i has x = bit 0, y = bit 1, z = bit 2 of i), two
/// triangles per face, outward winding. Face f (0..5 = x=0, x=1, y=0, y=1, z=0, z=1) owns
/// triangles 2f and 2f+1.
Mesh unit_cube() {
  std::vector<Vec3f> p;
  for (int i = 0; i < 8; ++i) p.push_back({float(i & 1), float((i >> 1) & 1), float((i >> 2) & 1)});
  const std::vector<Triangle> t = {
      {0, 4, 6}, {0, 6, 2},  // x = 0
      {1, 3, 7}, {1, 7, 5},  // x = 1
      {0, 1, 5}, {0, 5, 4},  // y = 0
      {2, 6, 7}, {2, 7, 3},  // y = 1
      {0, 2, 3}, {0, 3, 1},  // z = 0
      {4, 5, 7}, {4, 7, 6},  // z = 1
  };
  return make_mesh(std::move(p), t);
}

/// The square [0,1]² at z = 0 as an n×n grid. Vertex (i, j) is j·(n+1) + i at (i/n, j/n, 0);
/// quad (i, j) holds triangle 2(jn+i) = (v00, v10, v11) and 2(jn+i)+1 = (v00, v11, v01).
Mesh grid_plane(unsigned n) {
  std::vector<Vec3f> p;
  for (unsigned j = 0; j <= n; ++j)
    for (unsigned i = 0; i <= n; ++i) p.push_back({float(i) / float(n), float(j) / float(n), 0.0f});
  std::vector<Triangle> t;
  for (unsigned j = 0; j < n; ++j)
    for (unsigned i = 0; i < n; ++i) {
      const std::uint32_t v00 = j * (n + 1) + i, v10 = v00 + 1, v01 = v00 + n + 1, v11 = v01 + 1;
      t.push_back({v00, v10, v11});
      t.push_back({v00, v11, v01});
    }
  return make_mesh(std::move(p), std::move(t));
}

bool incident(const Mesh& mesh, std::uint32_t t, std::uint32_t v) {
  const Triangle& tri = mesh.triangles[t];
  return tri[0] == v || tri[1] == v || tri[2] == v;
}

TEST(CgalTracer, NameIsCgal) {
  const Mesh mesh = unit_triangle();
  EXPECT_EQ(check::make_cgal_tracer(mesh)->name(), "cgal");
}

TEST(CgalTracer, SingleTriangleHitHasExactTIdAndBarycentrics) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  // Dyadic coordinates: every step of the construction is exact, so equality is exact.
  const Hit h = tracer->intersect(make_ray({0.25f, 0.5f, 1.0f}, {0, 0, -1}));
  ASSERT_TRUE(h.hit());
  EXPECT_EQ(h.triangle, 0u);
  EXPECT_EQ(h.t, 1.0f);
  EXPECT_EQ(h.u, 0.25f);
  EXPECT_EQ(h.v, 0.5f);
  EXPECT_TRUE(tracer->occluded(make_ray({0.25f, 0.5f, 1.0f}, {0, 0, -1})));

  // t is in units of dir: twice the direction, half the t.
  const Hit h2 = tracer->intersect(make_ray({0.25f, 0.5f, 1.0f}, {0, 0, -2}));
  ASSERT_TRUE(h2.hit());
  EXPECT_EQ(h2.t, 0.5f);

  // No back-face culling: from below, through the other side.
  const Hit h3 = tracer->intersect(make_ray({0.125f, 0.25f, -3.0f}, {0, 0, 1}));
  ASSERT_TRUE(h3.hit());
  EXPECT_EQ(h3.t, 3.0f);
  EXPECT_EQ(h3.u, 0.125f);
  EXPECT_EQ(h3.v, 0.25f);

  // A slanted ray: p = o + 2·d = (0.25, 0.25, 0).
  const Hit h4 = tracer->intersect(make_ray({-0.75f, 0.25f, 1.0f}, {0.5f, 0.0f, -0.5f}));
  ASSERT_TRUE(h4.hit());
  EXPECT_EQ(h4.t, 2.0f);
  EXPECT_EQ(h4.u, 0.25f);
  EXPECT_EQ(h4.v, 0.25f);
}

TEST(CgalTracer, SingleTriangleMissOutsideTheHypotenuseAndBehindTheOrigin) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const Ray outside = make_ray({0.75f, 0.75f, 1.0f}, {0, 0, -1});
  EXPECT_FALSE(tracer->occluded(outside));
  const Hit h = tracer->intersect(outside);
  EXPECT_EQ(h.triangle, kInvalid);
  EXPECT_EQ(h.t, kInf);
  // Pointing away: the triangle is at t = -1, outside [0, inf).
  const Ray away = make_ray({0.25f, 0.25f, 1.0f}, {0, 0, 1});
  EXPECT_FALSE(tracer->occluded(away));
  EXPECT_FALSE(tracer->intersect(away).hit());
}

TEST(CgalTracer, WindowIsClosedAtBothEnds) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const Vec3f o{0.25f, 0.25f, 1.0f}, d{0, 0, -1};  // the triangle is at t = 1
  struct Case {
    float tnear, tfar;
    bool hit;
  };
  const Case cases[] = {
      {0.0f, kInf, true},  {0.5f, 2.0f, true},   {1.0f, 2.0f, true},   {0.5f, 1.0f, true},
      {1.0f, 1.0f, true},  {1.5f, kInf, false},  {0.0f, 0.5f, false},  {1.0f + 1e-6f, kInf, false},
      {0.0f, 1.0f - 1e-6f, false},
  };
  for (const Case& c : cases) {
    const Ray r = make_ray(o, d, c.tnear, c.tfar);
    EXPECT_EQ(tracer->occluded(r), c.hit) << "[" << c.tnear << ", " << c.tfar << "]";
    const Hit h = tracer->intersect(r);
    EXPECT_EQ(h.hit(), c.hit) << "[" << c.tnear << ", " << c.tfar << "]";
    if (c.hit) {
      EXPECT_EQ(h.t, 1.0f);
    }
  }
}

TEST(CgalTracer, NegativeTnearStartsBehindTheOriginAndTCountsFromTheOrigin) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  // o + t·d has z = -1 - t: the triangle is at t = -1, inside [-2, inf).
  const Ray r = make_ray({0.25f, 0.5f, -1.0f}, {0, 0, -1}, -2.0f);
  EXPECT_TRUE(tracer->occluded(r));
  const Hit h = tracer->intersect(r);
  ASSERT_TRUE(h.hit());
  EXPECT_EQ(h.t, -1.0f);
  EXPECT_EQ(h.u, 0.25f);
  EXPECT_EQ(h.v, 0.5f);
}

TEST(CgalTracer, RayInTheTrianglesPlaneHitsAtTheNearEndOfTheSegment) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  // Along y = 0.25 the triangle spans x in [0, 0.75].
  const Ray from_left = make_ray({-1.0f, 0.25f, 0.0f}, {1, 0, 0});
  EXPECT_TRUE(tracer->occluded(from_left));
  const Hit a = tracer->intersect(from_left);
  ASSERT_TRUE(a.hit());
  EXPECT_EQ(a.t, 1.0f);
  EXPECT_EQ(a.u, 0.0f);
  EXPECT_EQ(a.v, 0.25f);

  const Ray from_right = make_ray({2.0f, 0.25f, 0.0f}, {-1, 0, 0});
  const Hit b = tracer->intersect(from_right);
  ASSERT_TRUE(b.hit());
  EXPECT_EQ(b.t, 1.25f);
  EXPECT_EQ(b.u, 0.75f);
  EXPECT_EQ(b.v, 0.25f);

  // Starting inside the triangle, in its plane: the hit is the start itself.
  const Hit c = tracer->intersect(make_ray({0.25f, 0.25f, 0.0f}, {1, 0, 0}));
  ASSERT_TRUE(c.hit());
  EXPECT_EQ(c.t, 0.0f);
  EXPECT_EQ(c.u, 0.25f);
  EXPECT_EQ(c.v, 0.25f);
}

TEST(CgalTracer, RayAimedAtAnEdgeOrAVertexHits) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const Vec3f targets[] = {{0.5f, 0.5f, 0}, {0.5f, 0, 0}, {0, 0.5f, 0}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  for (const Vec3f& p : targets) {
    const Ray r = make_ray(p + Vec3f{0, 0, 1}, {0, 0, -1});
    EXPECT_TRUE(tracer->occluded(r)) << p.x << " " << p.y;
    const Hit h = tracer->intersect(r);
    ASSERT_TRUE(h.hit()) << p.x << " " << p.y;
    EXPECT_EQ(h.t, 1.0f);
    EXPECT_EQ(h.u, p.x);
    EXPECT_EQ(h.v, p.y);
  }
}

TEST(CgalTracer, SkipRuleOnALoneTriangle) {
  // A one-primitive tree: CGAL 5.5's first_intersection does not consult skip there, so
  // the tracer must.
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const Ray r = make_ray({0.25f, 0.25f, 1.0f}, {0, 0, -1});
  for (const Ray& skipped : {with_skip_triangle(r, 0), with_skip_vertex(r, 0), with_skip_vertex(r, 1),
                             with_skip_vertex(r, 2)}) {
    EXPECT_FALSE(tracer->occluded(skipped));
    EXPECT_FALSE(tracer->intersect(skipped).hit());
  }
  // A rule that names another triangle or a vertex not on this one changes nothing.
  for (const Ray& kept : {with_skip_triangle(r, 1), with_skip_vertex(r, 3)}) {
    EXPECT_TRUE(tracer->occluded(kept));
    const Hit h = tracer->intersect(kept);
    ASSERT_TRUE(h.hit());
    EXPECT_EQ(h.triangle, 0u);
    EXPECT_EQ(h.t, 1.0f);
  }
}

TEST(CgalTracer, SkipRuleGoesByPositionSoUnweldedSeamsAndCoincidentLayersAreSkipped) {
  // The oracle applies the same rule as the quad-BVH (tests/bvh/bvh_test.cpp has the same
  // scene): from each vertex of two coincident unwelded layers at z = 0, a ray up meets
  // nothing and a ray down meets the plane z = -1 beneath.
  const test::SeamScene scene = test::seam_scene(3);
  const auto tracer = check::make_cgal_tracer(scene.mesh);
  for (std::uint32_t v = 0; v < scene.top_vertices; ++v) {
    const Vec3f p = scene.mesh.positions[v];
    const Ray up = with_skip_vertex(make_ray(p, {0.3f, -0.2f, 1.0f}), v);
    EXPECT_FALSE(tracer->occluded(up)) << v;
    EXPECT_FALSE(tracer->intersect(up).hit()) << v;
    const Ray down = with_skip_vertex(make_ray(p, {0.0f, 0.0f, -1.0f}), v);
    EXPECT_TRUE(tracer->occluded(down)) << v;
    const Hit h = tracer->intersect(down);
    ASSERT_TRUE(h.hit()) << v;
    EXPECT_GE(h.triangle, scene.top_triangles) << v;
    EXPECT_EQ(h.t, 1.0f) << v;
  }
}

TEST(CgalTracer, CubeFromACornerWithSkipVertexHitsOnlyTheFarSide) {
  const Mesh mesh = unit_cube();
  const auto tracer = check::make_cgal_tracer(mesh);
  // From corner 0 = (0,0,0): each direction exits through the named face, inside one of its
  // triangles (the diagonals are avoided), at t = 1.
  struct Case {
    Vec3f dir;
    int face;
    Vec3f exit;
  };
  const Case cases[] = {
      {{1.0f, 0.5f, 0.25f}, 1, {1.0f, 0.5f, 0.25f}},
      {{0.25f, 1.0f, 0.5f}, 3, {0.25f, 1.0f, 0.5f}},
      {{0.5f, 0.25f, 1.0f}, 5, {0.5f, 0.25f, 1.0f}},
  };
  for (const Case& c : cases) {
    const Ray r = with_skip_vertex(make_ray({0, 0, 0}, c.dir), 0);
    EXPECT_TRUE(tracer->occluded(r));
    const Hit h = tracer->intersect(r);
    ASSERT_TRUE(h.hit());
    EXPECT_TRUE(h.triangle == 2u * c.face || h.triangle == 2u * c.face + 1) << h.triangle;
    EXPECT_EQ(h.t, 1.0f);
    const Triangle& tri = mesh.triangles[h.triangle];
    const Vec3f p = (1 - h.u - h.v) * mesh.positions[tri[0]] + h.u * mesh.positions[tri[1]] +
                    h.v * mesh.positions[tri[2]];
    EXPECT_EQ(p, c.exit);
    // Cut short of the far side, nothing is left to hit.
    EXPECT_FALSE(tracer->occluded(with_skip_vertex(make_ray({0, 0, 0}, c.dir, 0.0f, 0.5f), 0)));
    EXPECT_FALSE(tracer->intersect(with_skip_vertex(make_ray({0, 0, 0}, c.dir, 0.0f, 0.5f), 0)).hit());

    // Without the rule the ray hits a face it leaves from, at t = 0.
    const Ray bare = make_ray({0, 0, 0}, c.dir, 0.0f, 0.5f);
    EXPECT_TRUE(tracer->occluded(bare));
    const Hit h0 = tracer->intersect(bare);
    ASSERT_TRUE(h0.hit());
    EXPECT_EQ(h0.t, 0.0f);
    EXPECT_TRUE(incident(mesh, h0.triangle, 0)) << h0.triangle;
  }
}

TEST(CgalTracer, CubeFromEveryCornerInwardNeverHitsTheCornersOwnFaces) {
  const Mesh mesh = unit_cube();
  const auto tracer = check::make_cgal_tracer(mesh);
  int checked = 0;
  for (std::uint32_t v = 0; v < 8; ++v) {
    const Vec3f o = mesh.positions[v];
    // Inward directions toward points strictly inside the cube, including its centre
    // (aimed at the opposite corner, a vertex shared by six triangles).
    for (const Vec3f& target : {Vec3f{0.5f, 0.5f, 0.5f}, Vec3f{0.3f, 0.6f, 0.45f}, Vec3f{0.7f, 0.2f, 0.9f}}) {
      const Ray r = with_skip_vertex(make_ray(o, target - o), v);
      const Hit h = tracer->intersect(r);
      ASSERT_TRUE(h.hit()) << v;
      EXPECT_FALSE(incident(mesh, h.triangle, v)) << v;
      EXPECT_GT(h.t, 1.0f);  // the target is inside: the exit lies beyond it
      EXPECT_TRUE(tracer->occluded(r));
      ++checked;
    }
  }
  EXPECT_EQ(checked, 24);
}

TEST(CgalTracer, CubeFromTheCentreHitsEachFaceAtHalf) {
  const Mesh mesh = unit_cube();
  const auto tracer = check::make_cgal_tracer(mesh);
  // Slightly off-axis so each ray lands inside one triangle, never on a diagonal.
  const Vec3f o{0.5f, 0.5f, 0.5f};
  const std::array<Vec3f, 6> dirs = {Vec3f{-0.5f, 0.125f, -0.0625f}, Vec3f{0.5f, 0.125f, -0.0625f},
                                     Vec3f{0.125f, -0.5f, -0.0625f}, Vec3f{0.125f, 0.5f, -0.0625f},
                                     Vec3f{0.125f, -0.0625f, -0.5f}, Vec3f{0.125f, -0.0625f, 0.5f}};
  for (int f = 0; f < 6; ++f) {
    const Hit h = tracer->intersect(make_ray(o, dirs[f]));
    ASSERT_TRUE(h.hit()) << f;
    EXPECT_TRUE(h.triangle == 2u * f || h.triangle == 2u * f + 1) << f << ": " << h.triangle;
    EXPECT_EQ(h.t, 1.0f) << f;
  }
}

TEST(CgalTracer, CubeFromAFaceCentroidWithSkipTriangleHitsTheOppositeFace) {
  const Mesh mesh = unit_cube();
  const auto tracer = check::make_cgal_tracer(mesh);
  // Triangle 0 = (0,4,6) on x = 0; its centroid (0, 1/3, 2/3) rounds in y and z but x = 0
  // is exact, so the origin lies on the plane of the face.
  const Triangle& t0 = mesh.triangles[0];
  const Vec3f c = (mesh.positions[t0[0]] + mesh.positions[t0[1]] + mesh.positions[t0[2]]) * (1.0f / 3.0f);
  ASSERT_EQ(c.x, 0.0f);
  const Ray r = with_skip_triangle(make_ray(c, {1, 0, 0}), 0);
  const Hit h = tracer->intersect(r);
  ASSERT_TRUE(h.hit());
  EXPECT_TRUE(h.triangle == 2u || h.triangle == 3u) << h.triangle;
  EXPECT_EQ(h.t, 1.0f);
  EXPECT_FALSE(tracer->occluded(with_skip_triangle(make_ray(c, {1, 0, 0}, 0.0f, 0.99f), 0)));
  EXPECT_TRUE(tracer->occluded(make_ray(c, {1, 0, 0}, 0.0f, 0.99f)));
}

TEST(CgalTracer, CubeRaysThroughSharedEdgesAndVerticesNeverSlipThrough) {
  const Mesh mesh = unit_cube();
  const auto tracer = check::make_cgal_tracer(mesh);
  // Aimed from outside at the diagonal shared by a face's two triangles, at cube edges and
  // at corners: exact predicates see the hit wherever the ray crosses the closed surface.
  const Vec3f targets[] = {{0.0f, 0.25f, 0.25f}, {0.0f, 0.5f, 0.5f}, {0.0f, 0.0f, 0.5f},
                           {0.0f, 1.0f, 1.0f},   {0.0f, 0.0f, 0.0f}, {0.0f, 0.75f, 0.75f}};
  for (const Vec3f& p : targets) {
    const Vec3f o{-1.0f, 0.125f, 0.25f};
    const Ray r = make_ray(o, p - o);
    EXPECT_TRUE(tracer->occluded(r)) << p.y << " " << p.z;
    const Hit h = tracer->intersect(r);
    ASSERT_TRUE(h.hit()) << p.y << " " << p.z;
    EXPECT_NEAR(h.t, 1.0f, 1e-6f) << p.y << " " << p.z;
  }
}

TEST(CgalTracer, PlaneGridDownwardRaysHitTheAnalyticTriangle) {
  constexpr unsigned n = 8;
  const Mesh mesh = grid_plane(n);
  const auto tracer = check::make_cgal_tracer(mesh);
  int checked = 0;
  for (unsigned j = 0; j < n; ++j)
    for (unsigned i = 0; i < n; ++i)
      // Local points (a, b) in the quad, clear of its edges and of its diagonal a = b.
      for (const auto& [a, b] : {std::array<float, 2>{0.75f, 0.25f}, std::array<float, 2>{0.25f, 0.625f}}) {
        const Vec3f p{(float(i) + a) / float(n), (float(j) + b) / float(n), 0.0f};
        const Hit h = tracer->intersect(make_ray(p + Vec3f{0, 0, 2.0f}, {0, 0, -1}));
        ASSERT_TRUE(h.hit());
        const std::uint32_t quad = j * n + i;
        if (a >= b) {
          EXPECT_EQ(h.triangle, 2 * quad);
          EXPECT_EQ(h.u, a - b);
          EXPECT_EQ(h.v, b);
        } else {
          EXPECT_EQ(h.triangle, 2 * quad + 1);
          EXPECT_EQ(h.u, a);
          EXPECT_EQ(h.v, b - a);
        }
        EXPECT_EQ(h.t, 2.0f);
        ++checked;
      }
  EXPECT_EQ(checked, int(2 * n * n));
}

TEST(CgalTracer, PlaneGridVerticesAndCentroidsNeverSeeTheirOwnPlane) {
  // The self-intersection rule on a flat plane (SPEC.md: AO exactly 1 at every vertex):
  // rays leaving a vertex (skip_vertex) or a triangle (skip_triangle) upward, however
  // grazing, never hit; without the rule every one of them hits at t = 0.
  constexpr unsigned n = 6;
  const Mesh mesh = grid_plane(n);
  const auto tracer = check::make_cgal_tracer(mesh);
  const std::array<Vec3f, 5> dirs = {Vec3f{0, 0, 1}, Vec3f{1, 0.3f, 1e-3f}, Vec3f{-1, 0.7f, 1e-6f},
                                     Vec3f{0.2f, -1, 1e-20f}, Vec3f{-0.5f, -0.5f, 0.5f}};
  std::vector<Ray> skipping, bare;
  for (std::uint32_t v = 0; v < mesh.vertex_count(); ++v)
    for (const Vec3f& d : dirs) {
      skipping.push_back(with_skip_vertex(make_ray(mesh.positions[v], d), v));
      bare.push_back(make_ray(mesh.positions[v], d));
    }
  for (std::uint32_t t = 0; t < mesh.triangle_count(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    const Vec3f c = (mesh.positions[tri[0]] + mesh.positions[tri[1]] + mesh.positions[tri[2]]) * (1.0f / 3.0f);
    for (const Vec3f& d : dirs) {
      skipping.push_back(with_skip_triangle(make_ray(c, d), t));
      bare.push_back(make_ray(c, d));
    }
  }
  std::vector<std::uint8_t> occ(skipping.size(), 2);
  std::vector<Hit> hits(skipping.size());
  tracer->occluded(skipping, occ);
  tracer->intersect(skipping, hits);
  EXPECT_EQ(std::count(occ.begin(), occ.end(), 0), std::ptrdiff_t(skipping.size()));
  EXPECT_EQ(std::count_if(hits.begin(), hits.end(), [](const Hit& h) { return h.hit(); }), 0);

  tracer->occluded(bare, occ);
  tracer->intersect(bare, hits);
  EXPECT_EQ(std::count(occ.begin(), occ.end(), 1), std::ptrdiff_t(bare.size()));
  EXPECT_EQ(std::count_if(hits.begin(), hits.end(), [](const Hit& h) { return h.hit() && h.t == 0.0f; }),
            std::ptrdiff_t(bare.size()));
}

TEST(CgalTracer, ZeroAreaTrianglesAreNeverHit) {
  // Triangle 0 is real (z = 0). Above it, at z = 1, triangle 1 is three collinear points
  // along y = 0.25 and triangle 2 repeats a vertex; a ray down x = 0.25, y = 0.25 crosses
  // both before it reaches triangle 0.
  const Mesh mesh = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0},
                               {0, 0.25f, 1}, {0.5f, 0.25f, 1}, {1, 0.25f, 1}, {0.25f, 0, 1}},
                              {{0, 1, 2}, {3, 4, 5}, {3, 6, 6}});
  const auto tracer = check::make_cgal_tracer(mesh);
  const Ray down = make_ray({0.25f, 0.25f, 2.0f}, {0, 0, -1});
  const Hit h = tracer->intersect(down);
  ASSERT_TRUE(h.hit());
  EXPECT_EQ(h.triangle, 0u);
  EXPECT_EQ(h.t, 2.0f);
  EXPECT_FALSE(tracer->occluded(make_ray({0.25f, 0.25f, 2.0f}, {0, 0, -1}, 0.0f, 1.5f)));
  EXPECT_FALSE(tracer->intersect(make_ray({0.25f, 0.25f, 2.0f}, {0, 0, -1}, 0.0f, 1.5f)).hit());
  // Along the degenerate segment itself, in its "plane".
  EXPECT_FALSE(tracer->occluded(make_ray({-1, 0.25f, 1}, {1, 0, 0})));
  EXPECT_FALSE(tracer->intersect(make_ray({-1, 0.25f, 1}, {1, 0, 0})).hit());

  // Only zero-area triangles: an empty tree.
  const Mesh flat = make_mesh({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 1, 2}, {0, 0, 1}, {2, 2, 2}});
  const auto flat_tracer = check::make_cgal_tracer(flat);
  EXPECT_FALSE(flat_tracer->occluded(make_ray({0.5f, 1, 0}, {0, -1, 0})));
  EXPECT_FALSE(flat_tracer->intersect(make_ray({0.5f, 1, 0}, {0, -1, 0})).hit());
  EXPECT_FALSE(flat_tracer->intersect(make_ray({-1, 0, 0}, {1, 0, 0})).hit());
}

TEST(CgalTracer, EmptyMeshHitsNothing) {
  const Mesh empty;
  const auto tracer = check::make_cgal_tracer(empty);
  const std::vector<Ray> rays = {make_ray({0, 0, 0}, {1, 0, 0}), make_ray({0, 0, 0}, {0, 0, 1}, 0.0f, 1.0f)};
  std::vector<std::uint8_t> occ(rays.size(), 7);
  std::vector<Hit> hits(rays.size());
  tracer->occluded(rays, occ);
  tracer->intersect(rays, hits);
  EXPECT_EQ(occ, (std::vector<std::uint8_t>{0, 0}));
  EXPECT_FALSE(hits[0].hit());
  EXPECT_FALSE(hits[1].hit());
  EXPECT_EQ(hits[0].t, kInf);
}

TEST(CgalTracer, MalformedRaysMissWithoutCrashing) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const Ray good = make_ray({0.25f, 0.25f, 1.0f}, {0, 0, -1});
  ASSERT_TRUE(tracer->occluded(good));
  std::vector<Ray> bad;
  for (int k = 0; k < 3; ++k) {
    Ray r = good;
    r.origin[k] = kNaN;
    bad.push_back(r);
    r = good;
    r.dir[k] = kNaN;
    bad.push_back(r);
    r = good;
    r.origin[k] = kInf;
    bad.push_back(r);
    r = good;
    r.dir[k] = -kInf;
    bad.push_back(r);
  }
  Ray r = good;
  r.tnear = kNaN;
  bad.push_back(r);
  r = good;
  r.tfar = kNaN;
  bad.push_back(r);
  r = good;
  r.tnear = -kInf;
  bad.push_back(r);
  r = good;
  r.tfar = -kInf;
  bad.push_back(r);
  // tnear > tfar, on either side of the hit.
  bad.push_back(make_ray(good.origin, good.dir, 2.0f, 0.5f));
  bad.push_back(make_ray(good.origin, good.dir, 1.0f, 0.999f));
  std::vector<std::uint8_t> occ(bad.size(), 9);
  std::vector<Hit> hits(bad.size());
  tracer->occluded(bad, occ);
  tracer->intersect(bad, hits);
  for (std::size_t i = 0; i < bad.size(); ++i) {
    EXPECT_EQ(occ[i], 0) << i;
    EXPECT_EQ(hits[i].triangle, kInvalid) << i;
  }
}

TEST(CgalTracer, ZeroDirectionHitsOnlyWhenTheOriginIsOnATriangle) {
  // With dir = 0 every t names the origin; the closest qualifying t is tnear.
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const Ray on = make_ray({0.25f, 0.5f, 0.0f}, {0, 0, 0}, 0.5f, 3.0f);
  EXPECT_TRUE(tracer->occluded(on));
  const Hit h = tracer->intersect(on);
  ASSERT_TRUE(h.hit());
  EXPECT_EQ(h.t, 0.5f);
  EXPECT_EQ(h.u, 0.25f);
  EXPECT_EQ(h.v, 0.5f);
  EXPECT_FALSE(tracer->occluded(with_skip_triangle(on, 0)));
  EXPECT_FALSE(tracer->intersect(with_skip_triangle(on, 0)).hit());
  const Ray off = make_ray({0.25f, 0.5f, 0.5f}, {0, 0, 0});
  EXPECT_FALSE(tracer->occluded(off));
  EXPECT_FALSE(tracer->intersect(off).hit());
}

TEST(CgalTracer, BatchSizesMustMatch) {
  const Mesh mesh = unit_triangle();
  const auto tracer = check::make_cgal_tracer(mesh);
  const std::vector<Ray> rays(3);
  std::vector<std::uint8_t> occ(2);
  std::vector<Hit> hits(4);
  EXPECT_THROW(tracer->occluded(rays, occ), std::invalid_argument);
  EXPECT_THROW(tracer->intersect(rays, hits), std::invalid_argument);
}

// --- Randomized comparison against a brute-force double-precision oracle ------------------

/// splitmix64: a fixed, portable sequence (std's distributions differ between libraries).
class Rng {
public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * double(next() >> 11) * 0x1.0p-53; }
  float uniformf(float lo, float hi) { return float(uniform(lo, hi)); }
  Vec3f in_box(float h) { return {uniformf(-h, h), uniformf(-h, h), uniformf(-h, h)}; }
  std::uint32_t below(std::uint32_t n) { return std::uint32_t(next() % n); }

private:
  std::uint64_t state_;
};

/// What every triangle says about a ray, in double, with the rays too close to call marked.
struct BruteForce {
  bool occluded = false;
  bool ambiguous = false;  ///< within 1e-9 of an edge or a window end, or nearly parallel
  double t = std::numeric_limits<double>::infinity();
  std::uint32_t triangle = kInvalid;
};

/// Möller–Trumbore in double over every triangle, the skip rule of ray.hpp applied.
BruteForce brute_force(const Mesh& mesh, const Ray& ray) {
  BruteForce out;
  const Vec3d o = to_double(ray.origin), d = to_double(ray.dir);
  const double tnear = ray.tnear, tfar = ray.tfar;
  for (std::uint32_t id = 0; id < mesh.triangle_count(); ++id) {
    const Triangle& tri = mesh.triangles[id];
    if (id == ray.skip_triangle || incident(mesh, id, ray.skip_vertex)) continue;
    const Vec3d a = to_double(mesh.positions[tri[0]]);
    const Vec3d e1 = to_double(mesh.positions[tri[1]]) - a, e2 = to_double(mesh.positions[tri[2]]) - a;
    const Vec3d p = cross(d, e2);
    const double det = dot(e1, p);
    // Barycentrics carry a relative error of about 1e-16 / (det / scale); below 1e-5 that
    // could exceed the 1e-9 band, so such a triangle makes the ray too close to call.
    if (std::abs(det) <= 1e-5 * length(d) * length(e1) * length(e2)) {
      out.ambiguous = true;
      continue;
    }
    const Vec3d s = o - a;
    const double u = dot(s, p) / det;
    const Vec3d q = cross(s, e1);
    const double v = dot(d, q) / det;
    const double t = dot(e2, q) / det;
    const double w = 1.0 - u - v;
    constexpr double kBand = 1e-9;
    const bool inside_band = u >= -kBand && v >= -kBand && w >= -kBand;
    if (!inside_band) continue;
    const double t_tol = kBand * (std::abs(t) + std::abs(tnear) + 1.0);
    if (std::min({u, v, w}) < kBand || std::abs(t - tnear) <= t_tol ||
        (std::isfinite(tfar) && std::abs(t - tfar) <= t_tol)) {
      out.ambiguous = true;
    }
    if (u >= 0 && v >= 0 && w >= 0 && t >= tnear && t <= tfar) {
      out.occluded = true;
      if (t < out.t) {
        out.t = t;
        out.triangle = id;
      }
    }
  }
  return out;
}

/// ~500 triangles in [-1,1]³: 300 loose ones and 40 fans of 5 around a shared centre vertex
/// (so skip_vertex removes several triangles at once). Returns the fan centres' indices.
Mesh random_soup(Rng& rng, std::vector<std::uint32_t>& fan_centres) {
  std::vector<Vec3f> p;
  std::vector<Triangle> t;
  for (int k = 0; k < 300; ++k) {
    const Vec3f c = rng.in_box(1.0f);
    const auto base = std::uint32_t(p.size());
    for (int i = 0; i < 3; ++i) p.push_back(c + rng.in_box(0.15f));
    t.push_back({base, base + 1, base + 2});
  }
  for (int k = 0; k < 40; ++k) {
    const auto centre = std::uint32_t(p.size());
    fan_centres.push_back(centre);
    p.push_back(rng.in_box(1.0f));
    for (int i = 0; i < 5; ++i) p.push_back(p[centre] + rng.in_box(0.2f));
    for (std::uint32_t i = 0; i < 5; ++i) t.push_back({centre, centre + 1 + i, centre + 1 + (i + 1) % 5});
  }
  return make_mesh(std::move(p), std::move(t));
}

TEST(CgalTracer, MatchesBruteForceOnRandomRaysThroughATriangleSoup) {
  Rng rng(20240611);
  std::vector<std::uint32_t> fan_centres;
  const Mesh mesh = random_soup(rng, fan_centres);
  ASSERT_EQ(mesh.triangle_count(), 500u);
  const auto tracer = check::make_cgal_tracer(mesh);

  constexpr int kRays = 24000;
  std::vector<Ray> rays;
  rays.reserve(kRays);
  for (int i = 0; i < kRays; ++i) {
    const float scale = float(std::pow(10.0, rng.uniform(-1.0, 1.0)));  // dir is not normalised
    switch (i % 5) {
      case 0: {  // a segment p → q: t in [0, 1]
        const Vec3f a = rng.in_box(1.2f), b = rng.in_box(1.2f);
        rays.push_back(make_ray(a, b - a, 0.0f, 1.0f));
        break;
      }
      case 1:  // an unlimited ray from in or around the soup
        rays.push_back(make_ray(rng.in_box(1.5f), rng.in_box(1.0f) * scale));
        break;
      case 2: {  // a window [tnear, tfar] that starts away from the origin
        const float tnear = rng.uniformf(0.0f, 0.5f) / scale;
        rays.push_back(make_ray(rng.in_box(1.5f), rng.in_box(1.0f) * scale, tnear, tnear + rng.uniformf(0.1f, 3.0f) / scale));
        break;
      }
      case 3: {  // leaving a fan centre, its 5 triangles skipped
        const std::uint32_t v = fan_centres[rng.below(std::uint32_t(fan_centres.size()))];
        const float tfar = (i / 5) % 2 ? kInf : rng.uniformf(0.1f, 2.0f) / scale;
        rays.push_back(with_skip_vertex(make_ray(mesh.positions[v], rng.in_box(1.0f) * scale, 0.0f, tfar), v));
        break;
      }
      default: {  // leaving a triangle's centroid, that triangle skipped
        const std::uint32_t t = rng.below(std::uint32_t(mesh.triangle_count()));
        const Triangle& tri = mesh.triangles[t];
        const Vec3f c = (mesh.positions[tri[0]] + mesh.positions[tri[1]] + mesh.positions[tri[2]]) * (1.0f / 3.0f);
        rays.push_back(with_skip_triangle(make_ray(c, rng.in_box(1.0f) * scale), t));
        break;
      }
    }
  }

  std::vector<std::uint8_t> occ(rays.size());
  std::vector<Hit> hits(rays.size());
  tracer->occluded(rays, occ);
  tracer->intersect(rays, hits);

  int compared = 0, occluded_count = 0, id_mismatch_equal_t = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const BruteForce ref = brute_force(mesh, rays[i]);
    if (ref.ambiguous) continue;
    ++compared;
    occluded_count += ref.occluded;
    ASSERT_EQ(occ[i] != 0, ref.occluded) << "ray " << i;
    ASSERT_EQ(hits[i].hit(), ref.occluded) << "ray " << i;
    if (!ref.occluded) continue;
    const double tol = 1e-6 * std::abs(ref.t) + 1e-12;
    ASSERT_NEAR(hits[i].t, ref.t, tol) << "ray " << i;
    if (hits[i].triangle != ref.triangle) {
      ++id_mismatch_equal_t;  // two triangles at the same t (within tolerance): either is right
      continue;
    }
    // The reported barycentrics reproduce the hit point.
    const Triangle& tri = mesh.triangles[hits[i].triangle];
    const Vec3d p = to_double(mesh.positions[tri[0]]) * (1.0 - hits[i].u - hits[i].v) +
                    to_double(mesh.positions[tri[1]]) * hits[i].u + to_double(mesh.positions[tri[2]]) * hits[i].v;
    const Vec3d expect = to_double(rays[i].origin) + to_double(rays[i].dir) * ref.t;
    ASSERT_NEAR(length(p - expect), 0.0, 1e-5) << "ray " << i;
  }
  RecordProperty("compared", compared);
  RecordProperty("occluded", occluded_count);
  RecordProperty("id_mismatch_equal_t", id_mismatch_equal_t);
  // The comparison must cover most rays, with plenty of both outcomes.
  EXPECT_GE(compared, kRays * 95 / 100);
  EXPECT_GE(occluded_count, compared / 10);
  EXPECT_LE(occluded_count, compared * 9 / 10);
  EXPECT_LE(id_mismatch_equal_t, 5);
}

TEST(CgalTracer, IntersectHitsExactlyWhenOccludedDoesOnRaysAlongMeshEdges) {
  // A bumpy grid; every window runs along a mesh edge a → b, starting just off a. These
  // graze the two triangles of the edge, where CGAL's constructions disagree with its exact
  // predicates unless the tracer reconciles them: intersect must still hit exactly when
  // occluded does, and only a triangle holding the edge.
  constexpr unsigned n = 24;
  Mesh mesh = grid_plane(n);
  Rng rng(5);
  for (Vec3f& p : mesh.positions) p.z = rng.uniformf(0.0f, 0.05f);
  const auto tracer = check::make_cgal_tracer(mesh);
  std::vector<Ray> rays;
  std::vector<std::array<std::uint32_t, 2>> edges;
  for (const Triangle& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      for (const auto& [from, to] : {std::array{a, b}, std::array{b, a}}) {
        const Vec3f d = mesh.positions[to] - mesh.positions[from];
        rays.push_back(make_ray(mesh.positions[from], d, 1e-4f, 1.0f - 1e-4f));
        edges.push_back({from, to});
        rays.push_back(make_ray(mesh.positions[from], d, 1e-4f));
        edges.push_back({kInvalid, kInvalid});  // unlimited: may go on to hit anything
      }
    }
  std::vector<std::uint8_t> occ(rays.size());
  std::vector<Hit> hits(rays.size());
  tracer->occluded(rays, occ);
  tracer->intersect(rays, hits);
  std::size_t hit_count = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(hits[i].hit(), occ[i] != 0) << "ray " << i;
    if (!hits[i].hit()) continue;
    ++hit_count;
    ASSERT_GE(hits[i].t, rays[i].tnear);
    ASSERT_LE(hits[i].t, rays[i].tfar);
    if (edges[i][0] != kInvalid) {
      EXPECT_TRUE(incident(mesh, hits[i].triangle, edges[i][0]) && incident(mesh, hits[i].triangle, edges[i][1]))
          << "ray " << i;
    }
  }
  EXPECT_EQ(rays.size(), std::size_t(2 * n * n) * 12);
  EXPECT_GT(hit_count, rays.size() / 10);
}

TEST(CgalTracer, ConcurrentCallsOnOneTracerAgreeWithASingleThread) {
  Rng rng(7);
  std::vector<std::uint32_t> fan_centres;
  const Mesh mesh = random_soup(rng, fan_centres);
  const auto tracer = check::make_cgal_tracer(mesh);
  std::vector<Ray> rays;
  for (int i = 0; i < 4000; ++i) rays.push_back(make_ray(rng.in_box(1.5f), rng.in_box(1.0f)));
  std::vector<Hit> reference(rays.size());
  std::vector<std::uint8_t> reference_occ(rays.size());
  tracer->intersect(rays, reference);
  tracer->occluded(rays, reference_occ);

  constexpr int kThreads = 4;
  std::vector<std::vector<Hit>> hits(kThreads, std::vector<Hit>(rays.size()));
  std::vector<std::vector<std::uint8_t>> occ(kThreads, std::vector<std::uint8_t>(rays.size()));
  {
    std::vector<std::jthread> threads;
    for (int k = 0; k < kThreads; ++k)
      threads.emplace_back([&, k] {
        tracer->intersect(rays, hits[k]);
        tracer->occluded(rays, occ[k]);
      });
  }
  for (int k = 0; k < kThreads; ++k) {
    EXPECT_EQ(occ[k], reference_occ) << "thread " << k;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_EQ(hits[k][i].triangle, reference[i].triangle) << "thread " << k << " ray " << i;
      ASSERT_EQ(hits[k][i].t, reference[i].t) << "thread " << k << " ray " << i;
    }
  }
  EXPECT_GT(std::count(reference_occ.begin(), reference_occ.end(), 1), 100);
}

// --- A real scanned mesh -----------------------------------------------------------------

/// A minimal OFF reader (vertices, then polygons fan-triangulated), enough for the
/// libcgal-demo meshes; the project's importer is tested on its own.
Mesh read_off(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  // Strip comments, then read whitespace-separated tokens.
  std::stringstream text;
  for (std::string line; std::getline(in, line);) text << line.substr(0, line.find('#')) << '\n';
  std::string magic;
  std::size_t nv = 0, nf = 0, ne = 0;
  text >> magic >> nv >> nf >> ne;
  if (magic != "OFF" || !text) throw std::runtime_error(path.string() + ": not an OFF file");
  std::vector<Vec3f> positions(nv);
  for (Vec3f& p : positions) text >> p.x >> p.y >> p.z;
  std::vector<Triangle> triangles;
  for (std::size_t f = 0; f < nf; ++f) {
    std::size_t k = 0;
    text >> k;
    std::vector<std::uint32_t> idx(k);
    for (std::uint32_t& i : idx) text >> i;
    for (std::size_t i = 1; i + 1 < k; ++i) triangles.push_back({idx[0], idx[i], idx[i + 1]});
    // Colours or other trailing numbers on the face line are ignored.
    std::string rest;
    std::getline(text, rest);
  }
  if (!text) throw std::runtime_error(path.string() + ": truncated");
  for (const Triangle& t : triangles)
    for (std::uint32_t i : t)
      if (i >= nv) throw std::runtime_error(path.string() + ": index out of range");
  return make_mesh(std::move(positions), std::move(triangles));
}

TEST(CgalTracer, ArmadilloRaysFromOutsideTowardTheCentreAllHit) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  const Mesh mesh = read_off(path);
  ASSERT_GT(mesh.triangle_count(), 10000u);
  Aabb box;
  for (const Vec3f& p : mesh.positions) box.extend(p);
  const auto tracer = check::make_cgal_tracer(mesh);

  // Origins on a sphere around the box, one diagonal out from its centre, each aimed at the
  // centre, which lies inside the armadillo's body: every ray must cross the surface.
  Rng rng(11);
  const Vec3f centre = box.center();
  const float radius = box.diagonal();
  std::vector<Ray> rays;
  for (int i = 0; i < 10000; ++i) {
    Vec3f u;
    do u = rng.in_box(1.0f);
    while (dot(u, u) > 1.0f || dot(u, u) < 1e-4f);
    const Vec3f origin = centre + normalize(u) * radius;
    rays.push_back(make_ray(origin, centre - origin));
  }
  std::vector<std::uint8_t> occ(rays.size());
  std::vector<Hit> hits(rays.size());
  tracer->occluded(rays, occ);
  tracer->intersect(rays, hits);
  EXPECT_EQ(std::count(occ.begin(), occ.end(), 1), 10000);
  int hit = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    if (!hits[i].hit()) continue;
    ++hit;
    // The first hit comes before the centre (t < 1) and no nearer than the box (the origin
    // is a diagonal away from the centre, every point of the box at most half a diagonal).
    EXPECT_LT(hits[i].t, 1.0f) << i;
    EXPECT_GT(hits[i].t, 0.49f) << i;
    EXPECT_LT(hits[i].triangle, mesh.triangle_count());
  }
  EXPECT_EQ(hit, 10000);
}

}  // namespace
}  // namespace quadvis
