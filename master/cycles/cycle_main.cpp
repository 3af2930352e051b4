// dieselmpc cycle: write a cycle's or the step/ramp case's exogenous-input CSV for `simulate --input`,
// denormalized against the calibration's full-load curve, and print the characteristic speeds used.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "cli/subcommands.hpp"
#include "cycles/from_calibration.hpp"
#include "cycles/shipped_scenario.hpp"
#include "dieselmpc/datadir/datadir.hpp"


namespace dieselmpc::cli {

namespace {

const char* kUsage = R"(usage: dieselmpc cycle whtc|ftp|step-ramp [options]

Writes the exogenous inputs of a cycle (WHTC per UN GTR No. 4, US heavy-duty FTP per 40 CFR 86.1333 /
1065.610) or of the paper's step/ramp case as CSV for `dieselmpc simulate --input`: time [s], N_e [rpm],
w_inj_trg [mg/stroke], M_e_ref [N.m] on the simulation's step, after a warm-up that holds the first
operating point. Prints the characteristic speeds used and how many records were clamped to the
plant's speed range. docs/cycles.md.

  --calibration DIR   folder with full_load_curve.csv and torque_fuel_map.csv (default: resources/calibration)
  --idle RPM          warm idle speed, the WHTC's n_idle and the FTP's f_nidle (default 600)
  --step H            simulation step [s] (default 0.05)
  --warmup T          warm-up [s] (default: 100 for the cycles, 30 for step-ramp, as the paper)
  --motoring M        WHTC motoring torque: curve (closed-throttle curve, default) or forty (-40 % of full load)
  --file FILE         the cycle or step/ramp table (default: cycles/whtc.csv, ftp_hd.csv, step_ramp.csv)
  --output FILE       the CSV to write (default: <whtc|ftp|step_ramp>_inputs.csv)
  --quiet             print nothing but errors
)";

// The CLI's Args lives with the subcommand table (master/cli), which references every subcommand; this entry
// parses its few options itself so that it links without them (and into tests).
class Options {
public:
  Options(int argc, char** argv) : args_(argv + 1, argv + argc) {}
  bool done() const { return i_ >= args_.size(); }
  bool flag(const char* name) {
    if (done() || args_[i_] != name) return false;
    ++i_;
    return true;
  }
  bool option(const char* name, std::string& value) {
    if (done()) return false;
    const std::string& a = args_[i_];
    const std::string n = name;
    if (a == n) {
      if (i_ + 1 >= args_.size()) throw UsageError(n + " needs a value");
      value = args_[i_ + 1];
      i_ += 2;
      return true;
    }
    if (a.size() > n.size() && a.compare(0, n.size(), n) == 0 && a[n.size()] == '=') {
      value = a.substr(n.size() + 1);
      ++i_;
      return true;
    }
    return false;
  }
  bool option(const char* name, double& value) {
    std::string s;
    if (!option(name, s)) return false;
    char* end = nullptr;
    value = std::strtod(s.c_str(), &end);
    if (s.empty() || *end != '\0' || !std::isfinite(value)) throw UsageError(std::string(name) + " " + s + ": not a finite number");
    return true;
  }
  std::string positional() {
    if (args_[i_].size() > 1 && args_[i_][0] == '-') throw UsageError("unknown option '" + args_[i_] + "'");
    return args_[i_++];
  }

private:
  std::vector<std::string> args_;
  std::size_t i_ = 0;
};

}  // namespace

int cycle_main(int argc, char** argv) {
  Options a(argc, argv);
  std::string which, calib = (datadir::resources_dir() / "calibration").string(), file, output, motoring = "curve";
  double idle = cycles::kDefaultIdle_rpm, step = cycles::kDefaultStep, warmup = -1;
  bool quiet = false;
  while (!a.done()) {
    if (a.flag("--help") || a.flag("-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a.option("--calibration", calib) || a.option("--idle", idle) || a.option("--step", step) ||
        a.option("--warmup", warmup) || a.option("--motoring", motoring) || a.option("--file", file) ||
        a.option("--output", output))
      continue;
    if (a.flag("--quiet")) {
      quiet = true;
      continue;
    }
    std::string arg = a.positional();  // refuses unknown options
    if (!which.empty()) throw UsageError("unexpected argument '" + arg + "'");
    which = arg;
  }
  if (which != "whtc" && which != "ftp" && which != "step-ramp")
    throw UsageError(which.empty() ? "name the scenario: whtc, ftp or step-ramp" : "unknown scenario '" + which + "'");
  if (motoring != "curve" && motoring != "forty") throw UsageError("--motoring must be curve or forty");
  if (!(step > 0)) throw UsageError("--step must be positive");

  cycles::ShippedScenarioOptions so;
  so.calibration_dir = calib;
  so.idle_rpm = idle;
  so.step_s = step;
  so.warmup_s = warmup;
  so.whtc_motoring = motoring == "forty" ? cycles::WhtcMotoring::FortyPercentFullLoad : cycles::WhtcMotoring::MotoringCurve;
  so.file = file;
  const cycles::Scenario s = cycles::make_shipped_scenario(cycles::parse_shipped_scenario(which), so);
  std::vector<std::string> comments;
  char made[1024];
  std::snprintf(made, sizeof made, "made by: dieselmpc cycle %s --calibration %s --idle %g --step %g --warmup %g%s",
                which.c_str(), calib.c_str(), idle, step, s.warmup_s, motoring == "forty" ? " --motoring forty" : "");
  comments.push_back(made);
  if (output.empty()) output = (which == "step-ramp" ? std::string("step_ramp") : which) + "_inputs.csv";
  cycles::write_scenario_csv(output, s, comments);
  if (!quiet) {
    for (const auto& line : s.notes) std::printf("%s\n", line.c_str());
    std::printf("wrote %s: %zu rows, %g s (warm-up %g s) at %g s\n", output.c_str(), s.size(), s.end_s(), s.warmup_s, s.step_s);
  }
  return 0;
}

}  // namespace dieselmpc::cli
