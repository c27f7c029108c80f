#pragma once
// The first oracle: every triangle against every ray, with the same watertight test and the
// same skip and tie rules as the BVHs — so any difference is the tree's fault.
#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <vector>

namespace quadvis::test {

class BruteForceTracer final : public Tracer {
public:
  explicit BruteForceTracer(const Mesh& mesh);
  using Tracer::intersect;
  using Tracer::occluded;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override;
  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override;
  std::string name() const override { return "brute-force"; }

private:
  const Mesh& mesh_;
  std::vector<std::uint8_t> degenerate_;  ///< per triangle, computed once
};

}  // namespace quadvis::test
