// The pieces every command of the table is made of (private to master/cli): a CLI11 subcommand whose
// options are bound to the step's typed options, its help text, what its positional arguments are, and the
// step's run function. Values are converted with the messages the commands have always given.
#pragma once

#include <CLI/CLI.hpp>

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/common/usage_error.hpp"

namespace dieselmpc::cli {

struct Command {
  CLI::App* app = nullptr;
  std::string usage;                                   // printed by `dieselmpc <name> --help`
  std::function<void(const std::string&)> positional;  // each positional argument in order; null: refused
  std::function<int()> run;                            // after parsing: the step's run function
  std::string* command_line = nullptr;                 // set to "dieselmpc <command> <arguments>" before run
};

// The table: one subcommand of `root` per pipeline step (commands.cpp), in the order `dieselmpc --help`
// lists them; nested commands (sweep collect, sweep task) follow their parent.
std::vector<Command> make_commands(CLI::App& root);

// One line per command for `dieselmpc --help`.
struct CommandLine {
  const char* name;
  const char* help;
};
const std::vector<CommandLine>& command_lines();

// Thrown by a command's help flag while parsing, where it stands on the command line (so mistakes before
// it are reported first, as they always were).
struct HelpRequested {
  std::string usage;
};

// A subcommand with the `-h, --help` flag printing `usage` (and no other CLI11 help).
CLI::App* add_command(CLI::App& parent, const std::string& name, const std::string& usage);

// --name VALUE or --name=VALUE; `set` gets each occurrence in command-line order (so the last one wins,
// or a repeatable option collects them). `names` as CLI11 takes them ("-o,--output").
CLI::Option* value(CLI::App& app, const std::string& names, std::function<void(const std::string&)> set);
CLI::Option* flag(CLI::App& app, const std::string& names, std::function<void()> set);

// Typed bindings with the commands' conversion messages.
CLI::Option* text(CLI::App& app, const std::string& names, std::string& field);
CLI::Option* path(CLI::App& app, const std::string& names, std::filesystem::path& field);
CLI::Option* texts(CLI::App& app, const std::string& names, std::vector<std::string>& field);  // repeatable
CLI::Option* number(CLI::App& app, const std::string& names, double& field);        // finite
CLI::Option* count(CLI::App& app, const std::string& names, unsigned long long& field);  // >= 0
CLI::Option* set_true(CLI::App& app, const std::string& names, bool& field);
CLI::Option* set_false(CLI::App& app, const std::string& names, bool& field);

// "--step x: not a finite number", "--jobs -1: not a non-negative integer".
double finite_number(const std::string& option, const std::string& text);
unsigned long long non_negative_integer(const std::string& option, const std::string& text);

// "dieselmpc" followed by the arguments as given: the command line written into files' provenance.
std::string joined_command(const std::vector<std::string>& args);

}  // namespace dieselmpc::cli
