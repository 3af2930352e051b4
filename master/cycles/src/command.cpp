// dieselmpc cycle: write a cycle's or the step/ramp case's exogenous-input CSV for `simulate --input`,
// denormalized against the calibration's full-load curve, and print the characteristic speeds used.
#include "dieselmpc/cycles/command.hpp"

#include <cstdio>
#include <string>
#include <vector>

#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/cycles/shipped_scenario.hpp"
#include "dieselmpc/datadir/datadir.hpp"

namespace dieselmpc::cycles {

std::string default_calibration_dir() { return (datadir::resources_dir() / "calibration").string(); }

int run(const CycleOptions& o) {
  const std::string& which = o.scenario;
  const std::string& calib = o.calibration_dir;
  const std::string& motoring = o.motoring;
  const double idle = o.idle_rpm, step = o.step_s, warmup = o.warmup_s;
  std::string output = o.output;
  if (which != "whtc" && which != "ftp" && which != "step-ramp")
    throw UsageError(which.empty() ? "name the scenario: whtc, ftp or step-ramp" : "unknown scenario '" + which + "'");
  if (motoring != "curve" && motoring != "forty") throw UsageError("--motoring must be curve or forty");
  if (!(step > 0)) throw UsageError("--step must be positive");

  ShippedScenarioOptions so;
  so.calibration_dir = calib;
  so.idle_rpm = idle;
  so.step_s = step;
  so.warmup_s = warmup;
  so.whtc_motoring = motoring == "forty" ? WhtcMotoring::FortyPercentFullLoad : WhtcMotoring::MotoringCurve;
  so.file = o.file;
  const Scenario s = make_shipped_scenario(parse_shipped_scenario(which), so);
  std::vector<std::string> comments;
  char made[1024];
  std::snprintf(made, sizeof made, "made by: dieselmpc cycle %s --calibration %s --idle %g --step %g --warmup %g%s",
                which.c_str(), calib.c_str(), idle, step, s.warmup_s, motoring == "forty" ? " --motoring forty" : "");
  comments.push_back(made);
  if (output.empty()) output = (which == "step-ramp" ? std::string("step_ramp") : which) + "_inputs.csv";
  write_scenario_csv(output, s, comments);
  if (!o.quiet) {
    for (const auto& line : s.notes) std::printf("%s\n", line.c_str());
    std::printf("wrote %s: %zu rows, %g s (warm-up %g s) at %g s\n", output.c_str(), s.size(), s.end_s(), s.warmup_s, s.step_s);
  }
  return 0;
}

}  // namespace dieselmpc::cycles
