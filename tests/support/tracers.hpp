#pragma once
// Every tracer under test, by name, so tests can be parameterised over all of them:
// the quad-BVH on each kernel path this CPU runs, and the binary BVH.
#include <quadvis/bvh.hpp>

#include <memory>
#include <string>
#include <vector>

namespace quadvis::test {

/// "qbvh-scalar", "qbvh-sse41" (when available), "bvh2".
std::vector<std::string> tracer_names();
std::unique_ptr<Tracer> make_tracer(const std::string& name, const Mesh& mesh, const BuildOptions& options = {});

}  // namespace quadvis::test
