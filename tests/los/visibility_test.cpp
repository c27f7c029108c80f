// Visibility from viewpoints against scenes with known answers: the inside and the outside of a
// sphere, a plane seen from very far, the roofs of the city block; the bits beyond 64 viewpoints;
// agreement with line_of_sight; determinism.
#include "los_fixtures.hpp"
#include "support/run.hpp"

#include <quadvis/bvh.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/scenes.hpp>
#include <quadvis/visibility.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <bit>
#include <numeric>
#include <vector>

namespace quadvis {
namespace {

std::int64_t total(const std::vector<std::int32_t>& v) { return std::accumulate(v.begin(), v.end(), std::int64_t(0)); }

TEST(Visibility, AViewpointInsideAClosedSphereSeesNoVertexFacingOutwardButAllWithoutFacing) {
  const Mesh mesh = scenes::icosphere(4, 1.0f);
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> inside{{0, 0, 0}, {0.3f, -0.2f, 0.5f}};
  const VisibilityResult facing = visibility(*tracer, mesh, inside, {});
  EXPECT_EQ(facing.pairs, 2 * mesh.vertex_count());
  EXPECT_EQ(facing.seen, 0u);
  EXPECT_EQ(facing.traced, 0u);  // every pair fails the facing test: nothing to trace
  for (const std::int32_t c : facing.view_count) ASSERT_EQ(c, 0);
  EXPECT_EQ(facing.seen_vertices, (std::vector<std::int32_t>{0, 0}));
  // Without the facing condition the inner side is seen whole: the sphere is convex, so no other
  // triangle is between an inside point and a vertex.
  VisibilityOptions no_facing;
  no_facing.facing = false;
  const VisibilityResult all = visibility(*tracer, mesh, inside, no_facing);
  for (const std::int32_t c : all.view_count) ASSERT_EQ(c, 2);
  EXPECT_EQ(all.seen_vertices, (std::vector<std::int32_t>(2, std::int32_t(mesh.vertex_count()))));
  ASSERT_EQ(all.visible.size(), 2u);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_EQ(all.visible[1][v], 1);
}

TEST(Visibility, AViewpointOutsideASphereSeesTheCapInsideItsHorizon) {
  // From (0, 0, 5) the unit sphere's horizon is the circle z = 1/5. Vertices clearly above it are
  // seen, vertices clearly below are not — with the facing test, and without it (then the sphere
  // itself blocks them). Near the horizon the tessellation decides: the face normals around a
  // vertex stray from its direction by up to about half an edge (0.04 rad at 4 subdivisions),
  // which moves the polyhedron's horizon by up to 0.045 in z.
  const Mesh mesh = scenes::icosphere(4, 1.0f);
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> camera{{0, 0, 5}};
  VisibilityOptions no_facing;
  no_facing.facing = false;
  for (const VisibilityOptions& opt : {VisibilityOptions{}, no_facing}) {
    const VisibilityResult r = visibility(*tracer, mesh, camera, opt);
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      const float z = mesh.positions[v].z;
      if (z > 0.25f) {
        ASSERT_EQ(r.view_count[v], 1) << "vertex " << v << " z=" << z;
      }
      if (z < 0.15f) {
        ASSERT_EQ(r.view_count[v], 0) << "vertex " << v << " z=" << z;
      }
    }
    // The cap above z = 0.2 holds 40% of a sphere's area, the one above 0.155 42.25%: the share
    // of vertices seen is between (vertices are spread about evenly by area).
    EXPECT_GE(double(r.seen), 0.385 * mesh.vertex_count());
    EXPECT_LE(double(r.seen), 0.4375 * mesh.vertex_count());
  }
}

TEST(Visibility, EveryVertexOfAPlaneIsSeenFromAThousandDiagonalsAbove) {
  // Far away, the rounding of t at the vertex end exceeds the ε window; the skip of the vertex's
  // own triangles is what keeps them from blocking it.
  const Mesh mesh = scenes::grid_plane(40, 1.0f);
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> far{{0.5f, 0.5f, 1414.0f}, {-300.0f, 200.0f, 900.0f}};
  const VisibilityResult r = visibility(*tracer, mesh, far, {});
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_EQ(r.view_count[v], 2) << "vertex " << v;
  EXPECT_EQ(r.traced, 2 * mesh.vertex_count());
  // From below the plane, every vertex faces away.
  const VisibilityResult below = visibility(*tracer, mesh, std::vector<Vec3f>{{0.5f, 0.5f, -3.0f}}, {});
  EXPECT_EQ(below.seen, 0u);
}

TEST(Visibility, UnweldedSeamVerticesAreSeenFromFarAway) {
  // Two 10×10 grids side by side whose shared edge has its vertices twice (a seam left unwelded,
  // as scans and exports often have): the copy's triangles are not v's own, so only the ε window
  // at v — a ray origin — keeps them from blocking v, from 1000 diagonals as from near.
  Mesh left = scenes::grid_plane(10, 1.0f), right = scenes::grid_plane(10, 1.0f);
  scenes::transform(right, 1.0f, {1, 0, 0});
  std::vector<Vec3f> positions = left.positions;
  positions.insert(positions.end(), right.positions.begin(), right.positions.end());
  std::vector<Triangle> triangles = left.triangles;
  const auto offset = std::uint32_t(left.vertex_count());
  for (const Triangle& t : right.triangles) triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  const Mesh mesh = test::make_mesh(std::move(positions), triangles);
  const auto tracer = Qbvh::build(mesh);
  for (const float height : {2.0f, 2000.0f, 2e5f}) {
    const VisibilityResult r = visibility(*tracer, mesh, std::vector<Vec3f>{{1.0f, 0.5f, height}}, {});
    EXPECT_EQ(r.seen, mesh.vertex_count()) << "height " << height;
  }
}

TEST(Visibility, AViewpointAboveTheCitySeesEveryRoofVertex) {
  // data/city_block.off: 4×4 boxes of 8×8 cells, so 16·9·9 = 1296 roof vertices (z > 0, on a
  // face with normal +z). From (5, 5, 1000) sight lines are within 0.3° of vertical; the widest
  // height step across a 0.25 street is 4.75, which would need 3°: no roof hides another.
  const Mesh mesh = io::read_mesh(test::data_file("city_block.off"));
  const auto tracer = Qbvh::build(mesh);
  std::vector<bool> roof(mesh.vertex_count(), false);
  for (std::size_t p = 0; p < mesh.polygon_count(); ++p) {
    const std::uint32_t* idx = mesh.polygon_indices.data() + mesh.polygon_offsets[p];
    const std::size_t n = mesh.polygon_offsets[p + 1] - mesh.polygon_offsets[p];
    const Vec3f a = mesh.positions[idx[0]], b = mesh.positions[idx[1]], c = mesh.positions[idx[2]];
    const Vec3f normal = cross(b - a, c - a);
    if (a.z > 0 && normal.z > 0 && normal.x == 0 && normal.y == 0)
      for (std::size_t k = 0; k < n; ++k) roof[idx[k]] = true;
  }
  ASSERT_EQ(std::count(roof.begin(), roof.end(), true), 1296);
  const VisibilityResult r = visibility(*tracer, mesh, std::vector<Vec3f>{{5, 5, 1000}}, {});
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    if (roof[v]) {
      ASSERT_EQ(r.view_count[v], 1) << "roof vertex " << v;
    }
  }
  // A camera at street level, below every roof, sees none of the 16·7·7 = 784 roof vertices
  // inside the roofs' edges (their normal is +z: they face away); it does see the top edges of
  // the walls along its street, whose normals lean towards it.
  const VisibilityResult street = visibility(*tracer, mesh, std::vector<Vec3f>{{2.5f, 0.125f, 0.1f}}, {});
  std::size_t inner = 0, edges_seen = 0;
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    if (!roof[v]) continue;
    if (street.normals[v] == Vec3f{0, 0, 1}) {
      ++inner;
      ASSERT_EQ(street.view_count[v], 0) << "roof vertex " << v;
    } else {
      edges_seen += std::size_t(street.view_count[v]);
    }
  }
  EXPECT_EQ(inner, 784u);
  EXPECT_GT(edges_seen, 0u);
  EXPECT_GT(street.seen, edges_seen);  // and the street's own ground
}

