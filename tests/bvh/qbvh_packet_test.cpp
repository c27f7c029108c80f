// Qbvh::occluded_from_origin (packets of rays sharing an origin, traverse_packet.hpp) against
// Qbvh::occluded (the single-ray kernel) bit for bit, for every ISA this CPU runs: the scalar
// reference instantiates the packet loop too, so its logic is tested on any CPU, and the AVX2
// packets wherever the CPU has AVX2.
#include "support/meshes.hpp"
#include "support/rays.hpp"
#include "support/real_meshes.hpp"

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace quadvis {
namespace {

struct Counts {
  std::size_t rays = 0, occluded = 0;
};

// Traces `rays` through occluded() and occluded_from_origin() of a Qbvh per ISA; every answer
// must be the same. Returns the counts of the first ISA, so callers can assert that the rays
// test something (both answers occur).
Counts expect_packets_match_single_rays(const Mesh& mesh, const std::vector<Ray>& rays, const std::string& what,
                                        const BuildOptions& options = {}) {
  Counts counts;
  counts.rays = rays.size();
  bool first = true;
  for (Isa isa : available_isas()) {
    const auto bvh = Qbvh::build(mesh, options, isa);
    std::vector<std::uint8_t> single(rays.size(), 7), packet(rays.size(), 9);
    bvh->occluded(rays, single);
    bvh->occluded_from_origin(rays, packet);
    std::size_t diff = 0, first_diff = rays.size();
    for (std::size_t i = 0; i < rays.size(); ++i)
      if (single[i] != packet[i]) {
        if (!diff) first_diff = i;
        ++diff;
      }
    EXPECT_EQ(diff, 0u) << what << ", " << bvh->name() << ": first at ray " << first_diff << " (single "
                        << (first_diff < rays.size() ? int(single[first_diff]) : -1) << ")";
    if (first) {
      for (std::uint8_t o : single) counts.occluded += o;
      first = false;
    }
  }
  return counts;
}

// occluded() and occluded_from_origin() must both answer 1 for every ray.
void expect_every_ray_occluded(const Qbvh& bvh, const std::vector<Ray>& rays, const std::string& what) {
  std::vector<std::uint8_t> single(rays.size(), 0), packet(rays.size(), 0);
  bvh.occluded(rays, single);
  bvh.occluded_from_origin(rays, packet);
  std::size_t single_missed = 0, packet_missed = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    single_missed += single[i] == 0;
    packet_missed += packet[i] == 0;
  }
  EXPECT_EQ(single_missed, 0u) << what << ", " << bvh.name() << ": of " << rays.size() << " rays";
  EXPECT_EQ(packet_missed, 0u) << what << ", " << bvh.name() << ": of " << rays.size() << " rays";
}

void expect_both_answers(const Counts& c, const std::string& what) {
  EXPECT_GT(c.occluded, 0u) << what << ": no ray occluded, the test would prove little";
  EXPECT_LT(c.occluded, c.rays) << what << ": every ray occluded, the test would prove little";
}

std::vector<Ray> ao_rays(const Mesh& mesh, unsigned samples, bool per_face, std::size_t stride = 1) {
  AoOptions opt;
  opt.samples = samples;
  opt.per_face = per_face;
  const AoRayGenerator gen(mesh, opt);
  std::vector<Ray> rays, point(samples);
  for (std::size_t p = 0; p < gen.points(); p += stride) {
    if (!gen.casts_rays(p)) continue;
    gen.rays(p, point);
    rays.insert(rays.end(), point.begin(), point.end());
  }
  return rays;
}

TEST(QbvhPacket, AoRaysOfGeneratedScenesMatchSingleRaysPerVertexAndPerFace) {
  const std::vector<std::pair<std::string, Mesh>> scenes{
      {"city_block", scenes::city_block(3, 10.0f, 12)}, {"torus", scenes::torus(2.0f, 0.7f, 24, 12)},
      {"well", scenes::well(1.0f, 1.0f, 24)},           {"floor_with_wall", scenes::floor_with_wall(8)},
      {"open_box", scenes::open_box(6)},                {"icosphere", scenes::icosphere(2)}};
  for (const auto& [name, mesh] : scenes)
    for (bool per_face : {false, true}) {
      const std::string what = name + (per_face ? " per face" : " per vertex");
      const Counts c = expect_packets_match_single_rays(mesh, ao_rays(mesh, 64, per_face), what);
      if (name != "icosphere") expect_both_answers(c, what);  // a convex sphere's AO is 1 everywhere
    }
}

TEST(QbvhPacket, AoRaysOfRealMeshesMatchSingleRays) {
  std::size_t meshes = 0;
  for (const char* name : {"armadillo.off", "elephant.off", "cow.off", "knot1.off"}) {
    const auto path = test::real_mesh(name);
    if (!path) continue;
    const Mesh mesh = io::read_mesh(*path);
    const std::size_t stride = std::max<std::size_t>(1, mesh.vertex_count() / 1500);
    const Counts c = expect_packets_match_single_rays(mesh, ao_rays(mesh, 64, false, stride), name);
    expect_both_answers(c, name);
    // Leaves of several blocks: the packet's block loop.
    BuildOptions big;
    big.max_leaf_size = 16;
    expect_packets_match_single_rays(mesh, ao_rays(mesh, 32, false, stride * 3), std::string(name) + " leaf 16", big);
    ++meshes;
  }
  if (!meshes) GTEST_SKIP() << "no libcgal-demo mesh found (apt-get install libcgal-demo)";
}

// Runs of every length 1..70 from one vertex each (partial packets of every size), the runs back
// to back; then all in one batch so packets of a run never straddle into the next.
TEST(QbvhPacket, RunsOfOneToSeventyRaysMatchSingleRays) {
  const Mesh mesh = scenes::city_block(3, 10.0f, 12);
  std::uint64_t state = 17;
  std::vector<Ray> all;
  for (unsigned len = 1; len <= 70; ++len) {
    const std::uint32_t v = (len * 37u) % std::uint32_t(mesh.vertex_count());
    std::vector<Ray> run;
    for (unsigned k = 0; k < len; ++k) {
      Ray r;
      r.origin = mesh.positions[v];
      r.dir = test::random_direction(state);
      r.skip_vertex = v;
      run.push_back(r);
    }
    expect_packets_match_single_rays(mesh, run, "run of " + std::to_string(len));
    all.insert(all.end(), run.begin(), run.end());
  }
  expect_both_answers(expect_packets_match_single_rays(mesh, all, "runs 1..70 back to back"), "runs 1..70");
}

// Origins changing at random places, and the skip rule changing while the origin stays: each
// change must start a new packet (a ray traced with a neighbour's skip rule would hit or miss
// the triangles around the origin differently).
TEST(QbvhPacket, MixedRunsWithChangingOriginsAndSkipRulesMatchSingleRays) {
  const Mesh mesh = scenes::city_block(3, 10.0f, 12);
  std::uint64_t state = 23;
  std::vector<Ray> rays;
  std::uint32_t v = 5;
  for (int i = 0; i < 3000; ++i) {
    const std::uint64_t roll = (state = state * 6364136223846793005ull + 1442695040888963407ull) >> 33;
    if (roll % 11 == 0) v = std::uint32_t(roll % mesh.vertex_count());
    Ray r;
    r.origin = mesh.positions[v];
    r.dir = test::random_direction(state);
    switch (roll % 7) {
      case 0: r.skip_vertex = kInvalid; break;                        // same origin, no skip rule
      case 1: r.skip_triangle = std::uint32_t(roll % mesh.triangle_count()); [[fallthrough]];
      default: r.skip_vertex = v;
    }
    rays.push_back(r);
  }
  expect_both_answers(expect_packets_match_single_rays(mesh, rays, "mixed runs"), "mixed runs");

  // One origin, the skip rule alternating between its own vertex and a far one: a ray that does
  // not skip the triangles around its origin meets them at t = 0, so the two rules answer
  // differently, and a packet that mixed them (sharing the skipped lanes) would be caught.
  std::vector<Ray> alternating;
  for (std::uint32_t v = 0; v < mesh.vertex_count(); v += 7) {
    const std::uint32_t far = std::uint32_t((v + mesh.vertex_count() / 2) % mesh.vertex_count());
    if (mesh.positions[far] == mesh.positions[v]) continue;
    for (int k = 0; k < 16; ++k) {
      Ray r;
      r.origin = mesh.positions[v];
      r.dir = test::random_direction(state);
      r.skip_vertex = (k % 2) ? far : v;
      alternating.push_back(r);
    }
  }
  expect_both_answers(expect_packets_match_single_rays(mesh, alternating, "alternating skip rules"),
                      "alternating skip rules");
}

// One observer's sight lines to every vertex: one origin, per-ray tfar (just short of the target,
// as the LOS query does) and some rays with tnear > 0; the target's own faces block or not.
TEST(QbvhPacket, SegmentsFromOneObserverWithPerRayTnearTfarMatchSingleRays) {
  const Mesh mesh = scenes::city_block(3, 10.0f, 12);
  for (const Vec3f observer : {Vec3f{5.0f, 5.0f, 0.5f}, Vec3f{0.5f, 9.5f, 2.0f}, Vec3f{-3.0f, 4.0f, 6.0f}}) {
    std::vector<Ray> rays;
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      Ray r;
      r.origin = observer;
      r.dir = mesh.positions[v] - observer;
      r.tfar = (v % 3 == 0) ? 1.0f : 0.999f;
      r.tnear = (v % 5 == 0) ? 0.25f : 0.0f;
      rays.push_back(r);
    }
    expect_both_answers(expect_packets_match_single_rays(mesh, rays, "observer"), "observer");
  }
}

