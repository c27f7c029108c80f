// Absurd counts on the command line: refused before any work with a message saying what the
// limit is and why, exit status 2, nothing written — or, within the limits, a correct answer.
#include "support/run.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

namespace quadvis::test {
namespace {

std::string fmt_g(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

/// One triangle lying in z = 0, facing up: every vertex sees the whole sky (AO exactly 1).
constexpr const char* kTriangle = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";

void expect_refused(const std::vector<std::string>& args, const std::string& message) {
  TempDir dir;
  dir.write("t.off", kTriangle);
  dir.write("p.csv", "x0,y0,z0,x1,y1,z1\n0,0,1,1,1,1\n");
  dir.write("v.csv", "x,y,z\n0,0,5\n");
  dir.write("far.csv", "x,y,z\n0,0,5\n0,2e12,5\n");
  const std::vector<std::string> before = dir.files();
  const RunResult r = run_quadvis(args, dir.path());
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(dir.files(), before);
}

TEST(CliLimits, ABillionSamplesPerVertexAreRefusedWithTheLimitAndTheReason) {
  expect_refused({"ao", "t.off", "-o", "ao.csv", "--samples", "1000000000"},
                 "quadvis: error: --samples must be at most 1048576 per point, got 1000000000 (more adds no accuracy");
  expect_refused({"ao", "t.off", "-o", "ao.csv", "--samples", "1048577"}, "--samples must be at most 1048576 per point");
}

TEST(CliLimits, CountsThatAreNoWholeNumberOrBeyond64BitsAreRefusedAsTyped) {
  expect_refused({"ao", "t.off", "-o", "ao.csv", "--samples", "99999999999999999999999"},
                 "quadvis: error: --samples: '99999999999999999999999' is too large\n");
  expect_refused({"ao", "t.off", "-o", "ao.csv", "--samples", "1e9"}, "quadvis: error: --samples: '1e9' is not a whole number\n");
  expect_refused({"ao", "t.off", "-o", "ao.csv", "--verify", "-5"}, "quadvis: error: --verify: must be at least 0, got -5\n");
}

TEST(CliLimits, TheLargestSampleCountGivesTheExactAnswer) {
  TempDir dir;
  dir.write("t.off", kTriangle);
  const RunResult r = run_quadvis({"ao", "t.off", "-o", "ao.csv", "--samples", "1048576", "--quiet"}, dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read_file(dir / "ao.csv"), "id,ao\n0,1\n1,1\n2,1\n");
}

TEST(CliLimits, AVerifySubsetBeyondTenMillionRaysIsRefusedForEveryCommand) {
  const std::string message = "quadvis: error: --verify must be at most 10000000, got 1000000000";
  expect_refused({"ao", "t.off", "-o", "ao.csv", "--verify", "1000000000"}, message);
  expect_refused({"los", "t.off", "--pairs", "p.csv", "-o", "los.csv", "--verify", "1000000000"}, message);
  expect_refused({"visibility", "t.off", "--viewpoints", "v.csv", "-o", "vis.vtp", "--verify", "1000000000"}, message);
}

/// A closed tetrahedron with outward faces, every coordinate multiplied by `scale`.
std::string tetra_off(double scale) {
  const auto c = [&](double v) { return fmt_g(v * scale); };
  return "OFF\n4 4 0\n" + c(0) + " " + c(0) + " " + c(0) + "\n" + c(1) + " " + c(0) + " " + c(0) + "\n" + c(0) + " " +
         c(1) + " " + c(0) + "\n" + c(0) + " " + c(0) + " " + c(1) + "\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
}

TEST(CliLimits, HugeCoordinatesBeyondTenToTheElevenAreRefusedNamingTheVertex) {
  for (const char* cmd : {"ao", "check"}) {
    TempDir dir;
    dir.write("huge.off", tetra_off(1e30));
    std::vector<std::string> args{cmd, "huge.off"};
    if (std::string(cmd) == "ao") args.insert(args.end(), {"-o", "ao.csv"});
    const RunResult r = run_quadvis(args, dir.path());
    EXPECT_EQ(r.status, 2) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find("quadvis: error: huge.off: vertex 1 has coordinate 1e+30, beyond +-1e+11"), std::string::npos)
        << r.err;
    EXPECT_EQ(dir.files(), std::vector<std::string>{"huge.off"});
  }
}

TEST(CliLimits, AMeshLessThanTenToTheMinusTwelveAcrossIsRefused) {
  for (const double scale : {1e-30, 1e-20, 1e-14}) {
    TempDir dir;
    dir.write("tiny.off", tetra_off(scale));
    const RunResult r = run_quadvis({"ao", "tiny.off", "-o", "ao.csv"}, dir.path());
    EXPECT_EQ(r.status, 2) << scale << ": " << r.err;
    EXPECT_NE(r.err.find("quadvis: error: tiny.off: the mesh is only "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(" across (its bounding-box diagonal); below 1e-12,"), std::string::npos) << r.err;
    EXPECT_EQ(dir.files(), std::vector<std::string>{"tiny.off"});
  }
}

TEST(CliLimits, AtBothEndsOfTheAcceptedScaleAoAndLineOfSightAreRight) {
  // A closed tetrahedron: every vertex sees the whole sky outward, and a segment from inside to
  // far outside is blocked by the face it crosses.
  for (const double scale : {2e-12, 2e10}) {
    TempDir dir;
    dir.write("t.off", tetra_off(scale));
    const RunResult ao = run_quadvis({"ao", "t.off", "-o", "ao.csv", "--samples", "256", "--quiet"}, dir.path());
    ASSERT_EQ(ao.status, 0) << scale << ": " << ao.err;
    EXPECT_EQ(read_file(dir / "ao.csv"), "id,ao\n0,1\n1,1\n2,1\n3,1\n") << scale;
    dir.write("p.csv", "x0,y0,z0,x1,y1,z1\n" + fmt_g(0.1 * scale) + "," + fmt_g(0.1 * scale) + "," +
                           fmt_g(0.1 * scale) + "," + fmt_g(3 * scale) + "," + fmt_g(3 * scale) + "," +
                           fmt_g(3 * scale) + "\n" + fmt_g(-1 * scale) + ",0,0," + fmt_g(-2 * scale) + ",0,0\n");
    const RunResult los = run_quadvis({"los", "t.off", "--pairs", "p.csv", "-o", "los.csv", "--quiet"}, dir.path());
    ASSERT_EQ(los.status, 0) << scale << ": " << los.err;
    const std::string out = read_file(dir / "los.csv");
    EXPECT_NE(out.find("\n0,0,"), std::string::npos) << scale << ": the first segment is blocked: " << out;
    EXPECT_NE(out.find("\n1,1,,,,,,\n"), std::string::npos) << scale << ": the second is visible: " << out;
  }
}

TEST(CliLimits, CsvPointsBeyondTenToTheElevenAreRefusedWithTheirLine) {
  expect_refused({"visibility", "t.off", "--viewpoints", "far.csv", "-o", "vis.vtp"},
                 "quadvis: error: far.csv:3: coordinate 2e+12 is beyond +-1e+11");
}

}  // namespace
}  // namespace quadvis::test
