#pragma once
// The bodies of quadvis's fuzz targets, shared by the libFuzzer binaries (fuzz_<target>.cpp,
// clang, -DQUADVIS_FUZZ=ON) and by the replay test (replay_test.cpp, any compiler), which runs
// every committed corpus and regression input through the same body on every CI run.
//
// A body takes any bytes. Refusing them with InputError is a correct answer; anything else — a
// crash, a hang, an exception of another type, or an accepted input whose result breaks the
// invariants the rest of quadvis assumes — is a finding: the body throws FuzzFailure (or lets the
// unexpected exception through), which the libFuzzer entry turns into an abort.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace quadvis::fuzz {

/// An accepted input whose result is wrong.
class FuzzFailure : public std::logic_error {
public:
  using std::logic_error::logic_error;
};

/// One fuzz target: its name (the folder of its corpus and regressions) and its body.
struct Target {
  std::string_view name;
  void (*body)(const std::uint8_t* data, std::size_t size);
};

/// io::read_csv on the bytes; the first byte chooses the column count (1..8).
void csv(const std::uint8_t* data, std::size_t size);
/// io::read_mesh on the bytes as a file with the target's extension; an accepted mesh must keep
/// the Mesh invariants, and small ones are built into a quad-BVH and traced.
void mesh_obj(const std::uint8_t* data, std::size_t size);
void mesh_off(const std::uint8_t* data, std::size_t size);
void mesh_ply(const std::uint8_t* data, std::size_t size);
void mesh_stl(const std::uint8_t* data, std::size_t size);
void mesh_om(const std::uint8_t* data, std::size_t size);
/// io::read_vtp on the bytes; accepted data must be self-consistent (cells name points that
/// exist, arrays have whole tuples).
void vtp(const std::uint8_t* data, std::size_t size);
/// load_qbvh and read_qbvh_info on the bytes after the first, which picks the mesh the file is
/// loaded against (byte % 3) and, when its top bit is set, recomputes both checksums first so
/// that mutations reach the structure checks. An accepted tree must answer every ray exactly as
/// the tree built from the mesh.
void qbvh(const std::uint8_t* data, std::size_t size);

/// Every target, in a fixed order.
const std::vector<Target>& targets();

/// Runs a body the way libFuzzer wants it: returns 0, or prints the finding and aborts.
int run_or_abort(void (*body)(const std::uint8_t*, std::size_t), const std::uint8_t* data, std::size_t size);

}  // namespace quadvis::fuzz
