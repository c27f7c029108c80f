// The quad-BVH and binary BVH: watertightness, edge cases, tree shape, determinism.
#include "bvh/build_binned_sah.hpp"
#include "bvh/primitives.hpp"
#include "bvh/traverse.hpp"
#include "geometry/triangle_watertight.hpp"
#include "support/brute_force.hpp"
#include "support/meshes.hpp"
#include "support/primitive_arrays.hpp"
#include "support/rays.hpp"
#include "support/real_meshes.hpp"
#include "support/run.hpp"
#include "support/tracers.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>

namespace quadvis {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

Mesh unit_cube() {
  return test::make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},
                         {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                          {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {0, 4, 7}, {0, 7, 3}});
}

Ray ray(Vec3f o, Vec3f d, float tnear = 0.0f, float tfar = kInf) {
  Ray r;
  r.origin = o;
  r.dir = d;
  r.tnear = tnear;
  r.tfar = tfar;
  return r;
}

std::size_t count_hits(const Tracer& tracer, const std::vector<Ray>& rays) {
  std::vector<std::uint8_t> occ(rays.size());
  tracer.occluded(rays, occ);
  std::size_t n = 0;
  for (auto o : occ) n += o;
  return n;
}

// Every tracer answers exactly as brute force on a given ray set (hit/miss, triangle, t).
void expect_same_as_brute_force(const Tracer& tracer, const Mesh& mesh, const std::vector<Ray>& rays) {
  const test::BruteForceTracer brute(mesh);
  std::vector<std::uint8_t> occ(rays.size()), occ_ref(rays.size());
  std::vector<Hit> hit(rays.size()), hit_ref(rays.size());
  tracer.occluded(rays, occ);
  tracer.intersect(rays, hit);
  brute.occluded(rays, occ_ref);
  brute.intersect(rays, hit_ref);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(occ[i], occ_ref[i]) << tracer.name() << " ray " << i;
    ASSERT_EQ(hit[i].triangle, hit_ref[i].triangle) << tracer.name() << " ray " << i;
    if (hit[i].hit()) {
      ASSERT_EQ(hit[i].t, hit_ref[i].t) << tracer.name() << " ray " << i;
    }
  }
}

class EveryTracer : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryTracer, EmptyMeshNeverHits) {
  const Mesh mesh;
  const auto tracer = test::make_tracer(GetParam(), mesh);
  EXPECT_FALSE(tracer->occluded(ray({0, 0, 0}, {0, 0, 1})));
  EXPECT_FALSE(tracer->intersect(ray({0, 0, 0}, {0, 0, 1})).hit());
}

TEST_P(EveryTracer, OneTriangleHitAtAnalyticPoint) {
  const Mesh mesh = test::make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}});
  const auto tracer = test::make_tracer(GetParam(), mesh);
  const Hit h = tracer->intersect(ray({0.25f, 0.5f, 2.0f}, {0, 0, -1}));
  ASSERT_TRUE(h.hit());
  EXPECT_EQ(h.triangle, 0u);
  EXPECT_FLOAT_EQ(h.t, 2.0f);
  EXPECT_FLOAT_EQ(h.u, 0.25f);  // weight of vertex 1 = x
  EXPECT_FLOAT_EQ(h.v, 0.5f);   // weight of vertex 2 = y
  EXPECT_FALSE(tracer->occluded(ray({0.25f, 0.5f, 2.0f}, {0, 0, -1}, 0.0f, 1.5f)));   // segment too short
  EXPECT_TRUE(tracer->occluded(ray({0.25f, 0.5f, 2.0f}, {0, 0, -1}, 0.0f, 2.0f)));    // tfar inclusive
  EXPECT_FALSE(tracer->occluded(ray({0.25f, 0.5f, 2.0f}, {0, 0, -1}, 2.5f, kInf)));   // tnear past the hit
  EXPECT_FALSE(tracer->occluded(ray({0.75f, 0.75f, 2.0f}, {0, 0, -1})));              // outside the triangle
}

TEST_P(EveryTracer, AllDegenerateMeshNeverHits) {
  // Collinear and coincident vertices: zero area, kept out of every tree.
  const Mesh mesh = test::make_mesh({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {1, 1, 1}},
                                    {{0, 1, 2}, {3, 3, 3}, {0, 0, 1}});
  const auto tracer = test::make_tracer(GetParam(), mesh);
  EXPECT_FALSE(tracer->occluded(ray({1, 0, 1}, {0, 0, -1})));
  EXPECT_FALSE(tracer->occluded(ray({1, -1, 0}, {0, 1, 0})));
}

