// The cross-check's own machinery (check.hpp): the grazing/genuine classifier on hand-built
// rays with known distances, compare_tracers against deliberately broken tracers (proof that
// the check can fail, and fails for the right triangle), determinism, and the check's ray sets.
//
// Exit status 1 of `quadvis check` cannot be forced through the CLI with a correct tracer;
// the broken tracers here are what proves that a genuine disagreement is found and counted.

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/check.hpp>
#include <quadvis/mesh.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <set>
#include <vector>

namespace quadvis {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kU = check::kFloatUnitRoundoff;

Mesh make_mesh(std::vector<Vec3f> positions, std::vector<Triangle> triangles) {
  Mesh mesh;
  mesh.positions = std::move(positions);
  for (const Triangle& t : triangles) mesh.add_polygon(t.data(), 3);
  return mesh;
}

/// The unit square in z = 0 split along its diagonal (0,0)–(1,1): triangle 0 below it
/// (0,0,0) (1,0,0) (1,1,0), triangle 1 above it (0,0,0) (1,1,0) (0,1,0).
Mesh split_square() {
  return make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}});
}

Ray down_from(float x, float y, float tfar = kInf) {
  Ray r;
  r.origin = {x, y, 1.0f};
  r.dir = {0, 0, -1};
  r.tfar = tfar;
  return r;
}

// --- the classifier -----------------------------------------------------------------------

TEST(CheckClassify, RayExactlyThroughASharedEdgeIsGrazing) {
  const Mesh mesh = split_square();
  const Ray ray = down_from(0.5f, 0.5f);  // (0.5, 0.5) lies on the diagonal edge
  for (std::uint32_t t : {0u, 1u}) {
    const check::Proximity p = check::proximity(mesh, ray, t, 1.0);
    EXPECT_EQ(p.distance, 0.0) << "triangle " << t;
    EXPECT_EQ(p.nearest, check::Feature::edge);
    EXPECT_EQ(check::classify(p), check::Classification::grazing);
  }
}

TEST(CheckClassify, RayExactlyThroughAVertexIsGrazingAtThatVertex) {
  const Mesh mesh = split_square();
  const check::Proximity p = check::proximity(mesh, down_from(1.0f, 0.0f), 0, 1.0);
  EXPECT_EQ(p.distance, 0.0);
  EXPECT_EQ(p.nearest, check::Feature::vertex);
  EXPECT_EQ(check::classify(p), check::Classification::grazing);
}

TEST(CheckClassify, RayThroughTheCentreIsGenuineAtTheInradiusDistance) {
  const Mesh mesh = split_square();
  // Centroid of triangle 0 is (2/3, 1/3); the nearest side is x = 1 or y = 0, at 1/3, and the
  // diagonal at (1/3)/√2. A float centroid is off by an ulp: compare loosely.
  const check::Proximity p = check::proximity(mesh, down_from(2.0f / 3.0f, 1.0f / 3.0f), 0, 1.0);
  EXPECT_NEAR(p.distance, (1.0 / 3.0) / std::sqrt(2.0), 1e-7);
  EXPECT_EQ(p.nearest, check::Feature::edge);
  // M = max(|vertex|, |origin|) + |t·dir| = 1 + 1.
  EXPECT_EQ(p.magnitude, 2.0);
  EXPECT_GT(p.ulps(), 1e6);
  EXPECT_EQ(check::classify(p), check::Classification::genuine);
}

TEST(CheckClassify, ToleranceIsKUlpsOfTheMagnitude) {
  const Mesh mesh = split_square();
  // Rays parallel to the edge y = 0 of triangle 0, just outside it, at distances of 16 and
  // 64 ulps of M = 2: within and beyond k = 32.
  for (const double ulps : {16.0, 64.0}) {
    const float y = -static_cast<float>(ulps * kU * 2.0);  // a power of two: exact in float
    const check::Proximity p = check::proximity(mesh, down_from(0.75f, y), 0, 1.0);
    EXPECT_DOUBLE_EQ(p.ulps(), ulps);
    EXPECT_EQ(check::classify(p), ulps <= check::kGrazingUlps ? check::Classification::grazing
                                                              : check::Classification::genuine);
  }
}

