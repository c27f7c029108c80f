// `check` on real scanned meshes from libcgal-demo: the default quad-BVH against the CGAL
// oracle on 150,000 rays each (50,000 per family). Zero genuine disagreements; closest-hit t
// within 1e-5 relative away from grazing angles; grazing cases rare and well inside the
// tolerance. Labelled slow: about 1–2 s a mesh on 2 cores, the CGAL side dominating.

#include <quadvis/bvh.hpp>
#include <quadvis/check.hpp>
#include <quadvis/io.hpp>

#include "support/real_meshes.hpp"

#include <gtest/gtest.h>

#include <string>

namespace quadvis {
namespace {

void check_real_mesh(const std::filesystem::path& path) {
  const Mesh mesh = io::read_mesh(path);
  const auto fast = Qbvh::build(mesh);
  const auto oracle = check::make_cgal_tracer(mesh);
  const check::CheckRays set = check::make_check_rays(mesh, {150000, 1});
  ASSERT_EQ(set.rays.size(), 150000u);
  check::Agreement total;
  for (check::RayFamily f : check::kRayFamilies) {
    SCOPED_TRACE(check::family_name(f));
    const check::Agreement a = check::compare_tracers(*fast, *oracle, mesh, set.family(f));
    EXPECT_EQ(a.genuine, 0u);
    if (a.genuine > 0)
      ADD_FAILURE() << "worst: ray " << a.worst.front().ray << " " << check::kind_name(a.worst.front().kind)
                    << " on triangle " << a.worst.front().contested.triangle;
    EXPECT_LE(a.max_t_rel_error_steep, 1e-5);
    EXPECT_LE(a.grazing, a.rays / 50);
    for (const check::Disagreement& d : a.worst) EXPECT_LE(d.contested.ulps(), check::kGrazingUlps / 4) << d.ray;
    check::accumulate(total, a, 0, 20);
  }
  // Rays from the surface (AO) and through the box (segments) agree outright; only rays
  // aimed at vertices and edges from outside graze silhouettes.
  EXPECT_EQ(total.rays, 150000u);
  EXPECT_GT(total.occlusion_agree, total.rays - total.rays / 100);
}

TEST(CheckRealMeshes, ArmadilloHasNoGenuineDisagreement) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  check_real_mesh(path);
}

TEST(CheckRealMeshes, Bunny00HasNoGenuineDisagreement) {
  QUADVIS_REQUIRE_REAL_MESH(path, "bunny00.off");
  check_real_mesh(path);
}

TEST(CheckRealMeshes, RefinedElephantHasNoGenuineDisagreement) {
  QUADVIS_REQUIRE_REAL_MESH(path, "refined_elephant.off");
  check_real_mesh(path);
}

}  // namespace
}  // namespace quadvis
