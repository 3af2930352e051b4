// `dieselmpc calibrate` on the command table: master/calibrate/include/dieselmpc/calibrate/command.hpp.
#include <cmath>

#include "dieselmpc/calibrate/command.hpp"
#include "command_line.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc calibrate [options]

From the DieselAirpath plant at steady state, or any plant FMU (--plant), and the EmissionsPhysics model: the full-load torque curve
within a smoke, an exhaust-pressure and a turbo-speed limit; the baseline EGR/VGT calibration with its
targets p_im_trg, chi_egr_trg (NOx / fuel-efficiency trade-off, NLopt COBYLA); the torque <-> fuel map at the
baseline positions. Method and choices: docs/calibration.md.

output:
  --out DIR               output folder [resources/calibration]
  --quiet                 no per-point lines, only the summary
plant FMU (instead of the DieselAirpath library):
  --plant FMU             a plant FMU with DieselAirpath's inputs and outputs (names and units of
                          docs/dieselairpath.md), run through FMI; the grids, the fuel limit and the actuator
                          ranges not given follow its declared input ranges (stated in the tables' headers)
  --plant-param NAME=VALUE  a parameter of the plant FMU, set before each initialisation (repeatable)
inputs (DieselAirpath library):
  --parameters FILE       plant parameter file [<source>/resources/dieselairpath/engine_parameters.txt]
  --fuel-maps FILE        fuel-system maps [<source>/resources/dieselairpath/fuel_system_maps.csv]
  --smoke-limiter FILE    the ECU's smoke-limiter map lambda_min(N_e); the full-load smoke limit must lie above
                          it at every speed, so no calibrated steady point is smoke-limited
                          [<source>/resources/dieselairpath/smoke_limiter.csv]
grids (a comma list "a,b,c" or a range "first:step:last"):
  --curve-speeds LIST     full-load curve and torque map speeds [rpm] [500:50:2000]
  --grid-speeds LIST      baseline calibration speeds [rpm] [500,700,900,1100,1300,1500,1700,1850,2000]
  --grid-fuels LIST       baseline calibration fuels [mg] [1,25,50,75,100,125,150,175,200,225,250]
  --map-fuels LIST        torque map fuels [mg], must start at 0 [0,1,5,10,15,20,30:10:250]
limits:
  --lambda-min X          smoke limit on lambda_O at full load [1.3]
  --p-em-max KPA          exhaust manifold pressure limit [300]
  --n-t-max RPM           turbo speed limit [105000]
  --fuel-max MG           fuel limit [250]
objective (baseline):
  --k-nox X               fuel-equivalent of 1 g NOx [g] [5]
  --soot-max X            soot bound [mg/m3] [15]
  --smoothness X          weight of the neighbour-difference penalty [0.3]
  --egr-max PCT           EGR valve range of the baseline 0..PCT [70]
  --vgt-range MIN,MAX     VGT range of the baseline (widened to the full-load position) [30,95]
run:
  --threads N             worker threads [2]
  --help                  this text
)";
}  // namespace

Command calibrate_command(CLI::App& root) {
  using calibrate::parse_grid;
  using calibrate::parse_number;
  auto o = std::make_shared<calibrate::CalibrateOptions>();
  calibrate::FullLoadSettings& fl = o->full_load;
  calibrate::BaselineSettings& bl = o->baseline;
  CLI::App* app = add_command(root, "calibrate", kUsage);
  auto number = [app](const std::string& name, double& field) {
    value(*app, name, [&field, name](const std::string& s) { field = parse_number(name, s); });
  };
  set_true(*app, "--quiet", o->quiet);
  text(*app, "--out", o->out_dir);
  text(*app, "--parameters", o->parameters_file);
  text(*app, "--fuel-maps", o->fuel_maps_file);
  text(*app, "--smoke-limiter", o->smoke_limiter_file);
  text(*app, "--plant", o->plant_fmu);
  value(*app, "--plant-param", [o](const std::string& s) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == s.size()) throw UsageError("--plant-param: NAME=VALUE, got '" + s + "'");
    o->plant_parameters.emplace_back(s.substr(0, eq), s.substr(eq + 1));
  });
  auto& given = o->given;
  auto given_grid = [app](const std::string& name, std::vector<double>& field, bool& flag) {
    value(*app, name, [&field, &flag, name](const std::string& s) { field = parse_grid(name, s), flag = true; });
  };
  given_grid("--curve-speeds", o->curve_speeds_rpm, given.curve_speeds);
  given_grid("--grid-speeds", bl.speeds_rpm, given.grid_speeds);
  given_grid("--grid-fuels", bl.fuels_mg, given.grid_fuels);
  given_grid("--map-fuels", o->map_fuels_mg, given.map_fuels);
  number("--lambda-min", fl.lambda_min);
  number("--p-em-max", fl.p_em_max_kPa);
  number("--n-t-max", fl.n_t_max_rpm);
  value(*app, "--fuel-max", [&fl, &given](const std::string& s) { fl.w_inj_max_mg = parse_number("--fuel-max", s), given.fuel_max = true; });
  number("--k-nox", bl.k_NOx);
  number("--soot-max", bl.soot_max_mg_m3);
  number("--smoothness", bl.smoothness);
  value(*app, "--egr-max", [&bl, &given](const std::string& s) { bl.u_egr_max_pct = parse_number("--egr-max", s), given.egr_max = true; });
  value(*app, "--vgt-range", [&bl, &given](const std::string& s) {
    const auto v = parse_grid("--vgt-range", s);
    if (v.size() != 2 || v[0] < 20 || v[1] > 100) throw UsageError("--vgt-range: MIN,MAX within 20..100 %");
    bl.u_vgt_min_pct = v[0], bl.u_vgt_max_pct = v[1], given.vgt_range = true;
  });
  value(*app, "--threads", [o](const std::string& s) {
    const double t = parse_number("--threads", s);
    if (t < 1 || t > 256 || t != std::floor(t)) throw UsageError("--threads: an integer 1..256");
    o->threads = static_cast<unsigned>(t);
  });
  Command c{app, kUsage, nullptr, [o] { return calibrate::run(*o); }};
  c.command_line = &o->command_line;
  return c;
}

}  // namespace dieselmpc::cli
