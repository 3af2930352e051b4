#include "cli/subcommands.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace dieselmpc::cli {

// The one table of subcommands. Keep the help to one line; details go in `dieselmpc <name> --help`.
const std::vector<Subcommand>& subcommands() {
  static const std::vector<Subcommand> table{
      {"simulate", "run a system (.ssd) or a single FMU with fixed communication steps; results to CSV", simulate_main},
      {"check", "check an FMI 2.0 Co-Simulation FMU as a strict importer would; non-zero exit on any problem", check_main},
      {"calibrate", "full-load curve, torque<->fuel map and baseline EGR/VGT calibration from the plant (NLopt)", calibrate_main},
      {"dyno", "virtual test cell: steady-state and transient datasets (plant + emissions FMUs, sensors)", dyno_main},
      {"identify", "LPV emissions and airpath models at the calibration grid from plant + emissions FMU co-simulation", identify_main},
      {"train", "the paper's NN training procedure on test-cell CSVs: weights file + error report", train_main},
      {"paper", "the paper's study: step/ramp, WHTC, FTP x baseline, EMPC-A..D; Tables 2-5, figures, KPIs, run summary", paper_main},
      {"sweep", "tuning sweeps (grid, list, Latin hypercube) in threads or as a SLURM job array, resumable; collect: CSV + Pareto front", sweep_main},
      {"cycle", "cycle/step-ramp exogenous inputs (WHTC GTR 4, FTP 40 CFR 1065) from the calibration; prints n_lo..f_ntest", cycle_main},
  };
  return table;
}

Args::Args(int argc, char** argv, std::string command) : command_(std::move(command)) {
  for (int i = 0; i < argc; ++i) args_.emplace_back(argv[i]);
}

bool Args::flag(const char* name) {
  if (done() || args_[i_] != name) return false;
  ++i_;
  return true;
}

bool Args::option(const char* name, std::string& value) {
  if (done()) return false;
  const std::string& a = args_[i_];
  const std::size_t n = std::strlen(name);
  if (a == name) {
    if (i_ + 1 >= args_.size()) throw UsageError(std::string(name) + " needs a value");
    value = args_[i_ + 1];
    i_ += 2;
    return true;
  }
  if (a.size() > n && a.compare(0, n, name) == 0 && a[n] == '=') {
    value = a.substr(n + 1);
    ++i_;
    return true;
  }
  return false;
}

bool Args::option(const char* name, double& value) {
  std::string s;
  if (!option(name, s)) return false;
  char* end = nullptr;
  errno = 0;
  value = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(value))
    throw UsageError(std::string(name) + " " + s + ": not a finite number");
  return true;
}

bool Args::option(const char* name, unsigned long long& value) {
  std::string s;
  if (!option(name, s)) return false;
  char* end = nullptr;
  errno = 0;
  value = std::strtoull(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno == ERANGE || s[0] == '-')
    throw UsageError(std::string(name) + " " + s + ": not a non-negative integer");
  return true;
}

std::string Args::positional() {
  if (done()) throw UsageError("missing argument");
  if (args_[i_].size() > 1 && args_[i_][0] == '-') unknown();
  return args_[i_++];
}

void Args::unknown() const { throw UsageError("unknown option '" + args_[i_] + "'"); }

}  // namespace dieselmpc::cli
