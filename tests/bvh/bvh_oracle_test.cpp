// The quad-BVH (every kernel path) and the binary BVH against brute force, ray by ray, on
// 100,000 fixed-seed rays per mesh: generated meshes and a real scanned mesh.
#include "support/brute_force.hpp"
#include "support/meshes.hpp"
#include "support/rays.hpp"
#include "support/real_meshes.hpp"
#include "support/tracers.hpp"

#include <quadvis/io.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <map>

namespace quadvis {
namespace {

constexpr std::size_t kRays = 100'000;

struct Reference {
  Mesh mesh;
  std::vector<Ray> rays;
  std::vector<std::uint8_t> occluded;
  std::vector<Hit> hits;
};

// Meshes by name; "cow" is libcgal-demo's cow.off (a real scan-like mesh small enough for
// brute force on 100,000 rays).
std::optional<Mesh> load_mesh(const std::string& name) {
  if (name == "soup") return test::random_soup(3000, 7);
  if (name == "torus") return scenes::torus(1.0f, 0.3f, 64, 32);
  if (name == "city") return scenes::city_block(4);
  if (name == "cow") {
    const auto p = test::real_mesh("cow.off");
    if (!p) return std::nullopt;
    return io::read_mesh(*p);
  }
  return std::nullopt;
}

// The brute-force answers, computed once per mesh and shared by every tracer's test.
const Reference* reference(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Reference>> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second.get();
  auto mesh = load_mesh(name);
  if (!mesh) return nullptr;
  auto ref = std::make_unique<Reference>();
  ref->mesh = std::move(*mesh);
  ref->rays = test::random_rays(ref->mesh, kRays, 42);
  const test::BruteForceTracer brute(ref->mesh);
  ref->hits.resize(kRays);
  brute.intersect(ref->rays, ref->hits);
  // Brute force tests every triangle either way: a ray is occluded exactly when it has a
  // closest hit (same skip rule, same closed [tnear, tfar]).
  ref->occluded.resize(kRays);
  for (std::size_t i = 0; i < kRays; ++i) ref->occluded[i] = ref->hits[i].hit() ? 1 : 0;
  return (cache[name] = std::move(ref)).get();
}

bool close_rel(float a, float b, float rel) { return std::fabs(a - b) <= rel * std::fmax(std::fabs(a), std::fabs(b)); }

// One test per mesh, every tracer inside it: ctest runs each test in its own process, and
// the brute-force reference is the expensive part, so it is computed once per mesh.
class OracleTest : public ::testing::TestWithParam<std::string> {};

TEST_P(OracleTest, EveryTracerMatchesBruteForceRayByRay) {
  const std::string& mesh_name = GetParam();
  const Reference* ref = reference(mesh_name);
  if (!ref) GTEST_SKIP() << "mesh " << mesh_name << " not available (apt-get install libcgal-demo)";
  for (const std::string& tracer_name : test::tracer_names()) {
    SCOPED_TRACE(tracer_name);
    const auto tracer = test::make_tracer(tracer_name, ref->mesh);
    std::vector<std::uint8_t> occ(kRays);
    std::vector<Hit> hits(kRays);
    tracer->occluded(ref->rays, occ);
    tracer->intersect(ref->rays, hits);
    std::size_t occ_diff = 0, hit_diff = 0, id_diff = 0, t_diff = 0, n_hits = 0;
    for (std::size_t i = 0; i < kRays; ++i) {
      occ_diff += occ[i] != ref->occluded[i];
      const Hit& a = hits[i];
      const Hit& b = ref->hits[i];
      n_hits += b.hit();
      if (a.hit() != b.hit()) {
        ++hit_diff;
        continue;
      }
      if (!a.hit()) continue;
      // Same triangle, or a tie: two triangles at the same distance (within 1e-6 relative).
      if (a.triangle != b.triangle && !close_rel(a.t, b.t, 1e-6f)) ++id_diff;
      if (!close_rel(a.t, b.t, 1e-5f)) ++t_diff;
    }
    EXPECT_EQ(occ_diff, 0u);
    EXPECT_EQ(hit_diff, 0u);
    EXPECT_EQ(id_diff, 0u);
    EXPECT_EQ(t_diff, 0u);
    // The ray set must exercise both outcomes, or the comparison proves little.
    EXPECT_GT(n_hits, kRays / 20);
    EXPECT_LT(n_hits, kRays - kRays / 20);
  }
}

INSTANTIATE_TEST_SUITE_P(AllMeshes, OracleTest, ::testing::Values("soup", "torus", "city", "cow"),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace quadvis