// Every AO ray cut off exactly at its closest hit (tfar = the hit's t; the window is closed) must
// still be occluded, by the single-ray kernel and in packets, on every ISA. On axis-aligned
// scenes the hit lies on a leaf box's plane, so the slab test's rounded entry distance and the
// hit's t tie: only the robust scale of the ray's own far bound (tfar · kRobustFarScale,
// traverse.hpp) keeps that leaf from being culled — without it 1,170 of the single rays and
// about 1,000 of the packets' miss on city_block.
TEST(QbvhPacket, RaysEndingExactlyAtTheirClosestHitAreOccludedSingleAndInPackets) {
  const std::vector<std::pair<std::string, Mesh>> scenes{{"city_block", scenes::city_block(3, 10.0f, 12)},
                                                         {"open_box", scenes::open_box(6)},
                                                         {"floor_with_wall", scenes::floor_with_wall(8)},
                                                         {"torus", scenes::torus(2.0f, 0.7f, 24, 12)}};
  for (const auto& [name, mesh] : scenes) {
    const std::vector<Ray> rays = ao_rays(mesh, 64, false);
    for (Isa isa : available_isas()) {
      const auto bvh = Qbvh::build(mesh, {}, isa);
      std::vector<Hit> hits(rays.size());
      bvh->intersect(rays, hits);
      std::vector<Ray> cut;
      for (std::size_t i = 0; i < rays.size(); ++i)
        if (hits[i].hit()) {
          Ray r = rays[i];
          r.tfar = hits[i].t;
          cut.push_back(r);
        }
      ASSERT_GT(cut.size(), 1000u) << name;
      expect_every_ray_occluded(*bvh, cut, name);
    }
  }
}