TEST(Visibility, WithoutFacingItAgreesWithLineOfSightToEachVertex) {
  const Mesh mesh = io::read_mesh(test::data_file("city_block.off"));
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> views = test::random_points(5, {-2, -2, 0.5f}, {12, 12, 9}, 21);
  VisibilityOptions opt;
  opt.facing = false;
  const VisibilityResult r = visibility(*tracer, mesh, views, opt);
  std::vector<Segment> s;
  for (const Vec3f& c : views)
    for (const Vec3f& p : mesh.positions) s.push_back({c, p});
  const LosResult los = line_of_sight(*tracer, mesh, s, {});
  for (std::size_t k = 0; k < views.size(); ++k)
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
      ASSERT_EQ(r.visible[k][v] != 0, los.answers[k * mesh.vertex_count() + v].visible) << "viewpoint " << k << " vertex " << v;
  EXPECT_EQ(r.seen, los.visible);
}

TEST(Visibility, BeyondSixtyFourViewpointsOnlyCountsAndTheBitsInBlocks) {
  const Mesh mesh = io::read_mesh(test::data_file("city_block.off"));
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> views = test::random_points(70, {-2, -2, 0.5f}, {12, 12, 9}, 22);
  std::size_t next = 0;
  std::vector<std::int32_t> per_view(views.size(), 0);
  std::vector<std::vector<bool>> bits(mesh.vertex_count());
  const VisibilityResult r = visibility(*tracer, mesh, views, {}, [&](const VisibilityBlock& b) {
    ASSERT_EQ(b.first, next);
    ASSERT_EQ(b.words_per_vertex, 2u);
    ASSERT_EQ(b.bits.size(), b.count * 2);
    next += b.count;
    for (std::size_t i = 0; i < b.count; ++i) {
      ASSERT_EQ(b.bits[i * 2 + 1] >> 6, 0u);  // no bit beyond viewpoint 69
      for (std::size_t k = 0; k < views.size(); ++k) {
        bits[b.first + i].push_back(b.sees(i, k));
        per_view[k] += b.sees(i, k);
      }
    }
  });
  EXPECT_EQ(next, mesh.vertex_count());
  EXPECT_TRUE(r.visible.empty());
  EXPECT_EQ(r.seen_vertices, per_view);
  EXPECT_EQ(total(r.view_count), std::int64_t(r.seen));
  EXPECT_EQ(total(r.seen_vertices), std::int64_t(r.seen));
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    ASSERT_EQ(r.view_count[v], std::count(bits[v].begin(), bits[v].end(), true));
  // The same viewpoints two at a time give the same bits (≤ 64: as arrays).
  for (std::size_t k = 0; k < views.size(); k += 23) {
    const VisibilityResult one = visibility(*tracer, mesh, std::vector<Vec3f>{views[k]}, {});
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_EQ(one.visible[0][v] != 0, bits[v][k]) << k << " " << v;
  }
}

