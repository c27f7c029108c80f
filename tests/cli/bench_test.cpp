// End-to-end: `quadvis bench` runs every backend on identical rays and they agree.
#include "support/run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>

namespace quadvis {
namespace {

TEST(CliBench, BackendsTraceIdenticalRaysAndAgreeRayByRay) {
  test::TempDir dir;
  const auto json = dir / "bench.json";
  const auto r = test::run_quadvis({"bench", test::data_file("city_block.off").string(), "--samples", "16",
                                    "--max-rays", "20000", "--repeat", "1", "--backends", "qbvh,bvh2,cgal",
                                    "--cgal-rays", "5000", "--json", json.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("qbvh-sse41"), std::string::npos) << r.out;
  std::ifstream in(json);
  const auto j = nlohmann::json::parse(in);
  const auto& m = j["meshes"][0];
  ASSERT_GE(m["backends"].size(), 3u);
  const auto& ref = m["backends"][0];
  EXPECT_GT(ref["ao_occluded_hits"].get<long>(), 0);                     // the workload is not trivial:
  EXPECT_LT(ref["ao_occluded_hits"].get<long>(), ref["ao_rays"].get<long>());  // some rays blocked, some open
  for (const auto& b : m["backends"]) {
    EXPECT_EQ(b["disagreements"]["ao_occluded"], 0) << b["name"];
    EXPECT_EQ(b["disagreements"]["ao_closest"], 0) << b["name"];
    EXPECT_EQ(b["disagreements"]["los"], 0) << b["name"];
    EXPECT_GT(b["occluded_mrays_1t"].get<double>(), 0.0) << b["name"];
    if (b["ao_rays"] == ref["ao_rays"]) {
      EXPECT_EQ(b["ao_occluded_hits"], ref["ao_occluded_hits"]) << b["name"];
    }
  }
}

TEST(CliBench, UnknownBackendAndBadCountsExitTwo) {
  const auto mesh = test::data_file("icosphere.off").string();
  const auto a = test::run_quadvis({"bench", mesh, "--backends", "optix"});
  EXPECT_EQ(a.status, 2);
  EXPECT_NE(a.err.find("unknown backend 'optix'"), std::string::npos) << a.err;
  EXPECT_EQ(test::run_quadvis({"bench", mesh, "--samples", "0"}).status, 2);
  EXPECT_EQ(test::run_quadvis({"bench", mesh, "--threads", "0"}).status, 2);
  EXPECT_EQ(test::run_quadvis({"bench", (test::TempDir() / "none.off").string()}).status, 2);
}

}  // namespace
}  // namespace quadvis
