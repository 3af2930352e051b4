// The `dieselmpc` command line: one table of subcommands (subcommands.cpp). A pipeline step adds
// itself with one line in that table and, in its own CMakeLists.txt,
//   target_link_libraries(dieselmpc PRIVATE <its library>)
#pragma once

#include <string>
#include <vector>

namespace dieselmpc::cli {

struct Subcommand {
  const char* name;
  const char* help;  // one line
  int (*main)(int argc, char** argv);  // argv[0] is the subcommand name; returns the exit status
};

const std::vector<Subcommand>& subcommands();

int simulate_main(int argc, char** argv);
int check_main(int argc, char** argv);
int calibrate_main(int argc, char** argv);  // master/calibrate
int dyno_main(int argc, char** argv);       // master/dyno
int identify_main(int argc, char** argv);   // master/identify
int train_main(int argc, char** argv);      // master/train
int cycle_main(int argc, char** argv);      // master/cycles
int paper_main(int argc, char** argv);      // master/paper
int sweep_main(int argc, char** argv);      // master/sweep

// Small helpers shared by subcommands: "--name value" / "--name=value" parsing with clear errors.
class Args {
public:
  Args(int argc, char** argv, std::string command);
  bool done() const { return i_ >= args_.size(); }
  const std::string& peek() const { return args_[i_]; }
  // If the next argument is `flag` (or `flag=...`), consumes it and returns true.
  bool flag(const char* name);
  bool option(const char* name, std::string& value);  // --name VALUE or --name=VALUE
  bool option(const char* name, double& value);
  bool option(const char* name, unsigned long long& value);
  std::string positional();  // throws on options
  [[noreturn]] void unknown() const;
  const std::string& command() const { return command_; }

private:
  std::vector<std::string> args_;
  std::size_t i_ = 1;
  std::string command_;
};

// Thrown for command-line mistakes: printed with the subcommand's usage hint, exit status 2.
struct UsageError : std::exception {
  explicit UsageError(std::string m) : msg(std::move(m)) {}
  const char* what() const noexcept override { return msg.c_str(); }
  std::string msg;
};

}  // namespace dieselmpc::cli
