// `dieselmpc identify` on the command table: master/identify/command.hpp.
#include <limits>
#include <stdexcept>

#include "command_line.hpp"
#include "identify/command.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc identify [options]
Identifies the LPV emissions model (x = NOx, soot; u = p_im, chi_egr, w_inj; normalised) and the airpath LPV
model (z = p_im, chi_egr; v = u_egr, u_vgt % open; B_f for fuel) at every point of the calibration grid, by
co-simulating plant + emissions FMU with random binary perturbations of EGR, VGT and fuel, and writes the
table file the controller reads (docs/identify.md).

systems:
  --plant FMU             plant FMU [<build>/fmus/DieselAirpath.fmu]
  --emissions FMU         emissions FMU [<build>/fmus/EmissionsNN.fmu] (the paper's; EmissionsPhysics.fmu also fits)
  --map ROLE=NAME         variable of a role (N_e w_inj u_egr u_vgt p_im chi_egr NOx soot), repeatable
  --connect IN=SRC        feed emissions input IN from plant output SRC (or N_e|w_inj|u_egr|u_vgt), repeatable
  --param COMP.VAR=VALUE  parameter of plant.* or emissions.*, repeatable
grid and baseline:
  --calibration DIR       folder with baseline_calibration.csv [resources/calibration]
  --provisional           ignore the calibration: default grid, EGR 20 %, VGT 60 % open everywhere
  --grid-speeds LIST      replace the grid's speeds [rpm], "a,b,c" (positions interpolated)
  --grid-fuels LIST       replace the grid's fuels [mg/stroke]
  --points LIST           identify only these grid points, "i:j,i:j" (indices from 0)
excitation and fit:
  --ts-emissions S        EMPC sample time [0.1]
  --ts-airpath S          airpath MPC sample time = communication step [0.05]
  --settle S              baseline held before recording [10]
  --record S              excited record length [60]
  --hold S                after it, six settled holds at baseline +- amplitude (EGR, VGT, fuel) that give the
                          airpath's steady-state gains, which its fit keeps [20]; 0: plain one-step LS
  --clock S               random-binary clock [0.5]
  --amp-egr PCT --amp-vgt PCT   amplitudes [3, 3] (% points)
  --amp-fuel FRAC --amp-fuel-min MG   fuel amplitude max(FRAC x w_inj, MG) [0.03, 0.5]
  --seed N                base seed [20240611]
  --max-condition X       flag fits whose scaled regressor condition number exceeds X [1000]
  --max-radius R          bound the spectral radius of the fitted A, A~ to R (constrained LS) [0.995]
  --no-radius-bound       plain LS (points with a radius >= 1 are then flagged UNSTABLE_*)
  --emissions-radius-free do not bound the emissions' radius by the airpath's (a dynamic emissions FMU)
run:
  --threads N             worker threads [2]
  --out FILE              table file [resources/lpv/lpv_tables.txt]
  --quiet                 no per-point progress
validation (paper Fig. 8; needs the calibration's three tables and the cycle driver):
  --validate              after identifying, validate on the first 600 s of the WHTC
  --validate-only         only validate the table given by --out
  --open-loop             validate with EGR/VGT at the look-up positions instead of the closed loop
  --controller FMU        closed loop: the controller [<build>/fmus/HierarchicalMPC.fmu], given the validated table
  --tuning SSV            its tuning [resources/hierarchicalmpc/baseline.ssv] (baseline: empc_enabled = false)
  --plot FILE             PNG (or .svg) of the traces [<out folder>/whtc_validation.png]
  --trace FILE            also write the traces as CSV (EMPC sample time)
  --warmup S              held first record before the 600 s [20]
Exit status: 0 all points identified (flags are reported, not errors), 1 any point failed or an error,
2 command-line mistake.
)";
// The system configuration refuses a malformed mapping or connection: a command-line mistake.
template <class Add>
void system_entry(Add add, identify::SystemConfig& system, const std::string& entry) {
  try {
    add(system, entry);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

}  // namespace

Command identify_command(CLI::App& root) {
  auto o = std::make_shared<identify::IdentifyOptions>();
  identify::GridConfig& g = o->grid;
  identify::ExcitationConfig& ex = g.excitation;
  CLI::App* app = add_command(root, "identify", kUsage);
  path(*app, "--plant", g.system.plant_fmu);
  path(*app, "--emissions", g.system.emissions_fmu);
  value(*app, "--map", [&g](const std::string& s) { system_entry(identify::add_name_mapping, g.system, s); });
  value(*app, "--connect", [&g](const std::string& s) { system_entry(identify::add_connection, g.system, s); });
  texts(*app, "--param", g.system.params);
  text(*app, "--calibration", o->calibration_dir);
  set_true(*app, "--provisional", o->provisional);
  value(*app, "--grid-speeds", [o](const std::string& s) { o->speeds = identify::parse_axis("--grid-speeds", s); });
  value(*app, "--grid-fuels", [o](const std::string& s) { o->fuels = identify::parse_axis("--grid-fuels", s); });
  value(*app, "--points", [&g](const std::string& s) {
    for (const auto& p : identify::parse_points("--points", s)) g.only.push_back(p);
  });
  number(*app, "--ts-emissions", ex.ts_emissions_s);
  number(*app, "--ts-airpath", ex.ts_airpath_s);
  number(*app, "--settle", ex.settle_s);
  number(*app, "--record", ex.record_s);
  number(*app, "--hold", ex.hold_s);
  number(*app, "--clock", ex.clock_s);
  number(*app, "--amp-egr", ex.amp_egr_pct);
  number(*app, "--amp-vgt", ex.amp_vgt_pct);
  number(*app, "--amp-fuel", ex.amp_fuel_frac);
  number(*app, "--amp-fuel-min", ex.amp_fuel_min_mg);
  number(*app, "--max-condition", g.ls.max_condition);
  value(*app, "--max-radius", [&g](const std::string& s) {
    g.ls.max_spectral_radius = finite_number("--max-radius", s);
    if (!(g.ls.max_spectral_radius > 0)) throw UsageError("--max-radius must be > 0");
  });
  flag(*app, "--emissions-radius-free", [&g] { g.ls.emissions_no_slower_than_airpath = false; });
  flag(*app, "--no-radius-bound", [&g] { g.ls.max_spectral_radius = std::numeric_limits<double>::infinity(); });
  value(*app, "--seed", [&ex](const std::string& s) { ex.seed = non_negative_integer("--seed", s); });
  value(*app, "--threads", [&g](const std::string& s) {
    const unsigned long long n = non_negative_integer("--threads", s);
    if (n < 1 || n > 256) throw UsageError("--threads must be 1..256");
    g.threads = static_cast<int>(n);
  });
  text(*app, "--out", o->out);
  set_true(*app, "--quiet", o->quiet);
  set_true(*app, "--validate", o->validate);
  set_true(*app, "--validate-only", o->validate_only);
  set_true(*app, "--open-loop", o->open_loop);
  text(*app, "--controller", o->controller);
  text(*app, "--tuning", o->tuning);
  text(*app, "--plot", o->plot);
  text(*app, "--trace", o->trace);
  number(*app, "--warmup", o->warmup_s);
  Command c{app, kUsage, nullptr, [o] { return identify::run(*o); }};
  c.command_line = &o->command_line;
  return c;
}

}  // namespace dieselmpc::cli
