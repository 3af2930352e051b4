// The `identify` subcommand (table in master/cli/subcommands.cpp).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "cli/subcommands.hpp"
#include "identify/identify_main.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#ifdef DMPC_IDENTIFY_HAVE_VALIDATION
#include "identify/validation.hpp"
#endif

namespace fs = std::filesystem;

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

std::vector<double> parse_list(const std::string& opt, const std::string& s) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(x)) throw UsageError(opt + " '" + s + "': not a number list");
    if (!v.empty() && x <= v.back()) throw UsageError(opt + " '" + s + "': values must increase");
    v.push_back(x);
  }
  if (v.empty()) throw UsageError(opt + ": empty list");
  return v;
}
}  // namespace

int identify_main(int argc, char** argv) {
  using namespace dieselmpc::identify;
  Args a(argc, argv, "identify");
  GridConfig cfg;
  cfg.system.plant_fmu = default_plant_fmu();
  cfg.system.emissions_fmu = default_emissions_fmu();
  std::string cal_dir = default_calibration_dir(), out = default_table_path(), s;
  std::vector<double> speeds, fuels;
  bool provisional = false, quiet = false, do_validate = false, validate_only = false;
  std::string plot, trace, controller = default_controller_fmu(), tuning = default_controller_tuning();
  bool open_loop = false;
  double warmup = 20;
  unsigned long long n = 0;
  std::string cmd = "dieselmpc identify";
  for (int k = 1; k < argc; ++k) cmd += std::string(" ") + argv[k];
  cfg.command = cmd;
  auto& ex = cfg.excitation;
  try {
    while (!a.done()) {
      if (a.flag("--help") || a.flag("-h")) {
        std::fputs(kUsage, stdout);
        return 0;
      } else if (a.option("--plant", s)) cfg.system.plant_fmu = s;
      else if (a.option("--emissions", s)) cfg.system.emissions_fmu = s;
      else if (a.option("--map", s)) add_name_mapping(cfg.system, s);
      else if (a.option("--connect", s)) add_connection(cfg.system, s);
      else if (a.option("--param", s)) cfg.system.params.push_back(s);
      else if (a.option("--calibration", s)) cal_dir = s;
      else if (a.flag("--provisional")) provisional = true;
      else if (a.option("--grid-speeds", s)) speeds = parse_list("--grid-speeds", s);
      else if (a.option("--grid-fuels", s)) fuels = parse_list("--grid-fuels", s);
      else if (a.option("--points", s)) {
        std::stringstream ss(s);
        std::string item;
        while (std::getline(ss, item, ',')) {
          int i = -1, j = -1;
          char c = 0;
          std::stringstream is(item);
          if (!(is >> i >> c >> j) || c != ':' || i < 0 || j < 0 || !is.eof())
            throw UsageError("--points '" + s + "': expected i:j,i:j");
          cfg.only.emplace_back(i, j);
        }
      } else if (a.option("--ts-emissions", ex.ts_emissions_s)) {
      } else if (a.option("--ts-airpath", ex.ts_airpath_s)) {
      } else if (a.option("--settle", ex.settle_s)) {
      } else if (a.option("--record", ex.record_s)) {
      } else if (a.option("--hold", ex.hold_s)) {
      } else if (a.option("--clock", ex.clock_s)) {
      } else if (a.option("--amp-egr", ex.amp_egr_pct)) {
      } else if (a.option("--amp-vgt", ex.amp_vgt_pct)) {
      } else if (a.option("--amp-fuel", ex.amp_fuel_frac)) {
      } else if (a.option("--amp-fuel-min", ex.amp_fuel_min_mg)) {
      } else if (a.option("--max-condition", cfg.ls.max_condition)) {
      } else if (a.option("--max-radius", cfg.ls.max_spectral_radius)) {
        if (!(cfg.ls.max_spectral_radius > 0)) throw UsageError("--max-radius must be > 0");
      } else if (a.flag("--emissions-radius-free")) {
        cfg.ls.emissions_no_slower_than_airpath = false;
      } else if (a.flag("--no-radius-bound")) {
        cfg.ls.max_spectral_radius = std::numeric_limits<double>::infinity();
      } else if (a.option("--seed", n)) ex.seed = n;
      else if (a.option("--threads", n)) {
        if (n < 1 || n > 256) throw UsageError("--threads must be 1..256");
        cfg.threads = static_cast<int>(n);
      } else if (a.option("--out", out)) {
      } else if (a.flag("--quiet")) quiet = true;
      else if (a.flag("--validate")) do_validate = true;
      else if (a.flag("--validate-only")) validate_only = do_validate = true;
      else if (a.flag("--open-loop")) open_loop = true;
      else if (a.option("--controller", controller)) {
      } else if (a.option("--tuning", tuning)) {
      } else if (a.option("--plot", plot)) {
      } else if (a.option("--trace", trace)) {
      } else if (a.option("--warmup", warmup)) {
      }
      else a.unknown();
    }
    validate(ex);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  int status = 0;
  if (!validate_only) {
    cfg.baseline = load_baseline(cal_dir, speeds, fuels, provisional);
    if (!quiet) cfg.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
    std::fprintf(stderr, "identify: %zu x %zu grid, baseline %s, %d thread(s)\n", cfg.baseline.N_e_rpm.size(),
                 cfg.baseline.w_inj_mg.size(), cfg.baseline.source.c_str(), cfg.threads);
    const GridResult r = identify_grid(cfg);
    fs::create_directories(fs::absolute(out).parent_path());
    write_table_file(out, cfg, r);
    for (const auto& w : r.warnings()) std::fprintf(stderr, "%s\n", w.c_str());
    double emax = 0, amax = 0;
    for (const auto& p : r.points)
      if (p.ok) {
        emax = std::max(emax, p.emissions.spectral_radius);
        amax = std::max(amax, p.airpath.spectral_radius);
      }
    std::printf("%zu points in %.2f s wall (%d threads), %d failed; max spectral radius emissions %.4f, airpath %.4f; "
                "table %s\n",
                r.points.size(), r.wall_s, r.threads, r.failed(), emax, amax, out.c_str());
    status = r.failed() ? 1 : 0;
  }
  if (do_validate) {
#ifdef DMPC_IDENTIFY_HAVE_VALIDATION
    const hierarchicalmpc::LpvTable table = hierarchicalmpc::read_lpv_table_file(out);
    ValidationConfig vc;
    vc.system = cfg.system;
    vc.calibration_dir = cal_dir;
    vc.warmup_s = warmup;
    vc.table_file = out;
    if (!open_loop) {
      vc.controller.fmu = controller;
      vc.controller.ssv = tuning;
    }
    const ValidationResult v = validate_on_whtc(table, vc);
    const fs::path folder = fs::absolute(out).parent_path();
    if (plot.empty()) plot = (folder / "whtc_validation.png").string();

    const plot::Figure fig = validation_figure(v);
    if (fs::path(plot).extension() == ".svg") plot::save_svg(fig, plot);
    else plot::save_png(fig, plot);
    if (!trace.empty()) write_validation_csv(trace, v);
    std::printf("validation (%s):\n  LPV emissions, u = look-up targets: mean |error| NOx %.1f ppm, soot %.3f %%\n"
                "  LPV emissions, u = co-simulation p_im, chi_egr: NOx %.1f ppm, soot %.3f %%\n"
                "  (co-simulation means: NOx %.1f ppm, soot %.3f %%)\n"
                "  airpath LPV: p_im %.2f kPa, chi_egr %.2f %%\n  plot %s%s%s\n",
                v.description.c_str(), v.mae_nox_trg, v.mae_soot_trg, v.mae_nox_act, v.mae_soot_act, v.mean_nox,
                v.mean_soot, v.mae_p_im, v.mae_chi, plot.c_str(), trace.empty() ? "" : ", traces ", trace.c_str());
#else
    throw std::runtime_error("this build has no validation (needs dmpc_calibration and dmpc_cycles)");
#endif
  }
  return status;
}

}  // namespace dieselmpc::cli