TEST(Visibility, SameResultsForOneAndTwoThreads) {
  const Mesh mesh = io::read_mesh(test::data_file("city_block.off"));
  const auto tracer = Qbvh::build(mesh);
  const std::vector<Vec3f> views = test::random_points(12, {-2, -2, 0.5f}, {12, 12, 9}, 23);
  VisibilityResult one, two;
  {
    const tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = visibility(*tracer, mesh, views, {});
  }
  {
    const tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = visibility(*tracer, mesh, views, {});
  }
  EXPECT_GT(one.seen, one.pairs / 10);
  EXPECT_EQ(one.view_count, two.view_count);
  EXPECT_EQ(one.visible, two.visible);
  EXPECT_EQ(one.seen_vertices, two.seen_vertices);
  EXPECT_EQ(one.traced, two.traced);
}

TEST(Visibility, NoViewpointsSeeNothing) {
  const Mesh mesh = test::wall();
  const auto tracer = Qbvh::build(mesh);
  const VisibilityResult r = visibility(*tracer, mesh, {}, {});
  EXPECT_EQ(r.pairs, 0u);
  EXPECT_EQ(r.view_count, (std::vector<std::int32_t>(4, 0)));
  EXPECT_TRUE(r.visible.empty());
}

}  // namespace
}  // namespace quadvis