TEST_P(EveryTracer, BadRaysMissWithoutCrashing) {
  const Mesh mesh = unit_cube();
  const auto tracer = test::make_tracer(GetParam(), mesh);
  const std::vector<Ray> bad{
      ray({0.5f, 0.5f, -1}, {0, 0, 1}, 2.0f, 1.0f),    // tnear > tfar
      ray({kNaN, 0.5f, -1}, {0, 0, 1}),                // NaN origin
      ray({0.5f, 0.5f, -1}, {0, kNaN, 1}),             // NaN direction
      ray({0.5f, 0.5f, -1}, {0, 0, 1}, kNaN, kInf),    // NaN tnear
      ray({0.5f, 0.5f, -1}, {0, 0, 0}),                // zero direction
      ray({0.5f, 0.5f, -1}, {0, 0, kInf}),             // infinite direction
  };
  EXPECT_EQ(count_hits(*tracer, bad), 0u);
  std::vector<Hit> hits(bad.size());
  tracer->intersect(bad, hits);
  for (const Hit& h : hits) EXPECT_FALSE(h.hit());
}

// geometry::traceable and prepare_watertight work on several lanes at once; their answers must
// be the scalar definitions', bit for bit, whatever value sits in whichever component.
const float kSpecials[] = {0.0f, -0.0f, 1.0f, -2.5f, std::numeric_limits<float>::denorm_min(),
                           -std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), kInf, -kInf, kNaN};

/// Component k of a ray: origin x, y, z, dir x, y, z, tnear, tfar.
float& component(Ray& r, int k) {
  Vec3f& v = k < 3 ? r.origin : r.dir;
  switch (k) {
    case 0: case 3: return v.x;
    case 1: case 4: return v.y;
    case 2: case 5: return v.z;
    case 6: return r.tnear;
    default: return r.tfar;
  }
}

