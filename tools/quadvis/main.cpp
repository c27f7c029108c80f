// quadvis: visibility on triangle meshes with a quad-BVH ray tracer.
#include "command.hpp"
#include "distributed.hpp"
#include "signals.hpp"

#include <quadvis/error.hpp>
#include <quadvis/version.hpp>

#include <fmt/core.h>

#include <cstdio>
#include <exception>

namespace quadvis::cli {

CLI::Option* add_threads_option(CLI::App& cmd, int& threads) {
  return cmd.add_option("--threads", threads, "worker threads (default: all cores)")
      ->check(CLI::Validator(
          [](std::string& value) -> std::string {
            int n = 0;
            try {
              std::size_t used = 0;
              n = std::stoi(value, &used);
              if (used != value.size()) return "'" + value + "' is not a whole number";
            } catch (const std::exception&) {
              return "'" + value + "' is not a whole number";
            }
            return n >= 1 ? std::string() : "must be at least 1, got " + value;
          },
          "N >= 1"));
}

}  // namespace quadvis::cli

namespace {

/// The exit status of a failed run: this rank's message printed unless another rank's stands
/// for it (distributed.hpp), then the end of the distributed run.
int failed(int status, const char* message) {
  if (quadvis::cli::dist::report_failure(status)) fmt::print(stderr, "quadvis: error: {}\n", message);
  return quadvis::cli::dist::finish(status);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace quadvis;
  cli::dist::init(argc, argv);  // under mpirun: this process is one rank of the run
  cli::install_interrupt_handlers();  // an interrupted run leaves no partial or temporary file
  CLI::App app{"quadvis: visibility on triangle meshes with a quad-BVH ray tracer"};
  app.set_version_flag("--version", std::string("quadvis ") + kVersion);
  app.require_subcommand(1);
  cli::Runner run;
  cli::add_info(app, run);
  cli::add_ao(app, run);
  cli::add_los(app, run);
  cli::add_visibility(app, run);
  cli::add_check(app, run);
  cli::add_bench(app, run);
  cli::add_render(app, run);
  cli::add_build(app, run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {  // --help, --version: once, not once per rank
      const int status = cli::dist::root() ? app.exit(e) : 0;
      return cli::dist::finish(status);
    }
    return failed(2, e.what());
  }
  try {
    return cli::dist::finish(run ? run() : 2);
  } catch (const cli::dist::PeerFailed& e) {
    return cli::dist::finish(e.status);  // the failing rank says why
  } catch (const InputError& e) {
    return failed(2, e.what());
  } catch (const RunError& e) {
    return failed(1, e.what());
  } catch (const std::exception& e) {
    return failed(1, e.what());
  }
}