// A closed torus seen from inside its tube: every ray from its centre line leaves the closed
// surface, so every one is occluded — one aimed exactly at each vertex and edge midpoint from the
// centre-line point at its angle (a ring's vertices share that point, so they are traced as
// packets), and 50,000 in random directions from one point. Where a ray crosses the surface at a
// vertex or an edge it can leave a leaf's box at that very point: the robust scale of the far
// planes (BoxRay's and the packet's fx, fy, fz; traverse.hpp) keeps the slab test from culling
// the box there (dropped in the packets alone, 4 rays slip through on the scalar path, 6 on avx2).
TEST(QbvhPacket, EveryRayFromInsideAClosedTorusIsOccludedInPackets) {
  const float R = 1.0f;
  const Mesh mesh = scenes::torus(R, 0.3f, 96, 48);
  ASSERT_TRUE(mesh.diagnostics.closed());
  std::vector<Ray> rays;
  const auto aim = [&](Vec3f target) {
    const float u = std::atan2(target.y, target.x);
    Ray r;
    r.origin = {R * std::cos(u), R * std::sin(u), 0.0f};
    r.dir = target - r.origin;
    rays.push_back(r);
  };
  for (const Vec3f& p : mesh.positions) aim(p);
  for (const Triangle& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) aim((mesh.positions[t[k]] + mesh.positions[t[(k + 1) % 3]]) * 0.5f);
  const auto random = test::rays_from_point({R, 0.0f, 0.0f}, 50'000, 4);
  rays.insert(rays.end(), random.begin(), random.end());
  for (Isa isa : available_isas()) {
    expect_every_ray_occluded(*Qbvh::build(mesh, {}, isa), rays, "torus");
  }
}

// The packets' leaf screen (traverse_packet.hpp, kScreenBound) decides a ray against a triangle
// without the watertight test when the ray is clearly outside an edge, or clearly inside all
// three with t clearly positive; everything in its error band goes to the watertight test. Rays
// aimed at and just beside the edges and vertices of a soup's triangles, from origins 20 to
// 30,000 sizes away (the band grows with the distance), and rays from origins on and just off
// the triangles' planes (t near 0), and rays at the centroids whose [tnear, tfar] ends or starts
// just before or after the hit, must get the single-ray answers. With the edge band narrowed to
// one unit roundoff of its scale (the kernel's is 256; the rounding seen here stays below 4),
// the band of T's sign to 0, or hits counted whatever tnear and tfar, this test finds rays that
// differ.
TEST(QbvhPacket, PacketsScreenNearEdgesVerticesAndPlanesAsSingleRaysDo) {
  const Mesh mesh = test::random_soup(200, 5, 10.0f);
  const Vec3f centre{5.0f, 5.0f, 5.0f};
  std::uint64_t state = 23;
  std::vector<Ray> rays;
  const auto add = [&rays](Vec3f origin, Vec3f target, float tfar, float tnear = 0.0f) {
    Ray r;
    r.origin = origin;
    r.dir = normalize(target - origin);
    r.tnear = tnear;
    r.tfar = tfar;
    rays.push_back(r);
  };
  const float inf = std::numeric_limits<float>::infinity();
  for (const float distance : {20.0f, 1000.0f, 30000.0f})
    for (int o = 0; o < 4; ++o) {
      const Vec3f origin = centre + test::random_direction(state) * distance;
      for (const Triangle& t : mesh.triangles) {
        const Vec3f v[3] = {mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]]};
        const Vec3f n = cross(v[1] - v[0], v[2] - v[0]);
        // At the centroid, with the window ending or starting just before or after the hit.
        const Vec3f g = (v[0] + v[1] + v[2]) * (1.0f / 3.0f);
        const float at = length(g - origin);
        for (const float f : {0.0f, 1e-7f, -1e-7f, 1e-6f, -1e-6f, 1e-4f, -1e-4f}) {
          add(origin, g, at * (1.0f + f));
          add(origin, g, inf, at * (1.0f + f));
        }
        for (int e = 0; e < 3; ++e) {
          const Vec3f p = v[e], q = v[(e + 1) % 3], mid = (p + q) * 0.5f;
          const Vec3f inward = normalize(cross(n, q - p)) * length(q - p);  // in the plane, into the triangle
          add(origin, p, inf);
          add(origin, mid, inf);
          for (const float off : {1e-2f, 1e-4f, 1e-5f, 1e-6f, 1e-7f})
            for (const float side : {1.0f, -1.0f}) {
              add(origin, mid + inward * (side * off), inf);
              add(origin, p + (inward - (q - p)) * (side * off), (o & 1) ? inf : distance * 2.0f);
            }
        }
      }
    }
  const Counts far = expect_packets_match_single_rays(mesh, rays, "aimed at edges and vertices");
  expect_both_answers(far, "aimed at edges and vertices");

  rays.clear();
  for (std::size_t i = 0; i < mesh.triangles.size(); i += 4) {
    const Triangle& t = mesh.triangles[i];
    const Vec3f a = mesh.positions[t[0]], b = mesh.positions[t[1]], c = mesh.positions[t[2]];
    const Vec3f normal = normalize(cross(b - a, c - a));
    for (const float h : {0.0f, 1e-7f, -1e-7f, 1e-6f, -1e-6f, 1e-4f}) {
      const Vec3f origin = a * 0.3f + b * 0.3f + c * 0.4f + normal * h;
      for (int k = 0; k < 48; ++k) {
        Ray r;
        r.origin = origin;
        r.dir = test::random_direction(state);
        rays.push_back(r);
      }
    }
  }
  const Counts near = expect_packets_match_single_rays(mesh, rays, "from the triangles' planes");
  expect_both_answers(near, "from the triangles' planes");
}

