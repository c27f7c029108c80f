// End-to-end: `quadvis check` runs the binary on a shipped scene (data/torus.off) and on bad
// input. Exit status 1 (a genuine disagreement) cannot be provoked through the CLI with a
// correct tracer; tests/check/check_compare_test.cpp proves it with broken tracers instead.
#include "support/run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace quadvis {
namespace {

using test::run_quadvis;

const std::string torus() { return test::data_file("torus.off").string(); }

TEST(CliCheck, TorusJsonHasZeroGenuineAndCountsThatAddUp) {
  const auto r = run_quadvis({"check", torus(), "--rays", "20000", "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");  // no progress bar when stderr is not a terminal
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["rays"], 20000);
  EXPECT_EQ(j["fast"]["tracer"].get<std::string>().rfind("qbvh", 0), 0u);
  EXPECT_EQ(j["oracle"]["tracer"], "cgal");
  EXPECT_EQ(j["tolerances"]["grazing_ulps"], 32.0);
  EXPECT_EQ(j["tolerances"]["t_relative"], 1e-5);
  const auto& total = j["total"];
  EXPECT_EQ(total["genuine"], 0);
  EXPECT_EQ(total["rays"], 20000);
  EXPECT_LE(total["max_t_rel_error_steep"].get<double>(), 1e-5);
  std::size_t rays = 0, grazing = 0, occlusion = 0;
  for (const char* family : {"ao", "segments", "aimed"}) {
    const auto& f = j["families"][family];
    ASSERT_TRUE(f.is_object()) << family;
    EXPECT_EQ(f["genuine"], 0) << family;
    EXPECT_LE(f["occlusion_agree"].get<std::size_t>(), f["rays"].get<std::size_t>());
    EXPECT_GT(f["seconds"]["oracle"].get<double>(), 0.0);
    rays += f["rays"].get<std::size_t>();
    grazing += f["grazing"].get<std::size_t>();
    occlusion += f["occlusion_agree"].get<std::size_t>();
  }
  EXPECT_EQ(rays, 20000u);
  EXPECT_EQ(total["grazing"], grazing);
  EXPECT_EQ(total["occlusion_agree"], occlusion);
  EXPECT_EQ(total["disagreements"], grazing);
  // The worst cases: at most 20, each complete enough to re-trace by hand.
  const auto& worst = j["worst"];
  ASSERT_TRUE(worst.is_array());
  EXPECT_LE(worst.size(), 20u);
  EXPECT_EQ(worst.size(), std::min<std::size_t>(20, grazing));
  for (const auto& w : worst) {
    EXPECT_EQ(w["classification"], "grazing");
    EXPECT_EQ(w["origin"].size(), 3u);
    EXPECT_EQ(w["dir"].size(), 3u);
    EXPECT_TRUE(w.contains("tnear") && w.contains("tfar"));
    EXPECT_TRUE(w["fast"].contains("occluded") && w["oracle"].contains("hit"));
    EXPECT_LE(w["distance_ulps"].get<double>(), 32.0);
    EXPECT_TRUE(w["family"] == "ao" || w["family"] == "segments" || w["family"] == "aimed");
  }
}

/// The JSON without what may differ between runs: timings and the thread count.
nlohmann::json without_timings(nlohmann::json j) {
  j.erase("threads");
  j["fast"].erase("build_seconds");
  j["oracle"].erase("build_seconds");
  j["total"].erase("seconds");
  for (auto& [name, f] : j["families"].items()) f.erase("seconds");
  return j;
}

TEST(CliCheck, SameSeedSameAnswerForAnyThreadCountAndTheSeedMatters) {
  const auto one = run_quadvis({"check", torus(), "--rays", "6000", "--seed", "3", "--json", "--threads", "1"});
  const auto two = run_quadvis({"check", torus(), "--rays", "6000", "--seed", "3", "--json", "--threads", "2"});
  const auto other = run_quadvis({"check", torus(), "--rays", "6000", "--seed", "4", "--json", "--threads", "2"});
  ASSERT_EQ(one.status, 0) << one.err;
  ASSERT_EQ(two.status, 0) << two.err;
  ASSERT_EQ(other.status, 0) << other.err;
  const auto a = nlohmann::json::parse(one.out), b = nlohmann::json::parse(two.out),
             c = nlohmann::json::parse(other.out);
  EXPECT_EQ(a["threads"], 1);
  EXPECT_EQ(b["threads"], 2);
  EXPECT_EQ(without_timings(a), without_timings(b));
  EXPECT_NE(without_timings(a)["worst"], without_timings(c)["worst"]);
}

TEST(CliCheck, TextSummaryListsEveryFamilyAndBothTracers) {
  const auto r = run_quadvis({"check", torus(), "--rays", "3000"});
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* word : {"ao", "segments", "aimed", "total", "grazing", "genuine", "cgal", "qbvh", "queries/s"})
    EXPECT_NE(r.out.find(word), std::string::npos) << word << "\n" << r.out;
}

TEST(CliCheck, QuietPrintsNothingAndStillSucceeds) {
  const auto r = run_quadvis({"check", torus(), "--rays", "3000", "--quiet"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, "");
}

TEST(CliCheck, HelpNamesTheOptionsAndTheExitStatus) {
  const auto r = run_quadvis({"check", "--help"});
  EXPECT_EQ(r.status, 0);
  for (const char* word : {"--rays", "--seed", "--json", "--threads", "--quiet", "genuine"})
    EXPECT_NE(r.out.find(word), std::string::npos) << word;
}

struct BadInput {
  std::vector<std::string> args;
  std::string says;  ///< a piece of the one-line message
};

TEST(CliCheck, BadInputExitsTwoWithAMessage) {
  test::TempDir dir;
  const auto broken = dir.write("broken.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n");  // truncated
  const std::vector<BadInput> cases = {
      {{"check", (dir / "missing.off").string()}, "missing.off"},
      {{"check", broken.string()}, "broken.off"},
      {{"check", torus(), "--rays", "0"}, "--rays"},
      {{"check", torus(), "--rays", "-5"}, "--rays"},
      {{"check", torus(), "--rays", "many"}, "--rays"},
      {{"check", torus(), "--rays", "1000000000000"}, "must be at most 10000000"},
      {{"check", torus(), "--threads", "0"}, "--threads"},
      {{"check", torus(), "--seed", "x"}, "--seed"},
      {{"check"}, "MESH"},
  };
  for (const BadInput& c : cases) {
    const auto r = run_quadvis(c.args);
    std::string cmd;
    for (const auto& a : c.args) cmd += a + " ";
    EXPECT_EQ(r.status, 2) << cmd << "\n" << r.err;
    EXPECT_EQ(r.out, "") << cmd;
    EXPECT_EQ(r.err.rfind("quadvis: error: ", 0), 0u) << cmd << "\n" << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << cmd << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << cmd << "\n" << r.err;
  }
}

}  // namespace
}  // namespace quadvis