TEST(CheckClassify, ToleranceScalesWithTheCoordinates) {
  // The same geometry moved to x = 2^20, where floats are 2^-3 apart: an offset of 2^-14 from
  // the edge is a fraction of an ulp of M ≈ 2^20, so rounding can decide it.
  Mesh mesh = split_square();
  scenes::transform(mesh, 1.0f, {1048576.0f, 0, 0});
  const check::Proximity p = check::proximity(mesh, down_from(1048576.75f, -0x1p-14f), 0, 1.0);
  EXPECT_DOUBLE_EQ(p.distance, 0x1p-14);
  EXPECT_LT(p.ulps(), 1.0);
  EXPECT_EQ(check::classify(p), check::Classification::grazing);
}

TEST(CheckClassify, EdgeNearTheLineButOutsideTheWindowDoesNotCount) {
  const Mesh mesh = split_square();
  // The ray ends at z = 0.75, a quarter of the way down: it passes the diagonal (and, 0.5
  // away, the sides) only beyond tfar, and its end point is 0.75 above the square.
  const check::Proximity p = check::proximity(mesh, down_from(0.5f, 0.5f, 0.25f), 0, 1.0);
  EXPECT_EQ(p.edge_distance, 0.0);
  EXPECT_DOUBLE_EQ(p.distance, 0.75);
  EXPECT_EQ(p.nearest, check::Feature::window_end);
  EXPECT_EQ(check::classify(p), check::Classification::genuine);
}

TEST(CheckClassify, SegmentEndingOnTheInsideIsGrazingAtTheWindowEnd) {
  const Mesh mesh = split_square();
  const check::Proximity p = check::proximity(mesh, down_from(0.75f, 0.25f, 1.0f), 0, 1.0);
  EXPECT_EQ(p.distance, 0.0);
  EXPECT_EQ(p.nearest, check::Feature::window_end);
  EXPECT_EQ(check::classify(p), check::Classification::grazing);
}

TEST(CheckClassify, RayInTheTrianglesPlaneIsGrazing) {
  const Mesh mesh = split_square();
  Ray r;
  r.origin = {-1.0f, 0.25f, 0.0f};
  r.dir = {1, 0, 0};
  const check::Proximity p = check::proximity(mesh, r, 0);
  EXPECT_EQ(p.distance, 0.0);
  EXPECT_EQ(check::classify(p), check::Classification::grazing);
}

TEST(CheckClassify, TDifferenceIsMeasuredAcrossThePlane) {
  const Mesh mesh = split_square();
  Ray r;
  r.origin = {0.5f, 0.25f, 1.0f};
  r.dir = {3.0f, 0.0f, -4.0f};  // |dir| = 5, cosine to the normal 4/5; hits at t = 1/4
  // M = 1 + |t·dir| = 2 (+ the t difference). Hits 2^-24 apart in t are 4·2^-24 apart across
  // the plane, 2 ulps of M: grazing. 2^-16 apart are 512 ulps: genuine.
  const check::Proximity near = check::t_proximity(mesh, r, 0, 0.25, 0.25 + 0x1p-24);
  EXPECT_EQ(near.nearest, check::Feature::oblique);
  EXPECT_DOUBLE_EQ(near.distance, 4.0 * 0x1p-24);
  EXPECT_NEAR(near.ulps(), 2.0, 1e-6);
  EXPECT_EQ(check::classify(near), check::Classification::grazing);
  const check::Proximity far = check::t_proximity(mesh, r, 0, 0.25, 0.25 + 0x1p-16);
  EXPECT_DOUBLE_EQ(far.distance, 4.0 * 0x1p-16);
  EXPECT_NEAR(far.ulps(), 512.0, 0.1);
  EXPECT_EQ(check::classify(far), check::Classification::genuine);
}

TEST(CheckClassify, UnknownTriangleIsGenuine) {
  EXPECT_EQ(check::classify(check::Proximity{}), check::Classification::genuine);
}

// --- compare_tracers against test doubles --------------------------------------------------

