// Replays every committed input of every fuzz target — the seed corpus (tests/fuzz/corpus/<target>)
// and the inputs that once made a target fail (tests/fuzz/regressions/<target>) — through the
// target's body, in the ordinary build, without libFuzzer: a fixed finding stays fixed.
#include "fuzz_targets.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <ostream>
#include <string>
#include <vector>

namespace quadvis::fuzz {

/// Test names and messages show a target by its name, not its bytes.
void PrintTo(const Target& target, std::ostream* out) { *out << target.name; }

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> inputs_in(const fs::path& folder) {
  std::vector<fs::path> files;
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return files;
  for (const auto& e : fs::directory_iterator(folder))
    if (e.is_regular_file() && e.path().filename().string().front() != '.') files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<std::uint8_t> bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Runs the body on each file; a failure names the file. Each input must also finish quickly: a
/// hang that was fixed must not come back as a slow crawl.
void replay(const Target& target, const std::vector<fs::path>& files) {
  for (const fs::path& file : files) {
    const std::vector<std::uint8_t> data = bytes_of(file);
    const auto start = std::chrono::steady_clock::now();
    try {
      target.body(data.data(), data.size());
    } catch (const FuzzFailure& e) {
      ADD_FAILURE() << file << ": " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << file << ": unexpected exception: " << e.what();
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(seconds, 10.0) << file << " took " << seconds << " s";
  }
}

class FuzzReplay : public ::testing::TestWithParam<Target> {};

TEST_P(FuzzReplay, EverySeedInputIsRefusedWithInputErrorOrReadIntoAValidResult) {
  const auto files = inputs_in(fs::path(QUADVIS_FUZZ_DIR) / "corpus" / std::string(GetParam().name));
  ASSERT_FALSE(files.empty()) << "no seed corpus for " << GetParam().name;
  replay(GetParam(), files);
}

TEST_P(FuzzReplay, EveryInputThatOnceFailedNowPasses) {
  replay(GetParam(), inputs_in(fs::path(QUADVIS_FUZZ_DIR) / "regressions" / std::string(GetParam().name)));
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzReplay, ::testing::ValuesIn(targets()),
                         [](const ::testing::TestParamInfo<Target>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace quadvis::fuzz
