// quadvis bench: not yet written (a stub so the binary links while it is being built).
#include "command.hpp"

namespace quadvis::cli {
void add_bench(CLI::App&, Runner&) {}
}  // namespace quadvis::cli
