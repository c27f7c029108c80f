// A full disk while writing: the run fails with exit status 1 and a message naming the output,
// the output that existed before is untouched, and no temporary file is left. The disk is "full"
// through RLIMIT_FSIZE in the child with SIGXFSZ ignored (as `ulimit -f` in a shell): a write
// past the limit fails with EFBIG exactly where one on a full disk fails with ENOSPC, and it
// works without privileges or a mount.
#include "support/run.hpp"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

namespace quadvis::test {
namespace {

namespace fs = std::filesystem;

constexpr long long kLimit = 16 * 1024;  // every output below is larger; what the run prints is smaller

struct FullDiskCase {
  std::string what;
  std::vector<std::string> args;  ///< after the mesh; the output files are `outputs`
  std::vector<std::string> outputs;
};

std::string points_csv(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(0.0f, 10.0f), z(0.5f, 6.0f);
  std::string s = "x,y,z\n";
  for (std::size_t i = 0; i < n; ++i)
    s += std::to_string(xy(rng)) + "," + std::to_string(xy(rng)) + "," + std::to_string(z(rng)) + "\n";
  return s;
}

void expect_full_disk_is_a_clean_failure(const FullDiskCase& c) {
  TempDir dir;
  dir.write("from.csv", points_csv(300, 1));
  dir.write("to.csv", points_csv(300, 2));
  std::string pairs = "x0,y0,z0,x1,y1,z1\n";
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 10.0f);
  for (int i = 0; i < 4000; ++i)
    pairs += std::to_string(u(rng)) + "," + std::to_string(u(rng)) + ",6," + std::to_string(u(rng)) + "," +
             std::to_string(u(rng)) + ",0.1\n";
  dir.write("pairs.csv", pairs);
  for (const std::string& o : c.outputs) dir.write(o, "old " + o + "\n");
  const std::vector<std::string> before = dir.files();

  std::vector<std::string> args{c.args.front(), data_file("city_block.off").string()};
  args.insert(args.end(), c.args.begin() + 1, c.args.end());
  const RunResult r = run_quadvis(args, {.cwd = dir.path(), .file_size_limit = kLimit});
  EXPECT_EQ(r.status, 1) << c.what << ": " << r.err;
  EXPECT_EQ(r.err.rfind("quadvis: error: ", 0), 0u) << c.what << ": " << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.what << ": one line, got " << r.err;
  bool names_an_output = false;
  for (const std::string& o : c.outputs) names_an_output |= r.err.find(o + ": ") != std::string::npos;
  EXPECT_TRUE(names_an_output) << c.what << ": " << r.err;
  EXPECT_EQ(dir.files(), before) << c.what << ": a file was left behind or removed";
  for (const std::string& o : c.outputs)
    EXPECT_TRUE(read_file(dir / o) == "old " + o + "\n") << c.what << ": " << o << " was replaced";
}

TEST(CliFaults, FullDiskWritingAoCsvFailsWithExitOneAndKeepsTheOldFile) {
  expect_full_disk_is_a_clean_failure({"ao csv", {"ao", "-o", "ao.csv", "--samples", "4", "--quiet"}, {"ao.csv"}});
}

TEST(CliFaults, FullDiskWritingAoVtpFailsWithExitOneAndKeepsTheOldFile) {
  expect_full_disk_is_a_clean_failure({"ao vtp", {"ao", "-o", "ao.vtp", "--samples", "4", "--quiet"}, {"ao.vtp"}});
}

TEST(CliFaults, FullDiskWritingAoPlyObjOffFailsWithExitOneAndKeepsTheOldFile) {
  for (const char* ext : {".ply", ".obj", ".off"}) {
    const std::string out = std::string("ao") + ext;
    expect_full_disk_is_a_clean_failure({out, {"ao", "-o", out, "--samples", "4", "--quiet"}, {out}});
  }
}

TEST(CliFaults, FullDiskWritingLosOutputsFailsWithExitOneAndKeepsTheOldFiles) {
  expect_full_disk_is_a_clean_failure({"los pairs csv", {"los", "--pairs", "pairs.csv", "-o", "los.csv", "--quiet"}, {"los.csv"}});
  expect_full_disk_is_a_clean_failure(
      {"los pairs vtp", {"los", "--pairs", "pairs.csv", "-o", "los.vtp", "--quiet"}, {"los.vtp", "los_hits.vtp"}});
  expect_full_disk_is_a_clean_failure({"los matrix",
                                       {"los", "--from", "from.csv", "--to", "to.csv", "-o", "counts.csv", "--matrix",
                                        "m.csv", "--quiet"},
                                       {"counts.csv", "m.csv"}});
}

TEST(CliFaults, FullDiskWritingVisibilityFailsWithExitOneAndKeepsTheOldFiles) {
  expect_full_disk_is_a_clean_failure({"visibility",
                                       {"visibility", "--viewpoints", "from.csv", "-o", "vis.vtp", "--quiet"},
                                       {"vis.vtp", "vis_viewpoints.vtp"}});
}

}  // namespace
}  // namespace quadvis::test