TEST(WatertightRay, TraceableIsTheScalarDefinitionForSpecialValuesInAnyTwoComponents) {
  const auto finite = [](Vec3f v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
  const auto reference = [&](const Ray& r) {
    return finite(r.dir) && (r.dir.x != 0.0f || r.dir.y != 0.0f || r.dir.z != 0.0f) && finite(r.origin) &&
           !std::isnan(r.tnear) && !std::isnan(r.tfar) && r.tnear <= r.tfar;
  };
  std::size_t accepted = 0, refused = 0;
  // On a zero direction (traceable only when a special value makes it nonzero) and a valid one.
  for (const Vec3f dir : {Vec3f{0, 0, 0}, Vec3f{0, 1, 0}})
    for (int k1 = 0; k1 < 8; ++k1)
      for (int k2 = k1; k2 < 8; ++k2)
        for (float v1 : kSpecials)
          for (float v2 : kSpecials) {
            Ray r = ray({0.5f, 0.25f, -1.0f}, dir, 0.0f, 1.0f);
            component(r, k1) = v1;
            component(r, k2) = v2;
            const bool expected = reference(r);
            ASSERT_EQ(geometry::traceable(r), expected)
                << "components " << k1 << ", " << k2 << " = " << v1 << ", " << v2 << " on dir y " << dir.y;
            (expected ? accepted : refused)++;
          }
  EXPECT_GT(accepted, 1000u);
  EXPECT_GT(refused, 1000u);
}

/// f(ray) for a ray of each of the 1000 directions whose components are special values, until an
/// assertion in f fails.
template <class F>
void for_each_special_direction(F f) {
  for (float x : kSpecials)
    for (float y : kSpecials)
      for (float z : kSpecials) {
        f(ray({1.0f, -2.0f, 3.0f}, {x, y, z}, 0.125f, 8.0f));
        if (::testing::Test::HasFatalFailure()) return;
      }
}
constexpr std::size_t kTraceableSpecialDirections = 7 * 7 * 7 - 2 * 2 * 2;  // finite components, not all zero

TEST(WatertightRay, ShearConstantsAreTheScalarDivisionsForEveryDirectionOfSpecialComponents) {
  std::size_t checked = 0;
  for_each_special_direction([&](const Ray& r) {
    const geometry::WatertightRay w = geometry::prepare_watertight(r);
    ASSERT_EQ(w.valid, geometry::traceable(r));
    if (!w.valid) return;
    const float d[3] = {r.dir.x, r.dir.y, r.dir.z};
    const float ax = std::fabs(d[0]), ay = std::fabs(d[1]), az = std::fabs(d[2]);
    const int kz = (ax > ay) ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
    int kx = (kz + 1) % 3, ky = (kx + 1) % 3;
    if (d[kz] < 0.0f) std::swap(kx, ky);
    ASSERT_EQ(w.kz, kz);
    ASSERT_EQ(w.kx, kx);
    ASSERT_EQ(w.ky, ky);
    const float sx = d[kx] / d[kz], sy = d[ky] / d[kz], sz = 1.0f / d[kz];
    ASSERT_EQ(std::memcmp(&w.sx, &sx, sizeof sx), 0) << d[0] << " " << d[1] << " " << d[2];
    ASSERT_EQ(std::memcmp(&w.sy, &sy, sizeof sy), 0) << d[0] << " " << d[1] << " " << d[2];
    ASSERT_EQ(std::memcmp(&w.sz, &sz, sizeof sz), 0) << d[0] << " " << d[1] << " " << d[2];
    ASSERT_TRUE(w.origin == r.origin && w.tnear == r.tnear && w.tfar == r.tfar);
    ++checked;
  });
  EXPECT_EQ(checked, kTraceableSpecialDirections);
}

TEST(WatertightRay, BoxTestReciprocalsAreTheScalarDivisionsForEveryDirectionOfSpecialComponents) {
  // BoxRay divides the three components at once; the packets (traverse_packet.hpp) divide one at
  // a time, and a ray must get the same boxes either way.
  std::size_t checked = 0;
  for_each_special_direction([&](const Ray& r) {
    if (!geometry::traceable(r)) return;
    const bvh::BoxRay<simd::VFloat4<simd::Scalar>, bvh::WideNode4> br(r);
    const simd::VFloat4<simd::Scalar> got[] = {br.ix, br.iy, br.iz, br.fx, br.fy, br.fz};
    const float d[3] = {r.dir.x, r.dir.y, r.dir.z};
    for (int k = 0; k < 6; ++k) {
      const float inv = 1.0f / d[k % 3];
      const float want = k < 3 ? inv : inv * bvh::kRobustFarScale;
      for (int lane = 0; lane < 4; ++lane)
        ASSERT_EQ(std::memcmp(&got[k].v[lane], &want, sizeof want), 0) << d[0] << " " << d[1] << " " << d[2] << " k " << k;
    }
    ++checked;
  });
  EXPECT_EQ(checked, kTraceableSpecialDirections);
}

TEST_P(EveryTracer, AxisAlignedRaysThroughVerticesAndEdgesOfAGridAllHit) {
  // Rays along -z with two zero direction components (infinite reciprocals), aimed at the
  // vertices, edge midpoints and cell centres of a plane grid: every one hits at t = 1.
  const Mesh mesh = scenes::grid_plane(8, 1.0f);
  const auto tracer = test::make_tracer(GetParam(), mesh);
  std::vector<Ray> rays;
  for (int i = 0; i <= 16; ++i)
    for (int j = 0; j <= 16; ++j) rays.push_back(ray({i / 16.0f, j / 16.0f, 1.0f}, {0, 0, -1}));
  std::vector<Hit> hits(rays.size());
  tracer->intersect(rays, hits);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_TRUE(hits[i].hit()) << "ray " << i << " at " << rays[i].origin.x << "," << rays[i].origin.y;
    EXPECT_EQ(hits[i].t, 1.0f);
  }
  expect_same_as_brute_force(*tracer, mesh, rays);
}

