#pragma once
// Each subcommand lives in its own cmd_<name>.cpp and registers itself with add_<name>():
// it declares its options on a CLI11 subcommand and, when that subcommand is parsed,
// sets `run` to the function that does the work and returns the exit status.
#include <CLI/CLI.hpp>

#include <functional>

namespace quadvis::cli {

using Runner = std::function<int()>;

void add_info(CLI::App& app, Runner& run);
void add_ao(CLI::App& app, Runner& run);
void add_los(CLI::App& app, Runner& run);
void add_visibility(CLI::App& app, Runner& run);
void add_check(CLI::App& app, Runner& run);
void add_bench(CLI::App& app, Runner& run);
void add_render(CLI::App& app, Runner& run);
void add_build(CLI::App& app, Runner& run);

/// --threads N: 0 and negatives are refused (exit 2); the default is every core.
CLI::Option* add_threads_option(CLI::App& cmd, int& threads);

}  // namespace quadvis::cli
