#include "support/tracers.hpp"

#include <stdexcept>

namespace quadvis::test {

std::vector<std::string> tracer_names() {
  std::vector<std::string> names;
  for (Isa isa : available_isas()) names.push_back(std::string("qbvh-") + isa_name(isa));
  names.push_back("bvh2");
  return names;
}

std::unique_ptr<Tracer> make_tracer(const std::string& name, const Mesh& mesh, const BuildOptions& options) {
  if (name == "bvh2") return Bvh2::build(mesh, options);
  for (Isa isa : available_isas())
    if (name == std::string("qbvh-") + isa_name(isa)) return Qbvh::build(mesh, options, isa);
  throw std::invalid_argument("unknown tracer " + name);
}

}  // namespace quadvis::test