TEST_P(EveryTracer, RaysInTrianglePlanesAndOnBoxFacesAgreeWithBruteForce) {
  // Rays lying in the cube's face planes, running along its edges, starting exactly on its
  // faces (and on the BVH's box faces, which coincide with them), with zero direction components.
  const Mesh mesh = unit_cube();
  const auto tracer = test::make_tracer(GetParam(), mesh);
  std::vector<Ray> rays;
  const float coords[] = {-0.5f, 0.0f, 0.25f, 0.5f, 1.0f, 1.5f};
  const Vec3f dirs[] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, 0, -1}, {1, 1, 0}, {1, 0, 1}, {0, 1, 1}};
  for (float a : coords)
    for (float b : coords)
      for (float c : coords)
        for (Vec3f d : dirs) rays.push_back(ray({a, b, c}, d));
  expect_same_as_brute_force(*tracer, mesh, rays);
  // A ray from a point on the face x = 0, into the cube: hits that face at t = 0 and, with the
  // window past it, the far face at t = 1.
  EXPECT_EQ(tracer->intersect(ray({0, 0.5f, 0.5f}, {1, 0, 0})).t, 0.0f);
  EXPECT_EQ(tracer->intersect(ray({0, 0.5f, 0.5f}, {1, 0, 0}, 1e-3f, kInf)).t, 1.0f);
}

TEST_P(EveryTracer, SkipRuleIgnoresTrianglesAroundTheSourceVertex) {
  // From every vertex of a flat grid, rays in the upper hemisphere and along the plane never
  // hit the plane (it is the surface they leave); without the skip rule they hit at t = 0.
  const Mesh mesh = scenes::grid_plane(6, 1.0f);
  const auto tracer = test::make_tracer(GetParam(), mesh);
  std::vector<Ray> rays;
  std::uint64_t seed = 1;
  for (std::uint32_t v = 0; v < mesh.positions.size(); ++v)
    for (int k = 0; k < 16; ++k) {
      Vec3f d = test::random_direction(seed);
      d.z = std::fabs(d.z);
      Ray r = ray(mesh.positions[v], d);
      r.skip_vertex = v;
      rays.push_back(r);
    }
  EXPECT_EQ(count_hits(*tracer, rays), 0u);
  for (Ray& r : rays) r.skip_vertex = kInvalid;
  EXPECT_EQ(count_hits(*tracer, rays), rays.size());
  // skip_triangle: from a triangle's centroid downwards, only that triangle is skipped.
  const Mesh two_layers = test::make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, -1}, {1, 0, -1}, {0, 1, -1}},
                                          {{0, 1, 2}, {3, 4, 5}});
  const auto t2 = test::make_tracer(GetParam(), two_layers);
  Ray down = ray({0.25f, 0.25f, 0.0f}, {0, 0, -1});
  down.skip_triangle = 0;
  const Hit h = t2->intersect(down);
  EXPECT_EQ(h.triangle, 1u);
  EXPECT_EQ(h.t, 1.0f);
}

TEST_P(EveryTracer, SkipRuleGoesByPositionSoUnweldedSeamsAndCoincidentLayersAreSkipped) {
  // Two coincident unwelded layers at z = 0 above a plane at z = -1: from every vertex of the
  // layers, rays up meet nothing (every triangle with a corner there is skipped, whichever
  // copy of the vertex it uses), rays down meet the plane below. Naming a vertex by index
  // only would leave the other copies' triangles to be hit at t = 0.
  const test::SeamScene scene = test::seam_scene(4);
  const auto tracer = test::make_tracer(GetParam(), scene.mesh);
  std::vector<Ray> up, down;
  std::uint64_t seed = 7;
  for (std::uint32_t v = 0; v < scene.top_vertices; ++v)
    for (int k = 0; k < 8; ++k) {
      Vec3f d = test::random_direction(seed);
      d.z = std::fabs(d.z) + 0.01f;
      Ray r = ray(scene.mesh.positions[v], d);
      r.skip_vertex = v;
      up.push_back(r);
      r.dir = {0.5f * d.x, 0.5f * d.y, -1.0f};  // meets z = -1 within [-0.5, 1.5]²
      down.push_back(r);
    }
  EXPECT_EQ(count_hits(*tracer, up), 0u);
  std::vector<Hit> hits(down.size());
  tracer->intersect(down, hits);
  for (std::size_t i = 0; i < down.size(); ++i) {
    ASSERT_TRUE(hits[i].hit()) << i;
    EXPECT_GE(hits[i].triangle, scene.top_triangles) << i;
    EXPECT_NEAR(down[i].origin.z + hits[i].t * down[i].dir.z, -1.0f, 1e-5f) << i;
  }
  expect_same_as_brute_force(*tracer, scene.mesh, up);
  expect_same_as_brute_force(*tracer, scene.mesh, down);
  // A skip_vertex that is no vertex of the mesh skips nothing: the layers are hit at t = 0.
  for (Ray& r : up) r.skip_vertex = std::uint32_t(scene.mesh.positions.size());
  EXPECT_EQ(count_hits(*tracer, up), up.size());
}

