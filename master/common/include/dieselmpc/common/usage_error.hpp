// The one command-line mistake type: a pipeline step's run function throws it for options it refuses (a
// value out of range, a missing argument); the CLI (master/cli) throws it for what it cannot parse. The CLI
// prints it with the command's usage hint and ends with exit status 2.
#pragma once

#include <stdexcept>

namespace dieselmpc {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace dieselmpc
