#pragma once
/// \file Errors a user sees. The CLI prints `quadvis: error: <what()>` and exits with exit_status().

#include <stdexcept>
#include <string>

namespace quadvis {

/// Bad usage or bad input (exit status 2). The message names the file and, for text, the line:
/// "pairs.csv:17: expected 6 numbers, got 5".
class InputError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Failure while working (exit status 1): a write that failed, a disagreement found by a check.
class RunError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

}  // namespace quadvis