TEST_P(EveryTracer, SliversFarFromTheOriginGiveTAsAccurateAsTheVerticesAllow) {
  // Long thin triangles (wall strips of interior scenes) hit near the ray's origin at an
  // oblique angle: in float, the watertight test's edge functions lose their digits to
  // cancellation and t was seen 1e-3 off. The error, measured across the plane, must stay
  // within a few roundings of the vertices' distance from the origin (as `check` measures).
  std::uint64_t seed = 11;
  std::vector<Vec3f> p;
  std::vector<Triangle> t;
  std::vector<Ray> rays;
  std::vector<double> exact;
  for (int k = 0; k < 200; ++k) {
    const Vec3f o = 3.0f * test::random_direction(seed);
    const Vec3f axis = test::random_direction(seed), side0 = test::random_direction(seed);
    const Vec3f side = normalize(cross(axis, side0));
    const Vec3f hit = o + 0.05f * test::random_direction(seed);  // the point the ray aims at
    const float width = 1e-3f;
    const auto base = std::uint32_t(p.size());
    p.push_back(hit - 2.5f * axis);
    p.push_back(hit + 2.5f * axis + width * side);
    p.push_back(hit + 2.5f * axis - width * side);
    t.push_back({base, base + 1, base + 2});
    Ray r = ray(o, hit - o);
    // Exact t of the ray with the triangle's plane, in double from the float inputs.
    const Vec3d a = to_double(p[base]), b = to_double(p[base + 1]), c = to_double(p[base + 2]);
    const Vec3d od = to_double(o), d = to_double(r.dir);
    const Vec3d n = cross(b - a, c - a);
    exact.push_back(dot(n, a - od) / dot(n, d));
    rays.push_back(r);
  }
  // One triangle per mesh: the others would block.
  for (std::size_t k = 0; k < rays.size(); ++k) {
    const Mesh mesh = test::make_mesh({p[3 * k], p[3 * k + 1], p[3 * k + 2]}, {{0, 1, 2}});
    const auto tracer = test::make_tracer(GetParam(), mesh);
    const Hit h = tracer->intersect(rays[k]);
    ASSERT_TRUE(h.hit()) << k;
    const Vec3d a = to_double(mesh.positions[0]), b = to_double(mesh.positions[1]), c = to_double(mesh.positions[2]);
    const Vec3d o = to_double(rays[k].origin), d = to_double(rays[k].dir);
    const Vec3d n = cross(b - a, c - a);
    const double across = std::fabs((double(h.t) - exact[k]) * dot(n, d)) / length(n);
    const double M = std::max({length(a - o), length(b - o), length(c - o)});
    EXPECT_LE(across, 8.0 * 0x1p-24 * M) << k << " t " << h.t << " exact " << exact[k];
  }
}