// The screen's other inputs: a skip_triangle that the rays clearly hit (it must stay excluded);
// directions of any length, mixed within a packet (the bounds scale with the packet's largest
// component); and soups at 2^-90 to 2^60. Each fails with, in turn, the skipped lanes counted
// as hits, the bound taken for unit directions, and the bound taken from the packet's smallest
// component.
TEST(QbvhPacket, ScreenedPacketsWithSkipTrianglesAnyDirectionLengthAndExtremeScalesMatchSingleRays) {
  std::mt19937_64 rng(31);
  const auto uniform = [&rng] { return test::uniform(rng); };
  const auto scaled = [](const Mesh& m, float s) {
    std::vector<Vec3f> p = m.positions;
    for (Vec3f& x : p) x = x * s;
    return test::make_mesh(std::move(p), m.triangles);
  };
  const Mesh soup = test::random_soup(60, 9, 20.0f);
  // Rays from `origin` aimed at points of each triangle's plane: inside it, up to half its size
  // beyond it, and within 10^-7..10^-5 of its size beside an edge (the screen's band); the
  // direction scaled by 2^e with e uniform in [lo, hi) per ray; skip_triangle set to the
  // aimed-at triangle on request.
  const auto aimed = [&](const Mesh& mesh, Vec3f origin, float lo, float hi, bool skip_aimed) {
    std::vector<Ray> rays;
    for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
      const Triangle& tri = mesh.triangles[t];
      const Vec3f a = mesh.positions[tri[0]], b = mesh.positions[tri[1]], c = mesh.positions[tri[2]];
      for (int k = 0; k < 16; ++k) {
        float wa = 0.2f + 0.6f * uniform(), wb = (1.0f - wa) * uniform();
        if (k % 4 == 1) wa = 2.0f * uniform() - 0.5f, wb = 2.0f * uniform() - 0.5f;
        if (k % 4 >= 2) wb = 1.0f - wa + (k % 4 == 2 ? 1.0f : -1.0f) * std::pow(10.0f, -7.0f + 2.0f * uniform());
        Ray r;
        r.origin = origin;
        r.dir = (a * wa + b * wb + c * (1.0f - wa - wb) - origin) * std::exp2(lo + (hi - lo) * uniform());
        if (skip_aimed) r.skip_triangle = t;
        rays.push_back(r);
      }
    }
    return rays;
  };
  const Vec3f far{-30.0f, 7.0f, 3.0f};
  Counts c = expect_packets_match_single_rays(soup, aimed(soup, far, 0.0f, 0.0f, true), "skip_triangle aimed at");
  expect_both_answers(c, "skip_triangle aimed at");
  for (const auto& [lo, hi] : {std::pair{-30.0f, 30.0f}, std::pair{-6.0f, -6.0f}, std::pair{12.0f, 12.0f},
                               std::pair{-130.0f, -21.0f}}) {
    const std::string what = "directions 2^" + std::to_string(int(lo)) + "..2^" + std::to_string(int(hi));
    c = expect_packets_match_single_rays(soup, aimed(soup, far, lo, hi, false), what);
    expect_both_answers(c, what);
  }
  for (const float s : {0x1p-90f, 0x1p-60f, 0x1p50f, 0x1p60f}) {
    const Mesh mesh = scaled(soup, s);
    const std::string what = "soup scaled by " + std::to_string(std::log2(s));
    c = expect_packets_match_single_rays(mesh, aimed(mesh, far * s, 0.0f, 0.0f, false), what);
    expect_both_answers(c, what);
  }
}

