// quadvis los: not yet written (a stub so the binary links while it is being built).
#include "command.hpp"

namespace quadvis::cli {
void add_los(CLI::App&, Runner&) {}
}  // namespace quadvis::cli
