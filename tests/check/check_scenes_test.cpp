// `check` on the generated scenes (quadvis/scenes.hpp): every tracer under test (the quad-BVH
// on each kernel path, the binary BVH) against the CGAL oracle on the check's own rays
// (check.hpp: AO rays, random segments, rays aimed at vertices and edge midpoints).
// Zero genuine disagreements, closest-hit t within 1e-5 relative away from grazing angles,
// and grazing cases rare and far inside the tolerance.

#include <quadvis/bvh.hpp>
#include <quadvis/check.hpp>
#include <quadvis/scenes.hpp>

#include "support/tracers.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

namespace quadvis {
namespace {

struct Scene {
  std::string name;
  std::function<Mesh()> make;
};

std::vector<Scene> scenes_under_test() {
  return {{"torus", [] { return scenes::torus(2.0f, 0.5f, 96, 48); }},
          {"icosphere", [] { return scenes::icosphere(5); }},
          {"city_block", [] { return scenes::city_block(4, 10.0f, 40); }},
          {"well", [] { return scenes::well(1.0f, 2.0f, 96); }}};
}

/// What every comparison with a correct tracer must show, family by family.
void expect_correct(const check::Agreement& a, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.genuine, 0u);
  if (a.genuine > 0) {
    const check::Disagreement& d = a.worst.front();
    ADD_FAILURE() << "worst: ray " << d.ray << " " << check::kind_name(d.kind) << " triangle " << d.contested.triangle
                  << " at " << d.contested.ulps() << " ulps";
  }
  // t within 1e-5 relative wherever the ray meets its triangle at a steady angle; at grazing
  // angles t is ill-conditioned and every difference there is classified (oblique).
  EXPECT_LE(a.max_t_rel_error_steep, 1e-5);
  // A classifier calling everything grazing would pass the first line: grazing must be rare
  // and well inside k (observed ≤ 1 ulp of M; k = 32).
  EXPECT_LE(a.grazing, a.rays / 50);
  for (const check::Disagreement& d : a.worst) EXPECT_LE(d.contested.ulps(), check::kGrazingUlps / 4) << d.ray;
}

class CheckScenes : public ::testing::TestWithParam<std::string> {};

TEST_P(CheckScenes, NoGenuineDisagreementWithTheOracleOnAnyScene) {
  for (const Scene& scene : scenes_under_test()) {
    const Mesh mesh = scene.make();
    const auto fast = test::make_tracer(GetParam(), mesh);
    const auto oracle = check::make_cgal_tracer(mesh);
    // The default quad-BVH gets the full 10^5 rays; the other paths a third, which is plenty
    // for kernels that must agree bit for bit (bvh_test) and keeps the test quick.
    const bool default_path = GetParam() == std::string("qbvh-") + isa_name(default_isa());
    const std::size_t rays = default_path ? 100000 : 30000;
    const check::CheckRays set = check::make_check_rays(mesh, {rays, 1});
    ASSERT_EQ(set.rays.size(), rays);
    check::Agreement total;
    for (check::RayFamily f : check::kRayFamilies) {
      const check::Agreement a = check::compare_tracers(*fast, *oracle, mesh, set.family(f));
      expect_correct(a, scene.name + " " + check::family_name(f));
      check::accumulate(total, a, 0, 20);
    }
    EXPECT_EQ(total.rays, rays);
  }
}

INSTANTIATE_TEST_SUITE_P(EveryTracer, CheckScenes, ::testing::ValuesIn(test::tracer_names()),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

}  // namespace
}  // namespace quadvis