// Random adversarial packets, many small rounds: a soup of slivers, needles and triangles sharing
// vertices at a random scale; origins far away, just off a triangle's plane, in it, next to or on
// a vertex (with its skip rule); rays in packets of one length from 2^-140 to 2^40 (or of mixed
// lengths), aimed at vertices, edges, just beside edges and inside triangles, some components
// nudged by ulps, zeroed or shrunk. Here the screen's range guards matter: without the
// direction guard (packets of lengths below 2^-20, where the watertight test's 1/d[kz] and its
// products overflow) or the vertex guard (coordinates relative to the origin below 2^-32 or
// above 2^32, where products underflow or overflow) rays differ.
TEST(QbvhPacket, RandomAdversarialPacketsMatchSingleRays) {
  std::mt19937_64 rng(41);
  const auto uniform = [&rng] { return test::uniform(rng); };
  const auto pick = [&rng](std::size_t n) { return std::size_t(rng() % n); };
  const auto pow2 = [&uniform](float lo, float hi) { return std::exp2(lo + (hi - lo) * uniform()); };
  const auto sign = [&uniform](float x) { return uniform() < 0.5f ? x : -x; };
  const auto rdir = [&uniform] { return Vec3f{2 * uniform() - 1, 2 * uniform() - 1, 2 * uniform() - 1}; };
  std::size_t rays_total = 0, occluded = 0;
  for (int round = 0; round < 300; ++round) {
    const bool extreme = round % 3 == 2;  // coordinates far below or above 1
    const float scale = !extreme ? pow2(-5, 5) : round % 2 ? pow2(-90, -33) : pow2(33, 60);
    const Vec3f centre = Vec3f{sign(pow2(-2, 12)), sign(pow2(-2, 12)), sign(pow2(-2, 12))} * scale;
    std::vector<Vec3f> positions;
    std::vector<Triangle> triangles;
    for (int t = 0; t < 24; ++t) {
      Vec3f a = centre + rdir() * scale, b = centre + rdir() * scale, c = centre + rdir() * scale;
      if (t % 4 == 1) c = a + (b - a) * uniform() + rdir() * (scale * pow2(-30, -3));  // sliver
      if (t % 4 == 2) c = a + rdir() * (scale * pow2(-30, -3));                        // needle
      if (t % 4 == 3) a = positions[pick(positions.size())];                           // shares a vertex
      const auto base = std::uint32_t(positions.size());
      positions.insert(positions.end(), {a, b, c});
      triangles.push_back({base, base + 1, base + 2});
    }
    const Mesh mesh = test::make_mesh(std::move(positions), triangles);
    std::vector<Ray> rays;
    for (int o = 0; o < 6; ++o) {
      const Triangle& t = mesh.triangles[pick(mesh.triangles.size())];
      const Vec3f a = mesh.positions[t[0]], b = mesh.positions[t[1]], c = mesh.positions[t[2]];
      const Vec3f n = normalize(cross(b - a, c - a));
      Vec3f origin = a;  // o == 4: on a vertex, with its skip rule
      if (o == 0) origin = centre + rdir() * (scale * pow2(0, 24));
      if (o == 1) origin = a + (b - a) * uniform() + (c - a) * (0.5f * uniform()) + n * sign(scale * pow2(-40, -2));
      if (o == 2) origin = a + (b - a) * (4 * uniform() - 2) + (c - a) * (4 * uniform() - 2);
      if (o == 3) origin = a + rdir() * (scale * pow2(-35, -5));
      if (!is_finite(origin)) continue;
      const bool mixed = o == 5;
      const float length = extreme ? pow2(-3, 3) : o % 2 ? pow2(-140, -21) : pow2(-15, 40);
      for (int k = 0; k < 32; ++k) {
        const Triangle& u = mesh.triangles[pick(mesh.triangles.size())];
        const Vec3f p = mesh.positions[u[pick(3)]], q = mesh.positions[u[pick(3)]], r = mesh.positions[u[pick(3)]];
        Vec3f target = p;
        if (k % 4 == 1) target = p + (q - p) * uniform();
        if (k % 4 == 2) target = p + (q - p) * uniform() + (r - p) * sign(pow2(-30, -5));
        if (k % 4 == 3) target = p * (1.0f / 3.0f) + q * (1.0f / 3.0f) + r * (1.0f / 3.0f);
        Vec3f d = target - origin;
        const float m = std::max(std::fabs(d.x), std::max(std::fabs(d.y), std::fabs(d.z)));
        if (!(m > 0.0f) || !std::isfinite(m)) continue;
        d = d * ((mixed ? pow2(-40, 40) : length) / m);
        float& comp = k % 3 == 0 ? d.x : k % 3 == 1 ? d.y : d.z;
        if (k % 5 == 1) comp = std::nextafter(comp, sign(1.0f) * std::numeric_limits<float>::infinity());
        if (k % 7 == 2) comp = sign(0.0f);
        if (k % 9 == 3) comp *= pow2(-140, -20);
        Ray ray;
        ray.origin = origin;
        ray.dir = d;
        if (o == 4) ray.skip_vertex = t[0];
        rays.push_back(ray);
      }
    }
    const Counts c = expect_packets_match_single_rays(mesh, rays, "round " + std::to_string(round));
    rays_total += c.rays;
    occluded += c.occluded;
    if (::testing::Test::HasFailure()) break;
  }
  expect_both_answers({rays_total, occluded}, "random adversarial packets");
}

