// End-to-end: `quadvis info` runs the binary on real and generated meshes and on bad input.
#include "support/real_meshes.hpp"
#include "support/run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <limits>

namespace quadvis {
namespace {

using test::run_quadvis;

TEST(CliInfo, RealMeshCountsAndBoundsMatchAnIndependentOffParse) {
  QUADVIS_REQUIRE_REAL_MESH(path, "armadillo.off");
  const auto r = run_quadvis({"info", path.string(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const auto j = nlohmann::json::parse(r.out);
  // A second reader: the OFF text parsed here, independent of OpenMesh.
  std::ifstream in(path);
  std::string magic;
  std::size_t nv = 0, nf = 0, ne = 0;
  in >> magic >> nv >> nf >> ne;
  double lo[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                  std::numeric_limits<double>::infinity()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  for (std::size_t v = 0; v < nv; ++v)
    for (int k = 0; k < 3; ++k) {
      double x;
      in >> x;
      const float f = float(x);  // quadvis stores float32 positions
      lo[k] = std::min(lo[k], double(f));
      hi[k] = std::max(hi[k], double(f));
    }
  EXPECT_EQ(j["vertices"], nv);
  EXPECT_EQ(j["faces"], nf);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(j["bounds"]["min"][k].get<float>(), float(lo[k]));
    EXPECT_EQ(j["bounds"]["max"][k].get<float>(), float(hi[k]));
  }
  EXPECT_EQ(j["diagnostics"]["boundary_edges"], 0);
  EXPECT_EQ(j["diagnostics"]["closed"], true);
  // The tree section: the quad-BVH is shallower and smaller than the binary one.
  const auto& q = j["bvh"]["qbvh"];
  const auto& b = j["bvh"]["bvh2"];
  EXPECT_EQ(q["triangles"], 52000);
  EXPECT_LT(q["max_leaf_depth"].get<int>(), b["max_leaf_depth"].get<int>());
  EXPECT_LT(q["node_bytes"].get<double>(), b["node_bytes"].get<double>());
}

TEST(CliInfo, ThreeTrianglesOnOneEdgeAreAllKeptAndTheEdgeIsReported) {
  test::TempDir dir;
  const auto obj = dir.write("fin.obj",
                             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\n"
                             "f 1 2 3\nf 2 1 4\nf 1 2 5\n");
  const auto r = run_quadvis({"info", obj.string(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["faces"], 3);
  EXPECT_EQ(j["triangles"], 3);
  EXPECT_EQ(j["diagnostics"]["non_manifold_edges"], 1);
  EXPECT_GE(j["diagnostics"]["halfedge_rejected_faces"].get<int>(), 1);
  EXPECT_EQ(j["bvh"]["qbvh"]["triangles"], 3);
}

TEST(CliInfo, TextReportNamesEveryDiagnosticAndBothTrees) {
  const auto r = run_quadvis({"info", test::data_file("torus.off").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* word : {"vertices", "faces", "bounds", "surface area", "closed", "components", "duplicate faces",
                           "zero-area", "unreferenced", "qbvh", "bvh2", "SAH cost", "bytes per triangle"})
    EXPECT_NE(r.out.find(word), std::string::npos) << word;
}

TEST(CliInfo, BadInputExitsTwoWithOneLineNamingTheFile) {
  test::TempDir dir;
  const auto truncated = dir.write("cut.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n");
  const auto bad_index = dir.write("idx.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  const auto nan = dir.write("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  const auto empty = dir.write("empty.off", "OFF\n0 0 0\n");
  const auto unknown = dir.write("mesh.xyz", "whatever\n");
  struct Case {
    std::string file, message;
  };
  const std::vector<Case> cases{
      {(dir / "missing.off").string(), "missing.off"},
      {unknown.string(), "unknown mesh extension"},
      {truncated.string(), "cut.off"},
      {bad_index.string(), "idx.off"},
      {nan.string(), "nan.obj"},
      {empty.string(), "empty"},
  };
  for (const Case& c : cases) {
    const auto r = run_quadvis({"info", c.file});
    EXPECT_EQ(r.status, 2) << c.file;
    EXPECT_EQ(r.out, "") << c.file;
    EXPECT_EQ(r.err.rfind("quadvis: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST(CliInfo, UsageErrorsExitTwo) {
  EXPECT_EQ(run_quadvis({}).status, 2);
  EXPECT_EQ(run_quadvis({"info"}).status, 2);
  EXPECT_EQ(run_quadvis({"frobnicate"}).status, 2);
  const auto help = run_quadvis({"info", "--help"});
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--json"), std::string::npos);
}

}  // namespace
}  // namespace quadvis