/// A tracer that answers through another but never sees one triangle, made degenerate in a
/// private copy of the mesh (zero-area triangles are never hit): the deliberately broken tracer.
class DroppedTriangleTracer final : public Tracer {
public:
  DroppedTriangleTracer(const Mesh& mesh, std::uint32_t dropped) : mesh_(mesh) {
    Triangle& t = mesh_.triangles[dropped];
    t = {t[0], t[0], t[0]};
    inner_ = Qbvh::build(mesh_);
  }
  using Tracer::intersect;
  using Tracer::occluded;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override { inner_->occluded(rays, out); }
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override { inner_->intersect(rays, out); }
  std::string name() const override { return "qbvh-dropping-one"; }

private:
  Mesh mesh_;
  std::unique_ptr<Qbvh> inner_;
};

/// A tracer whose closest hits are 0.1% too far: wrong in t only.
class LongTTracer final : public Tracer {
public:
  explicit LongTTracer(const Tracer& inner) : inner_(inner) {}
  using Tracer::intersect;
  using Tracer::occluded;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override { inner_.occluded(rays, out); }
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override {
    inner_.intersect(rays, out);
    for (Hit& h : out)
      if (h.hit()) h.t *= 1.001f;
  }
  std::string name() const override { return "qbvh-long-t"; }

private:
  const Tracer& inner_;
};

/// A tracer that says every ray is occluded but finds no closest hit where there is none.
class AlwaysOccludedTracer final : public Tracer {
public:
  explicit AlwaysOccludedTracer(const Tracer& inner) : inner_(inner) {}
  using Tracer::intersect;
  using Tracer::occluded;
  void occluded(std::span<const Ray>, std::span<std::uint8_t> out) const override {
    std::fill(out.begin(), out.end(), std::uint8_t{1});
  }
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override { inner_.intersect(rays, out); }
  std::string name() const override { return "always-occluded"; }

private:
  const Tracer& inner_;
};

TEST(CheckCompare, TracerMissingATriangleAtItsCentreIsGenuine) {
  const Mesh mesh = split_square();
  const auto oracle = check::make_cgal_tracer(mesh);
  const DroppedTriangleTracer broken(mesh, 0);
  const std::vector<Ray> rays = {down_from(0.75f, 0.25f), down_from(0.25f, 0.75f)};
  const check::Agreement a = check::compare_tracers(broken, *oracle, mesh, rays);
  EXPECT_EQ(a.rays, 2u);
  EXPECT_EQ(a.occlusion_agree, 1u);  // the ray over triangle 1 still hits
  EXPECT_EQ(a.genuine, 1u);
  EXPECT_EQ(a.grazing, 0u);
  ASSERT_EQ(a.worst.size(), 1u);
  const check::Disagreement& d = a.worst.front();
  EXPECT_EQ(d.ray, 0u);
  EXPECT_EQ(d.kind, check::DisagreementKind::occlusion);
  EXPECT_EQ(d.classification, check::Classification::genuine);
  EXPECT_FALSE(d.fast_occluded);
  EXPECT_TRUE(d.oracle_occluded);
  EXPECT_FALSE(d.fast_hit.hit());
  EXPECT_EQ(d.oracle_hit.triangle, 0u);
  EXPECT_EQ(d.contested.triangle, 0u);
  EXPECT_EQ(d.contested.distance, 0.25);  // to the sides y = 0 and x = 1
}

TEST(CheckCompare, TracerDroppingOneTriangleOfAClosedMeshIsCaughtOnThatTriangle) {
  const Mesh mesh = scenes::icosphere(3);
  const std::uint32_t dropped = 77;
  const auto oracle = check::make_cgal_tracer(mesh);
  const DroppedTriangleTracer broken(mesh, dropped);
  const check::CheckRays set = check::make_check_rays(mesh, {60000, 7});
  const check::Agreement a = check::compare_tracers(broken, *oracle, mesh, set.rays);
  EXPECT_GT(a.genuine, 0u);
  ASSERT_FALSE(a.worst.empty());
  EXPECT_EQ(a.worst.front().classification, check::Classification::genuine);
  for (const check::Disagreement& d : a.worst) {
    if (d.classification != check::Classification::genuine) continue;  // grazing ones follow
    EXPECT_EQ(d.contested.triangle, dropped) << "ray " << d.ray;
    EXPECT_EQ(d.oracle_hit.triangle, dropped);
  }
  // Through a hole in a closed sphere, a ray that should stop on the dropped triangle goes on
  // to the far side (closest_triangle) or, leaving the sphere, sees nothing (occlusion).
  std::set<check::DisagreementKind> kinds;
  for (const auto& d : a.worst)
    if (d.classification == check::Classification::genuine) kinds.insert(d.kind);
  EXPECT_TRUE(kinds.count(check::DisagreementKind::closest_triangle) || kinds.count(check::DisagreementKind::occlusion));
  // The same rays through the intact tree: nothing genuine.
  const auto fine = Qbvh::build(mesh);
  EXPECT_EQ(check::compare_tracers(*fine, *oracle, mesh, set.rays).genuine, 0u);
}

