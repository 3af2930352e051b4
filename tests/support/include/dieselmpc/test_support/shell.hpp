// A command line run by the shell in a child process (e.g. the `dieselmpc` executable, which loads the real FMU
// archives), with what it printed: one copy instead of one per suite. Header-only; link dieselmpc::test_support.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace dieselmpc::test_support {

// Runs `command 2>&1` through popen: its exit status (128 + the signal's number when a signal ended it, -1 when
// it could not be started); `output` gets all it wrote to stdout and stderr, in order.
inline int run_shell(const std::string& command, std::string& output) {
  output.clear();
  std::FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::array<char, 4096> buf;
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) output.append(buf.data(), n);
  const int st = ::pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

}  // namespace dieselmpc::test_support
