// quadvis visibility: not yet written (a stub so the binary links while it is being built).
#include "command.hpp"

namespace quadvis::cli {
void add_visibility(CLI::App&, Runner&) {}
}  // namespace quadvis::cli