// Axis-aligned geometry (every box plane of the tree is a coordinate of the mesh) seen from its
// own vertices, so origins lie exactly on box planes; directions with components exactly 0 and
// -0 make the slab distances ±inf and NaN (0 · inf), the case box_test's operand order covers.
// Directions to neighbouring vertices run along edges; to the vertex beyond, through a vertex.
TEST(QbvhPacket, ZeroAndMinusZeroDirectionsFromOriginsOnBoxPlanesMatchSingleRays) {
  const Mesh mesh = scenes::city_block(2, 8.0f, 8);
  std::vector<Ray> rays;
  const float c[] = {0.0f, -0.0f, 1.0f, -1.0f, 0.5f};
  for (std::size_t v = 0; v < mesh.vertex_count(); v += 2) {
    for (float x : c)
      for (float y : c)
        for (float z : c) {
          Ray r;
          r.origin = mesh.positions[v];
          r.dir = {x, y, z};  // all-zero: an invalid ray, which answers 0
          r.skip_vertex = (v % 6 == 0) ? kInvalid : std::uint32_t(v);
          rays.push_back(r);
        }
    for (std::size_t w = v + 1; w < mesh.vertex_count() && w < v + 40; ++w) {  // along edges, through vertices
      Ray r;
      r.origin = mesh.positions[v];
      r.dir = mesh.positions[w] - mesh.positions[v];
      r.skip_vertex = std::uint32_t(v);
      rays.push_back(r);
    }
  }
  expect_both_answers(expect_packets_match_single_rays(mesh, rays, "zero directions"), "zero directions");
  // The same rays on a grid plane: every origin on the plane z = 0 the root box is flat in.
  const Mesh plane = scenes::grid_plane(6);
  std::vector<Ray> flat;
  for (std::size_t v = 0; v < plane.vertex_count(); ++v)
    for (float x : c)
      for (float y : c)
        for (float z : c) {
          Ray r;
          r.origin = plane.positions[v];
          r.dir = {x, y, z};
          flat.push_back(r);  // no skip rule: rays in the plane or from a vertex may hit
        }
  expect_both_answers(expect_packets_match_single_rays(plane, flat, "grid plane"), "grid plane");
}

