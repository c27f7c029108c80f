#include <quadvis/bvh.hpp>
#include <quadvis/error.hpp>

#include <algorithm>
#include <cstdlib>
#include <string>

namespace quadvis {

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar: return "scalar";
    case Isa::sse41: return "sse41";
    case Isa::avx2: return "avx2";
  }
  return "?";
}

std::vector<Isa> available_isas() {
  std::vector<Isa> isas{Isa::scalar};
  if (__builtin_cpu_supports("sse4.1")) isas.push_back(Isa::sse41);
  // The AVX2 kernels are SSE4.1 ones plus AVX2 packets: both must be there.
  if (__builtin_cpu_supports("sse4.1") && __builtin_cpu_supports("avx2")) isas.push_back(Isa::avx2);
  return isas;
}

bool isa_available(Isa isa) {
  const std::vector<Isa> isas = available_isas();
  return std::find(isas.begin(), isas.end(), isa) != isas.end();
}

bool traces_packets(Isa isa) { return isa == Isa::avx2 || isa == Isa::scalar; }

Isa default_isa() {
  const std::vector<Isa> isas = available_isas();
  const char* forced = std::getenv("QUADVIS_ISA");
  if (!forced || !*forced) return isas.back();
  std::string names;
  for (Isa isa : isas) {
    if (isa_name(isa) == std::string(forced)) return isa;
    names += std::string(names.empty() ? "" : ", ") + isa_name(isa);
  }
  throw InputError("QUADVIS_ISA=" + std::string(forced) + ": unknown or not supported here (available: " +
                   names + ")");
}

}  // namespace quadvis
