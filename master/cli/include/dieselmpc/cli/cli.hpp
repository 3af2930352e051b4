// The `dieselmpc` command line: one table of commands (commands.cpp) on CLI11, each parsed into its
// pipeline step's typed options and run by the step's run function. The only place naming every step.
#pragma once

namespace dieselmpc::cli {

// The whole command: argv[0] is the program, argv[1] the command. Prints usage mistakes with the
// command's hint (exit status 2) and errors (exit status 1); returns the exit status.
int run(int argc, char** argv);

// One command: argv[0] is its name ("cycle", "paper", ...). Returns its exit status; a command-line
// mistake is thrown as dieselmpc::UsageError (common/usage_error.hpp), other failures as they come.
int run_command(int argc, char** argv);

}  // namespace dieselmpc::cli
