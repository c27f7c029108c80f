#pragma once
// Whether this test binary is built with AddressSanitizer (the "asan" preset of CMakePresets.json).
#include <gtest/gtest.h>

namespace quadvis::test {

/// AddressSanitizer reserves terabytes of address space for its shadow memory at start-up, so a
/// process under an RLIMIT_AS (or an RLIMIT_DATA below what it has mapped) cannot even start:
/// tests of address-space limits skip in the sanitizer build, and run in every other.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif

}  // namespace quadvis::test

#define QUADVIS_SKIP_UNDER_ASAN()          \
  if (::quadvis::test::kAddressSanitizer) \
  GTEST_SKIP() << "address-space limits cannot apply to an AddressSanitizer build"
