// End-to-end: `--verify K` on ao, los and visibility re-traces K of the run's rays (pairs) through
// CGAL and reports the agreement; a correct tracer has no genuine disagreement.
#include "support/run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace quadvis {
namespace {

nlohmann::json run_json(const std::vector<std::string>& args) {
  const auto r = test::run_quadvis(args);
  EXPECT_EQ(r.status, 0) << r.err;
  return nlohmann::json::parse(r.out);
}

TEST(CliVerify, AoReTracesKRaysThroughCgalWithoutGenuineDisagreement) {
  test::TempDir dir;
  const auto j = run_json({"ao", test::data_file("city_block.off").string(), "-o", (dir / "ao.vtp").string(),
                           "--samples", "16", "--verify", "3000", "--json"});
  EXPECT_EQ(j["verify"]["rays"], 3000);
  EXPECT_EQ(j["verify"]["genuine"], 0);
  EXPECT_EQ(j["verify"]["occlusion_agree"].get<int>() + j["verify"]["grazing"].get<int>() >= 3000, true);
}

TEST(CliVerify, LosAndVisibilityReTraceBothHalvesOfKSegments) {
  test::TempDir dir;
  const auto pairs = dir.write("p.csv", "x0,y0,z0,x1,y1,z1\n-1,-1,0.5,11,11,0.5\n0,0,30,10,10,0.01\n5,5,40,5,5,-1\n");
  const auto los = run_json({"los", test::data_file("city_block.off").string(), "--pairs", pairs.string(), "-o",
                             (dir / "los.csv").string(), "--verify", "50", "--json"});
  EXPECT_EQ(los["verify"]["rays"], 100);  // two half-segment rays each
  EXPECT_EQ(los["verify"]["genuine"], 0);
  const auto views = dir.write("v.csv", "x,y,z\n0,0,20\n30,5,20\n");
  const auto vis = run_json({"visibility", test::data_file("city_block.off").string(), "--viewpoints", views.string(),
                             "-o", (dir / "vis.vtp").string(), "--verify", "1000", "--json"});
  EXPECT_EQ(vis["verify"]["rays"], 2000);
  EXPECT_EQ(vis["verify"]["genuine"], 0);
}

TEST(CliVerify, NegativeCountIsBadUsage) {
  test::TempDir dir;
  const auto r = test::run_quadvis({"ao", test::data_file("torus.off").string(), "-o", (dir / "a.vtp").string(),
                                    "--verify", "-5"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--verify"), std::string::npos) << r.err;
  EXPECT_TRUE(dir.files().empty());
}

}  // namespace
}  // namespace quadvis