TEST_P(EveryTracer, ClosedTorusIsWatertightFromOutsideAndInside) {
  const float R = 1.0f;
  const Mesh mesh = scenes::torus(R, 0.3f, 96, 48);
  ASSERT_TRUE(mesh.diagnostics.closed());
  const auto tracer = test::make_tracer(GetParam(), mesh);
  const auto outside = test::rays_at_vertices_and_edges(mesh, true, 3);
  ASSERT_GT(outside.size(), mesh.positions.size());
  EXPECT_EQ(count_hits(*tracer, outside), outside.size());
  // From the centre line of the tube, exactly at every vertex and edge midpoint: the ray
  // leaves the closed surface right there, so it must hit there.
  std::vector<Vec3f> targets(mesh.positions.begin(), mesh.positions.end());
  for (const Triangle& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) targets.push_back((mesh.positions[t[k]] + mesh.positions[t[(k + 1) % 3]]) * 0.5f);
  std::vector<Ray> inside;
  for (const Vec3f& p : targets) {
    const float u = std::atan2(p.y, p.x);
    const Vec3f centre{R * std::cos(u), R * std::sin(u), 0.0f};
    inside.push_back(ray(centre, p - centre));
  }
  const auto random_inside = test::rays_from_point({R, 0.0f, 0.0f}, 50'000, 4);
  inside.insert(inside.end(), random_inside.begin(), random_inside.end());
  EXPECT_EQ(count_hits(*tracer, inside), inside.size());
  std::vector<Hit> hits(inside.size());
  tracer->intersect(inside, hits);
  std::size_t misses = 0;
  for (const Hit& h : hits) misses += !h.hit();
  EXPECT_EQ(misses, 0u);
  // The targeted ones hit at the surface point they aim at (t = 1, within rounding).
  for (std::size_t i = 0; i < targets.size(); ++i) ASSERT_NEAR(hits[i].t, 1.0f, 1e-5f) << "ray " << i;
}

TEST_P(EveryTracer, ClosedRealMeshIsWatertightAtEveryVertexAndEdge) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  const Mesh mesh = io::read_mesh(path);
  ASSERT_EQ(mesh.diagnostics.boundary_edges, 0u);
  const auto tracer = test::make_tracer(GetParam(), mesh);
  const auto rays = test::rays_at_vertices_and_edges(mesh, true, 5);
  ASSERT_GT(rays.size(), 90'000u);  // of 26,002 vertices + 78,000 edges, those not on a silhouette
  EXPECT_EQ(count_hits(*tracer, rays), rays.size());
  std::vector<Hit> hits(rays.size());
  tracer->intersect(rays, hits);
  std::size_t misses = 0;
  for (const Hit& h : hits) misses += !h.hit();
  EXPECT_EQ(misses, 0u);
}

INSTANTIATE_TEST_SUITE_P(Tracers, EveryTracer, ::testing::ValuesIn(test::tracer_names()), [](const auto& info) {
  std::string n = info.param;
  for (char& c : n)
    if (c == '-') c = '_';
  return n;
});

TEST(Qbvh, AgreesWithBvh2AndScalarKernelsOnEveryRayOfARealMesh) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  const Mesh mesh = io::read_mesh(path);
  auto rays = test::random_rays(mesh, 100'000, 11);
  const auto more = test::rays_at_vertices_and_edges(mesh, false, 12);
  rays.insert(rays.end(), more.begin(), more.end());
  const auto bvh2 = Bvh2::build(mesh);
  std::vector<Hit> ref(rays.size());
  bvh2->intersect(rays, ref);
  std::vector<std::uint8_t> ref_occ(rays.size());
  bvh2->occluded(rays, ref_occ);
  for (Isa isa : available_isas()) {
    const auto q = Qbvh::build(mesh, {}, isa);
    std::vector<Hit> hits(rays.size());
    std::vector<std::uint8_t> occ(rays.size());
    q->intersect(rays, hits);
    q->occluded(rays, occ);
    std::size_t diff = 0;
    for (std::size_t i = 0; i < rays.size(); ++i)
      diff += occ[i] != ref_occ[i] || hits[i].triangle != ref[i].triangle ||
              std::memcmp(&hits[i].t, &ref[i].t, sizeof(float)) != 0 ||
              std::memcmp(&hits[i].u, &ref[i].u, sizeof(float)) != 0;
    EXPECT_EQ(diff, 0u) << isa_name(isa);
  }
}

TEST(Qbvh, IsShallowerAndSmallerThanBvh2) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  const Mesh mesh = io::read_mesh(path);
  const auto q = Qbvh::build(mesh);
  const auto b = Bvh2::build(mesh);
  const BvhStats& qs = q->stats();
  const BvhStats& bs = b->stats();
  EXPECT_EQ(qs.triangles, 52000u);
  EXPECT_EQ(bs.triangles, 52000u);
  // The quad-BVH's SAH counts a leaf's cost in 4-wide tests, so its leaves are fuller.
  EXPECT_LE(qs.mean_leaf_size, 4.0);
  EXPECT_GT(qs.mean_leaf_size, 1.5 * bs.mean_leaf_size);
  EXPECT_LT(qs.node_bytes + qs.triangle_bytes, bs.node_bytes + bs.triangle_bytes);
  EXPECT_LT(qs.max_leaf_depth, bs.max_leaf_depth * 2 / 3);
  EXPECT_LT(qs.mean_leaf_depth, bs.mean_leaf_depth * 0.6);
  EXPECT_LT(qs.inner_nodes * 2, bs.inner_nodes);
  EXPECT_LT(qs.node_bytes, bs.node_bytes);
  // Fewer node visits expected per ray, at the same triangle tests.
  EXPECT_LT(qs.sah_cost, bs.sah_cost);
}

