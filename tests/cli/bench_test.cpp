// End-to-end: `quadvis bench` runs every backend on identical rays and they agree.
#include "support/run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <set>
#include <string>

namespace quadvis {
namespace {

// The mesh record's "qbvh_traversal" (the 4-wide SSE4.1 loop) and, where the avx2 path ran,
// "qbvh_traversal_wide8" (its 8-wide loop): the counting pass over the timed AO rays (any hit and
// closest hit) and LOS segments, its hits those of the timed runs, its means its totals per ray.
void expect_traversal_record(const nlohmann::json& m, const std::string& key, const char* kernel, int node_width) {
  ASSERT_TRUE(m.contains(key)) << m.dump(1);
  const auto& t = m[key];
  const nlohmann::json* qbvh = nullptr;
  for (const auto& b : m["backends"])
    if (b["name"].get<std::string>().rfind("qbvh-", 0) == 0 && !qbvh) qbvh = &b;
  ASSERT_NE(qbvh, nullptr);
  EXPECT_EQ(t["kernel"], kernel);
  EXPECT_EQ(t["node_width"], node_width);
  EXPECT_EQ(t["disagreements"], 0);
  if (node_width == 4) {
    EXPECT_GT(t["mean_leaf_depth"].get<double>(), 1.0);
  } else {
    EXPECT_FALSE(t.contains("mean_leaf_depth"));  // the 4-wide tree's: only in its record
  }
  EXPECT_DOUBLE_EQ(t["ao_occluded_fraction"].get<double>(),
                   (*qbvh)["ao_occluded_hits"].get<double>() / m["ao_rays"].get<double>());
  const std::pair<const char*, const char*> workloads[] = {
      {"ao_any_hit", "ao_occluded_hits"}, {"ao_closest", "ao_closest_hits"}, {"los", "los_hits"}};
  for (const auto& [key, hits] : workloads) {
    ASSERT_TRUE(t.contains(key)) << key;
    const auto& w = t[key];
    EXPECT_EQ(w["rays"], m[std::string(key) == "los" ? "los_rays" : "ao_rays"]) << key;
    EXPECT_EQ(w["hits"], (*qbvh)[hits]) << key;
    const double rays = w["rays"].get<double>();
    for (const char* c : {"nodes", "blocks", "candidates"}) {
      ASSERT_TRUE(w.contains(c)) << key << " " << c;
      EXPECT_GT(w[c].get<double>(), 0.0) << key << " " << c;
      EXPECT_DOUBLE_EQ(w[std::string(c) + "_per_ray"].get<double>(), w[c].get<double>() / rays) << key << " " << c;
    }
    EXPECT_GE(w["nodes_per_ray"].get<double>(), 1.0) << key;  // every ray tests the root
    EXPECT_DOUBLE_EQ(w["hit_fraction"].get<double>(), w["hits"].get<double>() / rays) << key;
  }
}

void expect_traversal_counts(const nlohmann::json& m) {
  expect_traversal_record(m, "qbvh_traversal", "sse41", 4);
  bool avx2 = false;
  for (const auto& b : m["backends"]) avx2 = avx2 || b["name"] == "qbvh-avx2";
  if (avx2) {
    expect_traversal_record(m, "qbvh_traversal_wide8", "avx2", 8);
    // The same leaves in fewer, wider nodes: the 8-wide loop visits fewer nodes on these rays
    // (measured, not a law: any hit visits in another order; these rays are seeded).
    EXPECT_LT(m["qbvh_traversal_wide8"]["ao_any_hit"]["nodes"].get<double>(),
              m["qbvh_traversal"]["ao_any_hit"]["nodes"].get<double>());
  } else {
    EXPECT_FALSE(m.contains("qbvh_traversal_wide8"));
  }
}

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
  expect_traversal_counts(m);
  EXPECT_NE(r.out.find("qbvh work per ray (4-wide SSE4.1 loop"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("qbvh work per ray (8-wide AVX2 loop") != std::string::npos,
            m.contains("qbvh_traversal_wide8"))
      << r.out;
}

// --quiet prints nothing and still writes the quad-BVH's work per ray into the JSON; without the
// quad-BVH among the backends there is none.
TEST(CliBench, QuietStillWritesTheTraversalCounts) {
  test::TempDir dir;
  const auto json = dir / "bench.json";
  const auto r = test::run_quadvis({"bench", test::data_file("city_block.off").string(), "--samples", "8",
                                    "--max-rays", "5000", "--repeat", "1", "--backends", "bvh2,qbvh", "--quiet",
                                    "--json", json.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "");
  std::ifstream in(json);
  expect_traversal_counts(nlohmann::json::parse(in)["meshes"][0]);

  const auto json2 = dir / "bvh2.json";
  const auto r2 = test::run_quadvis({"bench", test::data_file("city_block.off").string(), "--samples", "8",
                                     "--max-rays", "5000", "--repeat", "1", "--backends", "bvh2", "--quiet",
                                     "--json", json2.string()});
  ASSERT_EQ(r2.status, 0) << r2.err;
  std::ifstream in2(json2);
  EXPECT_FALSE(nlohmann::json::parse(in2)["meshes"][0].contains("qbvh_traversal"));
}

// Every row the quad-BVH and (when built with it) Embree contribute, the packet rows among
// them, and the whole ao job timed per tracer with AO values identical to the bit.
TEST(CliBench, PacketRowsAndEndToEndJobsAgreeWithTheSingleRayAnswers) {
  test::TempDir dir;
  const auto json = dir / "bench.json";
  const auto r = test::run_quadvis({"bench", test::data_file("city_block.off").string(), "--samples", "16",
                                    "--max-rays", "20000", "--repeat", "2", "--backends", "qbvh,embree",
                                    "--end-to-end", "--json", json.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  std::ifstream in(json);
  const auto m = nlohmann::json::parse(in)["meshes"][0];
  std::set<std::string> names;
  for (const auto& b : m["backends"]) {
    names.insert(b["name"].get<std::string>());
    EXPECT_EQ(b["disagreements"]["ao_occluded"], 0) << b["name"];
    EXPECT_EQ(b["disagreements"]["los"], 0) << b["name"];
    EXPECT_EQ(b["ao_occluded_hits"], m["backends"][0]["ao_occluded_hits"]) << b["name"];
    EXPECT_GT(b["build_ms"].get<double>(), 0.0) << b["name"];
  }
  // A packet row for each ISA with a packet kernel, beside its single-ray row (same hits, above).
  EXPECT_EQ(names.count("qbvh-avx2-packet"), names.count("qbvh-avx2")) << r.out;
  EXPECT_EQ(names.count("qbvh-sse41-packet"), 0u) << r.out;
  const bool embree = names.count("embree") != 0;
  if (embree) {
    for (const char* n : {"embree-packet8", "embree-packet16", "embree-medium"}) EXPECT_TRUE(names.count(n)) << n;
    for (const auto& b : m["backends"]) EXPECT_GT(b["occluded_1t_vs_embree_packet16"].get<double>(), 0.0) << b["name"];
  }
  const auto& e = m["end_to_end"];
  EXPECT_EQ(e["samples"], 16);
  EXPECT_GT(e["points"].get<long>(), 0);
  EXPECT_GT(e["load_seconds"].get<double>(), 0.0);
  EXPECT_EQ(e["ao_differing_points"], 0);
  ASSERT_EQ(e["jobs"].size(), embree ? 3u : 1u);
  EXPECT_EQ(e["jobs"][0]["tracer"].get<std::string>().rfind("qbvh-", 0), 0u);
  for (const auto& j : e["jobs"]) {
    double parts = e["load_seconds"].get<double>();
    for (const char* k : {"build_seconds", "trace_seconds", "write_seconds"}) {
      EXPECT_GT(j[k].get<double>(), 0.0) << j["tracer"] << " " << k;
      parts += j[k].get<double>();
    }
    EXPECT_DOUBLE_EQ(j["total_seconds"].get<double>(), parts) << j["tracer"];
  }
  EXPECT_NE(r.out.find("end to end"), std::string::npos) << r.out;
}

// Several rounds (--repeat 2: the runs interleaved, CGAL's tree built once) with CGAL first, so
// the reference is a backend that traces only the first --cgal-rays rays: the rows keep the
// order of --backends (each packet row right after its single-ray row), every backend is
// compared on the rays the reference traced, and only the single-ray rows time closest hits —
// the binary BVH after the packet row, so that a closest-hit figure or answer filed under the
// wrong row (the closest-hit runs skip the packet rows) lands on the packet row and shows.
TEST(CliBench, RowsKeepTheirOrderAndAShorterReferenceIsComparedOverSeveralRounds) {
  test::TempDir dir;
  const auto json = dir / "bench.json";
  const auto r = test::run_quadvis({"bench", test::data_file("city_block.off").string(), "--samples", "8",
                                    "--max-rays", "6000", "--repeat", "2", "--backends", "cgal,qbvh,bvh2", "--cgal-rays",
                                    "1000", "--json", json.string(), "--quiet"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  std::ifstream in(json);
  const auto m = nlohmann::json::parse(in)["meshes"][0];
  const auto& rows = m["backends"];
  ASSERT_GE(rows.size(), 4u);
  EXPECT_EQ(rows[0]["name"], "cgal");
  EXPECT_EQ(rows.back()["name"], "bvh2");
  EXPECT_EQ(rows[0]["ao_rays"], 1000);
  EXPECT_EQ(rows[1]["name"], "qbvh-scalar");
  EXPECT_EQ(rows[2]["name"], "qbvh-sse41");
  const nlohmann::json* single = nullptr;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const auto& b = rows[i];
    const std::string name = b["name"];
    EXPECT_EQ(b["ao_rays"], m["ao_rays"]) << name;
    for (const char* w : {"ao_occluded", "ao_closest", "los"}) EXPECT_EQ(b["disagreements"][w], 0) << name << " " << w;
    EXPECT_GT(b["build_ms"].get<double>(), 0.0) << name;
    if (name.size() > 7 && name.substr(name.size() - 7) == "-packet") {
      EXPECT_EQ(rows[i - 1]["name"], name.substr(0, name.size() - 7));  // right after its single-ray row
      EXPECT_EQ(b["closest_mrays_1t"], 0.0) << name;
      EXPECT_EQ(b["ao_closest_hits"], 0) << name;
    } else {
      EXPECT_GT(b["closest_mrays_1t"].get<double>(), 0.0) << name;
      if (single) {
        EXPECT_EQ(b["ao_closest_hits"], (*single)["ao_closest_hits"]) << name;
      }
      single = &b;
    }
    EXPECT_EQ(b["ao_occluded_hits"], rows[1]["ao_occluded_hits"]) << name;
  }
  EXPECT_GT(rows[1]["ao_closest_hits"].get<long>(), 0);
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
