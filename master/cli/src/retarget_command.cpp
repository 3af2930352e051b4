// `dieselmpc retarget` on the command table: master/retarget/include/dieselmpc/retarget/retarget.hpp.
#include <cmath>

#include "command_line.hpp"
#include "dieselmpc/calibrate/command.hpp"
#include "dieselmpc/retarget/retarget.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc retarget --plant X.fmu --out DIR [options]

The pipeline on another plant FMU (DieselAirpath's inputs and outputs, names and units of docs/dieselairpath.md),
everything written into DIR and nothing elsewhere (docs/retarget.md):
  calibrate through FMI   DIR/calibration/  (grids and ranges from the plant's declared input ranges)
  dyno + train            DIR/dyno/, DIR/nn/ (unless --keep-nn; the NN FMU's ten inputs are kept)
  identify                DIR/lpv/lpv_tables.txt (the plant with the loop's NN)
  tunings                 DIR/tunings/*.ssv (the shipped five on DIR's tables; soot_max engine-relative)
  step/ramp case          DIR/cycles/step_ramp.csv (the same relative operating point)
  ready system            DIR/closed_loop.ssd (the project's closed loop with the plant swapped)
  record                  DIR/retarget.md (steps, times, rules, the command that runs the study)
Then: dieselmpc paper --system DIR/closed_loop.ssd --tuning-dir DIR/tunings --calibration DIR/calibration
      --step-ramp DIR/cycles/step_ramp.csv --out DIR/study

options:
  --plant FMU             the plant FMU (required; copied into DIR/plant/)
  --out DIR               the output folder (required; not the source tree)
  --keep-nn               keep the shipped NN weights: no dyno, no training
  --plant-param NAME=VALUE  a parameter of the plant FMU in every step (repeatable)
  --fmu-dir DIR           the project's FMUs (EmissionsNN, HierarchicalMPC, EmissionsPhysics) [<build>/fmus]
  --coarse                a shortened run: 11 full-load speeds, a 5 x 4 calibration grid plus the cycles' idle
                          speed and two light-load fuels (36 identification points, 30 s records), a 60-point dyno
                          and a 300 s transient
  --epochs N              NN training epochs [train's default: 600, Adam under the paper's StepLR]
  --lambda-min X, --p-em-max KPA, --n-t-max RPM
                          the engine limits of the calibration (calibrate's options) [DieselAirpath's:
                          1.3, 300 kPa, 105000 rpm; a plant FMU does not declare them]
  --threads N             worker threads of every step [2]
  --quiet                 fewer progress lines
)";
}  // namespace

Command retarget_command(CLI::App& root) {
  auto o = std::make_shared<retarget::RetargetOptions>();
  CLI::App* app = add_command(root, "retarget", kUsage);
  path(*app, "--plant", o->plant_fmu);
  path(*app, "--out", o->out_dir);
  set_true(*app, "--keep-nn", o->keep_nn);
  value(*app, "--plant-param", [o](const std::string& s) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == s.size()) throw UsageError("--plant-param: NAME=VALUE, got '" + s + "'");
    o->plant_parameters.emplace_back(s.substr(0, eq), s.substr(eq + 1));
  });
  path(*app, "--fmu-dir", o->fmu_dir);
  set_true(*app, "--coarse", o->coarse);
  value(*app, "--epochs", [o](const std::string& s) {
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || *end || !(v >= 1) || v != std::floor(v) || v > 1e7) throw UsageError("--epochs " + s + ": a whole number >= 1");
    o->epochs = static_cast<std::size_t>(v);
  });
  for (auto [name, field] : {std::pair{"--lambda-min", &o->lambda_min}, std::pair{"--p-em-max", &o->p_em_max_kPa},
                             std::pair{"--n-t-max", &o->n_t_max_rpm}})
    value(*app, name, [field, name = std::string(name)](const std::string& s) { *field = calibrate::parse_number(name, s); });
  value(*app, "--threads", [o](const std::string& s) {
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || *end || !(v >= 1) || v != std::floor(v) || v > 256) throw UsageError("--threads " + s + ": an integer 1..256");
    o->threads = static_cast<unsigned>(v);
  });
  set_true(*app, "--quiet", o->quiet);
  Command c{app, kUsage, nullptr, [o] { return retarget::run(*o); }};
  c.command_line = &o->command_line;
  return c;
}

}  // namespace dieselmpc::cli
