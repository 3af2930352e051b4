// `dieselmpc dyno` on the command table: master/dyno/include/dieselmpc/dyno/command.hpp.
#include "command_line.hpp"
#include "dieselmpc/dyno/command.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc dyno [options]

The virtual test cell: the plant and emissions FMUs run through the master with the cell's instruments
(transport delays, lags, seeded noise), giving the two datasets of the paper's Sec. 2.1 (docs/dyno.md):
  steady_state.csv  idle, motoring and speed-load sites up to the full-load curve, at each the baseline
                    EGR/VGT and eight moves around it; each point ramped to, held until stable, averaged
  transient.csv     a seeded random program of tip-ins, tip-outs, speed ramps and actuator moves, 10 Hz,
                    the analysers time-aligned to the engine signals (then the --closed-loop segments)

options:
  --out DIR              output folder [resources/dyno]
  --seed N               seed of the transient program and of every sensor's noise [1]
  --points N             steady-state points [306]
  --duration S           transient duration in s; samples = 10 S + 1 [1200]
  --coupled-steps SHARE  share of the transient program's tip-ins and tip-outs that step EGR and VGT with the
                         fuel, towards the side an airpath controller takes (docs/dyno.md) [0.5]
  --closed-loop S        append to transient.csv, per controller tuning, S s of a drive program (speed and
                         fuel demand; tip-ins, tip-outs, speed ramps, idle) with the controller setting the
                         actuators and the fuel in the closed-loop cell [0: none]
  --closed-loop-speeds LO:HI  the closed-loop drive program's start speed and speed-ramp targets in LO-HI rpm
                         (at least 400 rpm wide inside the envelope; idle events still go to idle) [the envelope's]
  --closed-loop-idle SHARE  the closed-loop drive program's share of idle events, counted with the open-loop
                         program's actuator moves (the other events keep their ratios) [0.1]
  --closed-loop-system FILE.ssd  the cell with the controller [resources/dyno/test_cell_closed_loop.ssd;
                         resources/dyno/test_cell_closed_loop_nn.ssd: the controller reads the FMU folder's
                         emissions network, the cell still records its own emissions unit]
  --tunings DIR          the controller tunings, one segment per DIR/*.ssv in name order [resources/hierarchicalmpc]
  --only steady|transient  run one dataset only
  --threads N            steady-state sites run in parallel [2]
  --system FILE.ssd      test-cell system [resources/dyno/test_cell.ssd of the source tree]
  --fmu-dir DIR          where FMUs named by the system are found when not next to it [<build>/fmus]
  --param comp.var=V     set a parameter of a component (repeatable), e.g. plant.rtol=1e-7
  --calibration DIR      baseline EGR/VGT and full-load curve tables [resources/calibration]
  --provisional-baseline use the provisional envelope of docs/dyno.md instead of calibration tables
  --ramp S               command ramp between steady-state points [3]
  --settle-min S         hold after the ramp before the stability check [15]
  --settle-max S         a point not stable by then fails [300]
  --average S            averaging window [30]
  --no-noise             instruments without noise (delays and lags kept)
  --no-align             transient readings as read, not time-aligned by the instruments' t50
  --truth                also write *_truth.csv: steady state without noise, transient before the instruments
  --quiet                no progress lines
)";
}  // namespace

Command dyno_command(CLI::App& root) {
  auto o = std::make_shared<dyno::DynoOptions>();
  CLI::App* app = add_command(root, "dyno", kUsage);
  path(*app, "--out", o->out);
  count(*app, "--seed", o->seed);
  count(*app, "--points", o->points);
  number(*app, "--duration", o->duration_s);
  count(*app, "--threads", o->threads);
  number(*app, "--coupled-steps", o->coupled_step_share);
  number(*app, "--closed-loop", o->closed_loop_s);
  value(*app, "--closed-loop-speeds", [o](const std::string& s) {
    const auto colon = s.find(':');
    if (colon == std::string::npos) throw UsageError("--closed-loop-speeds " + s + ": expected LO:HI in rpm");
    o->closed_loop_speed_min_rpm = finite_number("--closed-loop-speeds", s.substr(0, colon));
    o->closed_loop_speed_max_rpm = finite_number("--closed-loop-speeds", s.substr(colon + 1));
    if (!(o->closed_loop_speed_min_rpm > 0 && o->closed_loop_speed_max_rpm > o->closed_loop_speed_min_rpm))
      throw UsageError("--closed-loop-speeds " + s + ": expected 0 < LO < HI in rpm");
  });
  number(*app, "--closed-loop-idle", o->closed_loop_idle_share);
  path(*app, "--closed-loop-system", o->closed_loop_system_file);
  path(*app, "--tunings", o->tuning_dir);
  value(*app, "--only", [o](const std::string& s) {
    if (s != "steady" && s != "transient") throw UsageError("--only " + s + ": use steady or transient");
    o->only = s;
  });
  path(*app, "--system", o->system_file);
  path(*app, "--fmu-dir", o->fmu_dir);
  texts(*app, "--param", o->params);
  value(*app, "--calibration", [o](const std::string& s) {
    o->calibration_dir = s;
    o->calibration_given = true;
  });
  set_true(*app, "--provisional-baseline", o->provisional_baseline);
  number(*app, "--ramp", o->steady.ramp_s);
  number(*app, "--settle-min", o->steady.settle_min_s);
  number(*app, "--settle-max", o->steady.settle_max_s);
  number(*app, "--average", o->steady.average_s);
  set_false(*app, "--no-noise", o->noise);
  set_false(*app, "--no-align", o->align);
  set_true(*app, "--truth", o->truth);
  set_true(*app, "--quiet", o->quiet);
  Command c{app, kUsage, nullptr, [o] { return dyno::run(*o); }};
  c.command_line = &o->command_line;
  return c;
}

}  // namespace dieselmpc::cli
