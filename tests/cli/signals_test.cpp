// SIGINT and SIGTERM during long runs: the process dies of the signal (exit status 128 + signal,
// as a shell shows it), says so on stderr, and leaves neither a partial output nor a temporary
// file; an output that existed before the run is untouched (SPEC.md: "a failed or interrupted
// run never leaves a half-written file").
#include "support/run.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace quadvis::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

/// CPU seconds the process has used so far (utime + stime of /proc/<pid>/stat), -1 once gone.
double cpu_seconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  if (!std::getline(in, stat)) return -1;
  std::istringstream fields(stat.substr(stat.rfind(')') + 2));  // after "pid (comm) "
  std::string f;
  long ticks = 0;
  for (int k = 3; k <= 15 && fields >> f; ++k)
    if (k == 14 || k == 15) ticks += std::stol(f);
  return double(ticks) / double(::sysconf(_SC_CLK_TCK));
}

/// Waits until `done()` or 60 s; false on timeout.
template <class F>
bool wait_for(F done) {
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(20ms);
  }
  return true;
}

bool has_temporary(const TempDir& dir) {
  for (const std::string& f : dir.files())
    if (f.find(".tmp-") != std::string::npos) return true;
  return false;
}

/// `ao` on the city block with 65,536 samples per vertex: 420 million rays, minutes of work.
std::vector<std::string> long_ao(const std::string& out) {
  return {"ao", data_file("city_block.off").string(), "-o", out, "--samples", "65536", "--threads", "2"};
}

void expect_interrupted(const RunResult& r, int sig, const std::string& word) {
  EXPECT_EQ(r.signal, sig) << "status " << r.status << ", stderr: " << r.err;
  EXPECT_EQ(r.status, 128 + sig);
  EXPECT_NE(r.err.find("quadvis: " + word + " (" + (sig == SIGINT ? "SIGINT" : "SIGTERM") +
                       "); unfinished output removed\n"),
            std::string::npos)
      << r.err;
}

void interrupt_ao(int sig, const std::string& word) {
  TempDir dir;
  dir.write("ao.vtp", "the previous run's output\n");
  Process p(long_ao("ao.vtp"), {.cwd = dir.path()});
  // Half a CPU second: the mesh is read, the tree built, the handlers long installed, tracing on.
  ASSERT_TRUE(wait_for([&] { return cpu_seconds(p.pid()) >= 0.5; }));
  ASSERT_TRUE(p.running()) << "the run ended before it could be interrupted";
  p.send(sig);
  const RunResult r = p.wait();
  expect_interrupted(r, sig, word);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"ao.vtp"});
  EXPECT_EQ(read_file(dir / "ao.vtp"), "the previous run's output\n");
}

TEST(CliSignals, SigintDuringAoDiesOfItWithAMessageAndLeavesTheOldOutputAlone) { interrupt_ao(SIGINT, "interrupted"); }

TEST(CliSignals, SigtermDuringAoDiesOfItWithAMessageAndLeavesTheOldOutputAlone) { interrupt_ao(SIGTERM, "terminated"); }

std::string random_points_csv(std::size_t n, float z0, float z1, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(0.0f, 10.0f), z(z0, z1);
  std::string s = "x,y,z\n";
  for (std::size_t i = 0; i < n; ++i)
    s += std::to_string(xy(rng)) + "," + std::to_string(xy(rng)) + "," + std::to_string(z(rng)) + "\n";
  return s;
}

/// `los --matrix` streams its matrix into a temporary file while it traces: the signal arrives
/// while that file is being written, and it must go.
void interrupt_matrix(int sig, const std::string& word) {
  TempDir dir;
  dir.write("from.csv", random_points_csv(6000, 0.1f, 6.0f, 1));
  dir.write("to.csv", random_points_csv(6000, 0.1f, 6.0f, 2));
  dir.write("m.csv", "the previous matrix\n");
  Process p({"los", data_file("city_block.off").string(), "--from", "from.csv", "--to", "to.csv", "-o", "counts.csv",
             "--matrix", "m.csv", "--threads", "2"},
            {.cwd = dir.path()});
  ASSERT_TRUE(wait_for([&] { return has_temporary(dir) || !p.running(); }));
  ASSERT_TRUE(p.running()) << "the run ended before it could be interrupted";
  std::this_thread::sleep_for(100ms);  // a few rows into the file
  p.send(sig);
  const RunResult r = p.wait();
  expect_interrupted(r, sig, word);
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"from.csv", "m.csv", "to.csv"}));
  EXPECT_EQ(read_file(dir / "m.csv"), "the previous matrix\n");
}

TEST(CliSignals, SigtermWhileTheMatrixIsStreamedRemovesItsTemporaryFile) { interrupt_matrix(SIGTERM, "terminated"); }

TEST(CliSignals, SigintWhileTheMatrixIsStreamedRemovesItsTemporaryFile) { interrupt_matrix(SIGINT, "interrupted"); }

TEST(CliSignals, AnIgnoredSigintStaysIgnoredAsForNohupAndBackgroundJobs) {
  // A non-interactive shell starts `cmd &` with SIGINT ignored; quadvis must not re-enable it.
  TempDir dir;
  Process p({"ao", data_file("icosphere.off").string(), "-o", "ao.csv", "--samples", "4096", "--quiet"},
            {.cwd = dir.path(), .ignored_signals = {SIGINT}});
  ASSERT_TRUE(wait_for([&] { return cpu_seconds(p.pid()) >= 0.3 || !p.running(); }));
  p.send(SIGINT);
  const RunResult r = p.wait();
  EXPECT_EQ(r.signal, 0);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "ao.csv"));
}

}  // namespace
}  // namespace quadvis::test
