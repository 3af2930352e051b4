#include "dieselmpc/cli/cli.hpp"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "command_line.hpp"

#ifndef DIESELMPC_VERSION
#define DIESELMPC_VERSION "unknown"
#endif

namespace dieselmpc::cli {

namespace {

void usage(std::FILE* out) {
  std::fprintf(out, "usage: dieselmpc <command> [options]   (dieselmpc <command> --help for details)\n\ncommands:\n");
  for (const auto& c : command_lines()) std::fprintf(out, "  %-10s %s\n", c.name, c.help);
}

bool is_command(const std::string& name) {
  const auto& t = command_lines();
  return std::any_of(t.begin(), t.end(), [&](const CommandLine& c) { return name == c.name; });
}

}  // namespace

int run_command(int argc, char** argv) {
  CLI::App root("dieselmpc");
  root.set_help_flag();
  root.require_subcommand(1, 1);  // a second command name is an argument of the first
  std::vector<Command> commands = make_commands(root);
  std::vector<std::string> args(argv, argv + argc);
  const std::string command_line = joined_command(args);
  std::reverse(args.begin(), args.end());  // CLI11 takes them last first
  try {
    root.parse(args);
  } catch (const HelpRequested& h) {
    std::fputs(h.usage.c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    throw UsageError(e.what());
  }
  // The innermost command given (sweep collect rather than sweep).
  const Command* chosen = nullptr;
  for (const auto& c : commands)
    if (c.app->parsed()) chosen = &c;
  if (!chosen) throw UsageError("unknown command");
  for (const auto& c : commands) {
    if (!c.app->parsed()) continue;
    for (const auto& arg : c.app->remaining()) {
      if ((arg.size() > 1 && arg[0] == '-') || !c.positional) throw UsageError("unknown option '" + arg + "'");
      c.positional(arg);
    }
  }
  if (chosen->command_line) *chosen->command_line = command_line;
  return chosen->run();
}

int run(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    if (cmd == "help" && argc > 2 && is_command(argv[2])) {
      char help[] = "--help";
      char* args[] = {argv[2], help, nullptr};
      return run_command(2, args);
    }
    usage(stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::printf("dieselmpc " DIESELMPC_VERSION "\n");
    return 0;
  }
  if (!is_command(cmd)) {
    std::fprintf(stderr, "dieselmpc: unknown command '%s'\n\n", cmd.c_str());
    usage(stderr);
    return 2;
  }
  try {
    return run_command(argc - 1, argv + 1);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "dieselmpc %s: %s (see dieselmpc %s --help)\n", cmd.c_str(), e.what(), cmd.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dieselmpc %s: error: %s\n", cmd.c_str(), e.what());
    return 1;
  }
}

}  // namespace dieselmpc::cli