TEST(Builder, SameTreeForAnyThreadCount) {
  const Mesh mesh = test::random_soup(200'000, 99);
  const test::PrimitiveArrays prims = test::primitive_arrays(mesh);
  bvh::BinaryBvh one, many;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = bvh::build_binned_sah(prims.boxes, prims.centroids, {}, 4);
  }
  many = bvh::build_binned_sah(prims.boxes, prims.centroids, {}, 4);
  ASSERT_EQ(one.nodes.size(), many.nodes.size());
  EXPECT_EQ(std::memcmp(one.nodes.data(), many.nodes.data(), one.nodes.size() * sizeof(bvh::BinaryNode)), 0);
  EXPECT_EQ(one.prim_index, many.prim_index);
}

TEST(Builder, LeavesRespectMaxLeafSizeAndCoverEveryPrimitiveOnce) {
  const Mesh mesh = test::random_soup(5000, 3);
  const test::PrimitiveArrays prims = test::primitive_arrays(mesh);
  for (unsigned leaf : {1u, 2u, 4u, 8u, 16u}) {
    const bvh::BinaryBvh b = bvh::build_binned_sah(prims.boxes, prims.centroids, {leaf, 16}, 4);
    std::vector<int> seen(prims.boxes.size(), 0);
    for (const auto& n : b.nodes) {
      if (!n.leaf()) continue;
      EXPECT_LE(n.count, leaf);
      for (std::uint32_t i = n.index; i < n.index + n.count; ++i) ++seen[b.prim_index[i]];
    }
    for (int s : seen) ASSERT_EQ(s, 1);
    // Any leaf size gives the same answers.
    const auto q = Qbvh::build(mesh, {leaf, 16});
    expect_same_as_brute_force(*q, mesh, test::random_rays(mesh, 2000, leaf));
  }
}

TEST(Builder, CoincidentCentroidsStillSplitIntoSmallLeaves) {
  // 1000 copies of one triangle: no SAH split exists; the median fallback must still split.
  std::vector<Vec3f> p;
  std::vector<Triangle> t;
  for (std::uint32_t i = 0; i < 1000; ++i) {
    p.insert(p.end(), {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    t.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  const Mesh mesh = test::make_mesh(p, t);
  const auto q = Qbvh::build(mesh);
  EXPECT_EQ(q->stats().triangles, 1000u);
  EXPECT_LE(q->stats().mean_leaf_size, 4.0);
  const Hit h = q->intersect(ray({0.2f, 0.2f, 1.0f}, {0, 0, -1}));
  EXPECT_EQ(h.triangle, 0u);  // ties broken by the lower id
}

// A path this CPU cannot run is refused with an error, not run into an illegal instruction: for a
// build and for a load. (On a CPU with every path only the unknown value is refused.)
TEST(Isa, APathThisCpuCannotRunIsRefused) {
  const Mesh mesh = scenes::icosphere(1);
  const test::TempDir dir;
  save_qbvh(*Qbvh::build(mesh, {}, Isa::scalar), dir / "t.qbvh");
  for (const Isa isa : {Isa::scalar, Isa::sse41, Isa::avx2, Isa(7)}) {
    if (isa_available(isa)) {
      EXPECT_EQ(Qbvh::build(mesh, {}, isa)->isa(), isa);
      EXPECT_EQ(load_qbvh(mesh, dir / "t.qbvh", isa)->isa(), isa);
      continue;
    }
    for (const auto& make : {std::function<void()>([&] { (void)Qbvh::build(mesh, {}, isa); }),
                             std::function<void()>([&] { (void)load_qbvh(mesh, dir / "t.qbvh", isa); })}) {
      try {
        make();
        ADD_FAILURE() << "expected std::invalid_argument for " << isa_name(isa);
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("kernels cannot run on this CPU"), std::string::npos) << e.what();
      }
    }
  }
}

TEST(Isa, EnvironmentForcesThePathAndRejectsUnknownNames) {
  ::setenv("QUADVIS_ISA", "scalar", 1);
  EXPECT_EQ(default_isa(), Isa::scalar);
  ::setenv("QUADVIS_ISA", "avx9000", 1);
  try {
    default_isa();
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("QUADVIS_ISA=avx9000"), std::string::npos);
  }
  ::unsetenv("QUADVIS_ISA");
  EXPECT_EQ(default_isa(), available_isas().back());
}

}  // namespace
}  // namespace quadvis