// Rays leaving face centroids skip their face (skip_triangle), and invalid rays (NaN, infinite
// or zero directions, tnear > tfar) answer 0 inside a packet as in trace().
TEST(QbvhPacket, SkipTriangleRaysAndInvalidRaysInsidePacketsMatchSingleRays) {
  const Mesh mesh = scenes::open_box(5);
  std::vector<Ray> rays = ao_rays(mesh, 16, true);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  for (std::size_t i = 3; i < rays.size(); i += 13) {
    switch (i % 4) {
      case 0: rays[i].dir.x = nan; break;
      case 1: rays[i].dir.y = inf; break;
      case 2: rays[i].dir = {}; break;
      default: rays[i].tnear = 2.0f, rays[i].tfar = 1.0f;
    }
  }
  const Counts c = expect_packets_match_single_rays(mesh, rays, "skip_triangle and invalid rays");
  expect_both_answers(c, "skip_triangle");
}

TEST(QbvhPacket, EmptyTreeAndEmptyBatchAnswerNothing) {
  Mesh empty;
  empty.positions = {{0, 0, 0}, {1, 0, 0}};
  for (Isa isa : available_isas()) {
    const auto bvh = Qbvh::build(empty, {}, isa);
    std::vector<Ray> rays(20);
    for (Ray& r : rays) r.dir = {0.0f, 0.0f, 1.0f};
    std::vector<std::uint8_t> out(rays.size(), 1);
    bvh->occluded_from_origin(rays, out);
    for (std::uint8_t o : out) EXPECT_EQ(o, 0) << bvh->name();
    bvh->occluded_from_origin(std::span<const Ray>(), std::span<std::uint8_t>());
    EXPECT_THROW(bvh->occluded_from_origin(rays, std::span<std::uint8_t>(out.data(), 3)), std::invalid_argument);
  }
  const auto bvh = Qbvh::build(scenes::grid_plane(2));
  bvh->occluded_from_origin(std::span<const Ray>(), std::span<std::uint8_t>());  // n = 0 on a real tree
}

TEST(QbvhPacket, Avx2IsOfferedAndForceableExactlyWhenTheCpuHasIt) {
  const bool cpu = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("sse4.1");
  bool listed = false;
  for (Isa isa : available_isas()) listed |= isa == Isa::avx2;
  EXPECT_EQ(listed, cpu);
  EXPECT_STREQ(isa_name(Isa::avx2), "avx2");
  ::setenv("QUADVIS_ISA", "avx2", 1);
  if (cpu) {
    EXPECT_EQ(default_isa(), Isa::avx2);
  } else {
    EXPECT_THROW(default_isa(), InputError);
  }
  ::unsetenv("QUADVIS_ISA");
  if (cpu) {
    EXPECT_EQ(default_isa(), Isa::avx2) << "the default is the best path this CPU runs";
  }
  // Which paths have a packet kernel (the bench's packet rows follow this).
  EXPECT_TRUE(traces_packets(Isa::avx2));
  EXPECT_TRUE(traces_packets(Isa::scalar));
  EXPECT_FALSE(traces_packets(Isa::sse41));
}

}  // namespace
}  // namespace quadvis
