// libFuzzer entry of one target; QUADVIS_FUZZ_TARGET names its body in fuzz_targets.hpp.
#include "fuzz_targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return quadvis::fuzz::run_or_abort(&quadvis::fuzz::QUADVIS_FUZZ_TARGET, data, size);
}