TEST(CheckCompare, WrongTOnTheRightTriangleIsGenuine) {
  const Mesh mesh = scenes::torus(2.0f, 0.5f, 48, 24);
  const auto oracle = check::make_cgal_tracer(mesh);
  const auto fast = Qbvh::build(mesh);
  const LongTTracer broken(*fast);
  const check::CheckRays set = check::make_check_rays(mesh, {6000, 3});
  const check::Agreement a = check::compare_tracers(broken, *oracle, mesh, set.family(check::RayFamily::segments));
  EXPECT_EQ(a.occlusion_agree, a.rays);
  EXPECT_GT(a.genuine, 0u);
  EXPECT_LT(a.t_agree, a.rays);
  EXPECT_GT(a.max_t_rel_error, 9e-4);
  ASSERT_FALSE(a.worst.empty());
  EXPECT_EQ(a.worst.front().kind, check::DisagreementKind::t);
  EXPECT_EQ(a.worst.front().classification, check::Classification::genuine);
  // 0.1% of t, measured against the distance to the triangle's farthest vertex (at least the
  // hit's distance, a little more on a triangle seen at an angle).
  EXPECT_LE(a.worst.front().t_relative_error, 1e-3 + 1e-6);
  EXPECT_GT(a.worst.front().t_relative_error, 9e-4);
}

TEST(CheckCompare, OcclusionWithoutAnyClosestHitIsGenuineWithNoTriangle) {
  const Mesh mesh = split_square();
  const auto oracle = check::make_cgal_tracer(mesh);
  const auto fast = Qbvh::build(mesh);
  const AlwaysOccludedTracer broken(*fast);
  Ray away = down_from(0.5f, 0.5f);
  away.dir = {0, 0, 1};  // up, away from the square
  const check::Agreement a = check::compare_tracers(broken, *oracle, mesh, std::vector<Ray>{away});
  EXPECT_EQ(a.genuine, 1u);
  ASSERT_EQ(a.worst.size(), 1u);
  EXPECT_EQ(a.worst[0].contested.triangle, kInvalid);
  EXPECT_EQ(a.worst[0].contested.nearest, check::Feature::none);
}

TEST(CheckCompare, RayThroughTheSharedEdgeIsATieNotADisagreement) {
  const Mesh mesh = split_square();
  const auto oracle = check::make_cgal_tracer(mesh);
  const auto fast = Qbvh::build(mesh);
  const check::Agreement a = check::compare_tracers(*fast, *oracle, mesh, std::vector<Ray>{down_from(0.5f, 0.5f)});
  EXPECT_EQ(a.closest_agree, 1u);
  EXPECT_EQ(a.t_agree, 1u);
  EXPECT_EQ(a.disagreements(), 0u);
  // The watertight rule names the lowest id; whichever the oracle names, it is agreement.
  EXPECT_EQ(fast->intersect(down_from(0.5f, 0.5f)).triangle, 0u);
}

TEST(CheckCompare, ATracerAgreesWithItself) {
  const Mesh mesh = scenes::city_block(2, 10.0f, 12);
  const auto fast = Qbvh::build(mesh);
  const check::CheckRays set = check::make_check_rays(mesh, {9000, 5});
  const check::Agreement a = check::compare_tracers(*fast, *fast, mesh, set.rays);
  EXPECT_EQ(a.rays, 9000u);
  EXPECT_EQ(a.occlusion_agree, a.rays);
  EXPECT_EQ(a.closest_agree, a.rays);
  EXPECT_EQ(a.t_agree, a.rays);
  EXPECT_EQ(a.ties, 0u);
  EXPECT_EQ(a.max_t_rel_error, 0.0);
  EXPECT_TRUE(a.worst.empty());
}

