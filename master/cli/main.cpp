// dieselmpc: one command line for the whole pipeline; subcommands come from subcommands.cpp.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "cli/subcommands.hpp"

namespace {

void usage(std::FILE* out) {
  std::fprintf(out, "usage: dieselmpc <command> [options]   (dieselmpc <command> --help for details)\n\ncommands:\n");
  for (const auto& s : dieselmpc::cli::subcommands()) std::fprintf(out, "  %-10s %s\n", s.name, s.help);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  std::string cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    if (cmd == "help" && argc > 2) {
      for (const auto& s : dieselmpc::cli::subcommands())
        if (argv[2] == std::string(s.name)) {
          char help[] = "--help";
          char* args[] = {argv[2], help, nullptr};
          return s.main(2, args);
        }
    }
    usage(stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::printf("dieselmpc " DIESELMPC_VERSION "\n");
    return 0;
  }
  for (const auto& s : dieselmpc::cli::subcommands()) {
    if (cmd != s.name) continue;
    try {
      return s.main(argc - 1, argv + 1);
    } catch (const dieselmpc::cli::UsageError& e) {
      std::fprintf(stderr, "dieselmpc %s: %s (see dieselmpc %s --help)\n", s.name, e.what(), s.name);
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dieselmpc %s: error: %s\n", s.name, e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "dieselmpc: unknown command '%s'\n\n", cmd.c_str());
  usage(stderr);
  return 2;
}
