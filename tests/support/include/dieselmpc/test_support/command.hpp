// The `dieselmpc` command run inside the test process, as the shell runs it (the CLI's command table, its
// exit status). Header-only; a suite that includes it links dieselmpc::cli besides dieselmpc::test_support. Its
// output folder: a name in a Scratch (scratch.hpp), e.g. scratch / "out", which the command creates.
#pragma once

#include <string>
#include <vector>

#include "dieselmpc/cli/cli.hpp"

namespace dieselmpc::test_support {

// `dieselmpc <args...>` (e.g. {"calibrate", "--quiet", "--out", dir}): the command's exit status.
inline int run_dieselmpc(std::vector<std::string> args) {
  args.insert(args.begin(), "dieselmpc");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return dieselmpc::cli::run(static_cast<int>(argv.size()), argv.data());
}

}  // namespace dieselmpc::test_support
