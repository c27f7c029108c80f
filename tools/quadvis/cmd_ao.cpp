// quadvis ao: not yet written (a stub so the binary links while it is being built).
#include "command.hpp"

namespace quadvis::cli {
void add_ao(CLI::App&, Runner&) {}
}  // namespace quadvis::cli
