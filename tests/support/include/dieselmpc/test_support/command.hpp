// The `dieselmpc` command run inside the test process, as the shell runs it (the CLI's command table, its
// exit status), and the output folder such a run writes into. Header-only; a suite that includes it links
// dieselmpc::cli besides dieselmpc::test_support.
#pragma once

#include <unistd.h>  // getpid

#include <filesystem>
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

// <tmp>/<name>_<pid>, removed if an earlier run left it: a folder the command under test creates itself.
inline std::filesystem::path fresh_output_dir(const std::string& name) {
  const std::filesystem::path d = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  return d;
}

}  // namespace dieselmpc::test_support