bool same_disagreement(const check::Disagreement& a, const check::Disagreement& b) {
  return a.ray == b.ray && a.kind == b.kind && a.classification == b.classification &&
         a.contested.triangle == b.contested.triangle && a.contested.distance == b.contested.distance;
}

TEST(CheckCompare, ResultIsTheSameForAnyThreadCount) {
  const Mesh mesh = scenes::torus(2.0f, 0.5f, 64, 32);
  const auto oracle = check::make_cgal_tracer(mesh);
  const DroppedTriangleTracer broken(mesh, 100);  // some genuine and some grazing cases to order
  const check::CheckRays set = check::make_check_rays(mesh, {30000, 11});
  check::CompareOptions opt;
  opt.chunk = 256;
  check::Agreement one, two;
  tbb::task_arena(1).execute([&] { one = check::compare_tracers(broken, *oracle, mesh, set.rays, opt); });
  tbb::task_arena(2).execute([&] { two = check::compare_tracers(broken, *oracle, mesh, set.rays, opt); });
  EXPECT_GT(one.genuine, 0u);
  EXPECT_EQ(one.occlusion_agree, two.occlusion_agree);
  EXPECT_EQ(one.closest_agree, two.closest_agree);
  EXPECT_EQ(one.t_agree, two.t_agree);
  EXPECT_EQ(one.grazing, two.grazing);
  EXPECT_EQ(one.genuine, two.genuine);
  EXPECT_EQ(one.max_t_rel_error, two.max_t_rel_error);
  ASSERT_EQ(one.worst.size(), two.worst.size());
  for (std::size_t i = 0; i < one.worst.size(); ++i) EXPECT_TRUE(same_disagreement(one.worst[i], two.worst[i])) << i;
}

TEST(CheckCompare, AccumulateAddsCountsAndMergesTheWorstInOrder) {
  const Mesh mesh = scenes::icosphere(2);
  const auto oracle = check::make_cgal_tracer(mesh);
  const DroppedTriangleTracer broken(mesh, 5);
  const check::CheckRays set = check::make_check_rays(mesh, {12000, 2});
  const check::Agreement whole = check::compare_tracers(broken, *oracle, mesh, set.rays);
  check::Agreement total;
  for (check::RayFamily f : check::kRayFamilies) {
    const auto part = check::compare_tracers(broken, *oracle, mesh, set.family(f));
    check::accumulate(total, part, set.begin[static_cast<std::size_t>(f)], 20);
  }
  EXPECT_EQ(total.rays, whole.rays);
  EXPECT_EQ(total.occlusion_agree, whole.occlusion_agree);
  EXPECT_EQ(total.closest_agree, whole.closest_agree);
  EXPECT_EQ(total.ties, whole.ties);
  EXPECT_EQ(total.t_agree, whole.t_agree);
  EXPECT_EQ(total.grazing, whole.grazing);
  EXPECT_EQ(total.genuine, whole.genuine);
  EXPECT_EQ(total.max_t_rel_error, whole.max_t_rel_error);
  ASSERT_EQ(total.worst.size(), whole.worst.size());
  for (std::size_t i = 0; i < total.worst.size(); ++i) EXPECT_TRUE(same_disagreement(total.worst[i], whole.worst[i])) << i;
}

// --- the ray sets --------------------------------------------------------------------------

bool same_bits(const std::vector<Ray>& a, const std::vector<Ray>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(Ray)) != 0) return false;
  return true;
}

