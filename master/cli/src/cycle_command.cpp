// `dieselmpc cycle` on the command table: master/cycles/include/dieselmpc/cycles/command.hpp.
#include "command_line.hpp"
#include "dieselmpc/cycles/command.hpp"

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
}  // namespace

Command cycle_command(CLI::App& root) {
  auto o = std::make_shared<cycles::CycleOptions>();
  CLI::App* app = add_command(root, "cycle", kUsage);
  text(*app, "--calibration", o->calibration_dir);
  number(*app, "--idle", o->idle_rpm);
  number(*app, "--step", o->step_s);
  number(*app, "--warmup", o->warmup_s);
  text(*app, "--motoring", o->motoring);
  text(*app, "--file", o->file);
  text(*app, "--output", o->output);
  set_true(*app, "--quiet", o->quiet);
  auto positional = [o](const std::string& arg) {
    if (!o->scenario.empty()) throw UsageError("unexpected argument '" + arg + "'");
    o->scenario = arg;
  };
  return {app, kUsage, positional, [o] { return cycles::run(*o); }};
}

}  // namespace dieselmpc::cli
