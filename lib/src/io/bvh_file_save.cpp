// save_qbvh (bvh_file.hpp): the .qbvh bytes come from quadvis_core (bvh/bvh_file.cpp, the only
// code that knows the layout); here they go through the atomic writer every output uses, so a
// failed or interrupted save leaves neither a partial file nor a temporary one.
#include "bvh/qbvh_impl.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/io.hpp>

namespace quadvis {

void save_qbvh(const Qbvh& bvh, const std::filesystem::path& path) {
  io::write_atomically(path, [&](const std::filesystem::path& tmp) { bvh::write_qbvh_file(bvh, tmp, path.string()); });
}

}  // namespace quadvis