TEST(CheckRays, FamiliesSplitTheCountAndTheSeedDecidesTheRays) {
  const Mesh mesh = scenes::torus(2.0f, 0.5f, 32, 16);
  const check::CheckRays a = check::make_check_rays(mesh, {10001, 4});
  EXPECT_EQ(a.rays.size(), 10001u);
  EXPECT_EQ(a.family(check::RayFamily::ao).size(), 3335u);  // the remainder goes to the first
  EXPECT_EQ(a.family(check::RayFamily::segments).size(), 3333u);
  EXPECT_EQ(a.family(check::RayFamily::aimed).size(), 3333u);
  EXPECT_TRUE(same_bits(a.rays, check::make_check_rays(mesh, {10001, 4}).rays));
  EXPECT_FALSE(same_bits(a.rays, check::make_check_rays(mesh, {10001, 5}).rays));
}

TEST(CheckRays, AoFamilyIsWhatTheAoQueryTraces) {
  const Mesh mesh = scenes::icosphere(2);
  const check::CheckRays set = check::make_check_rays(mesh, {3000, 9, 16});
  AoOptions ao;
  ao.samples = 16;
  ao.seed = 9;
  const AoRayGenerator gen(mesh, ao);
  const auto family = set.family(check::RayFamily::ao);
  ASSERT_EQ(family.size(), 1000u);
  std::set<std::uint32_t> vertices;
  std::vector<Ray> expected(16);
  for (std::size_t i = 0; i < family.size(); i += 16) {
    const std::uint32_t v = family[i].skip_vertex;
    ASSERT_LT(v, mesh.vertex_count());
    vertices.insert(v);
    gen.rays(v, expected);
    for (std::size_t k = 0; k < 16 && i + k < family.size(); ++k)
      EXPECT_EQ(std::memcmp(&family[i + k], &expected[k], sizeof(Ray)), 0) << "ray " << i + k;
  }
  EXPECT_EQ(vertices.size(), 63u);  // ⌈1000 / 16⌉ distinct vertices
}

TEST(CheckRays, AoFamilyRaisesTheSamplesOnSmallMeshes) {
  const Mesh mesh = split_square();  // 4 vertices
  const check::CheckRays set = check::make_check_rays(mesh, {300, 1, 8});
  const auto family = set.family(check::RayFamily::ao);
  EXPECT_EQ(family.size(), 100u);
  std::set<std::uint32_t> vertices;
  for (const Ray& r : family) vertices.insert(r.skip_vertex);
  EXPECT_EQ(vertices.size(), 4u);
}

TEST(CheckRays, SegmentsStayInTheGrownBox) {
  const Mesh mesh = scenes::well(1.0f, 2.0f, 32);
  const Aabb box = bounds(mesh);
  const Vec3f grow = box.extent() * 0.25f;
  const check::CheckRays set = check::make_check_rays(mesh, {3000, 1});
  for (const Ray& r : set.family(check::RayFamily::segments)) {
    EXPECT_EQ(r.tnear, 0.0f);
    EXPECT_EQ(r.tfar, 1.0f);
    for (const Vec3f p : {r.origin, r.origin + r.dir})
      for (int k = 0; k < 3; ++k) {
        EXPECT_GE(p[k], box.lo[k] - grow[k] * 1.0001f);
        EXPECT_LE(p[k], box.hi[k] + grow[k] * 1.0001f);
      }
  }
}

TEST(CheckRays, AimedRaysComeFromFarAndPassThroughAVertexOrAnEdgeMidpoint) {
  const Mesh mesh = scenes::icosphere(1);
  const Aabb box = bounds(mesh);
  std::vector<Vec3f> targets(mesh.positions);
  for (const Triangle& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) targets.push_back((mesh.positions[t[k]] + mesh.positions[t[(k + 1) % 3]]) * 0.5f);
  const check::CheckRays set = check::make_check_rays(mesh, {600, 1});
  for (const Ray& r : set.family(check::RayFamily::aimed)) {
    EXPECT_EQ(r.tfar, kInf);
    EXPECT_NEAR(length(r.origin - box.center()), 2.0f * box.diagonal(), 1e-4f);
    // origin + dir is the target up to the rounding of dir = target − origin.
    const Vec3f end = r.origin + r.dir;
    double best = 1e9;
    for (const Vec3f& t : targets) best = std::min<double>(best, length(end - t));
    EXPECT_LT(best, 1e-5);  // a few ulps of the origin's magnitude, far below an edge's length
  }
}

}  // namespace
}  // namespace quadvis
