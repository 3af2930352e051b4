#include "calibrate/calibrate_main.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "calibrate/calibration.hpp"
#include "dieselmpc/airpath/smoke_limiter.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/datadir/datadir.hpp"

#ifndef DIESELMPC_VERSION
#define DIESELMPC_VERSION "unknown"
#endif

namespace dieselmpc::calibrate {
namespace {

constexpr const char* kUsage = R"(usage: dieselmpc calibrate [options]

From the DieselAirpath plant at steady state (and the EmissionsPhysics model): the full-load torque curve
within a smoke, an exhaust-pressure and a turbo-speed limit; the baseline EGR/VGT calibration with its
targets p_im_trg, chi_egr_trg (NOx / fuel-efficiency trade-off, NLopt COBYLA); the torque <-> fuel map at the
baseline positions. Method and choices: docs/calibration.md.

output:
  --out DIR               output folder [resources/calibration]
  --quiet                 no per-point lines, only the summary
inputs:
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

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

double parse_double(const std::string& opt, const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v)) throw UsageError(opt + ": '" + s + "' is not a finite number");
  return v;
}

std::vector<double> parse_list(const std::string& opt, const std::string& text) {
  std::vector<double> out;
  std::size_t i = 0;
  while (i <= text.size()) {
    const std::size_t j = std::min(text.find(',', i), text.size());
    const std::string item = text.substr(i, j - i);
    if (item.empty()) throw UsageError(opt + ": empty item in '" + text + "'");
    const auto c1 = item.find(':');
    if (c1 == std::string::npos) {
      out.push_back(parse_double(opt, item));
    } else {
      const auto c2 = item.find(':', c1 + 1);
      if (c2 == std::string::npos) throw UsageError(opt + ": a range is first:step:last, got '" + item + "'");
      const double a = parse_double(opt, item.substr(0, c1)), st = parse_double(opt, item.substr(c1 + 1, c2 - c1 - 1)),
                   b = parse_double(opt, item.substr(c2 + 1));
      if (!(st > 0) || b < a) throw UsageError(opt + ": range '" + item + "' needs step > 0 and last >= first");
      const long count = std::lround(std::floor((b - a) / st + 1e-9));
      if (count > 10000) throw UsageError(opt + ": range '" + item + "' has too many values");
      for (long k = 0; k <= count; ++k) out.push_back(a + st * double(k));
    }
    i = j + 1;
  }
  for (std::size_t k = 1; k < out.size(); ++k)
    if (!(out[k] > out[k - 1])) throw UsageError(opt + ": values must be strictly increasing");
  if (out.size() < 2) throw UsageError(opt + ": at least 2 values needed");
  return out;
}

std::string join(const std::vector<double>& v) {
  std::string s;
  for (double x : v) {
    if (!s.empty()) s += ',';
    s += csv::format_number(x);
  }
  return s;
}


// Files of the source tree are named relative to it in the table headers (the same on every machine).
std::string source_relative(const std::string& path) {
  const std::string root = datadir::resources_dir().string() + "/";
  return path.rfind(root, 0) == 0 ? "resources/" + path.substr(root.size()) : path;
}

}  // namespace

int calibrate_main(int argc, char** argv) {
  std::string out_dir = "resources/calibration";
  std::string param_file = (datadir::resources_dir() / "dieselairpath/engine_parameters.txt").string();
  std::string fuel_file = (datadir::resources_dir() / "dieselairpath/fuel_system_maps.csv").string();
  std::string smoke_file = (datadir::resources_dir() / "dieselairpath/smoke_limiter.csv").string();
  FullLoadSettings fls;
  BaselineSettings bls;
  RunSettings run;
  bool quiet = false;
  std::string command = "dieselmpc";
  for (int i = 0; i < argc; ++i) command += std::string(" ") + argv[i];
  std::vector<double> curve_speeds, map_fuels;
  try {
    curve_speeds = parse_list("--curve-speeds", "500:50:2000");
    bls.speeds_rpm = parse_list("--grid-speeds", "500,700,900,1100,1300,1500,1700,1850,2000");
    bls.fuels_mg = parse_list("--grid-fuels", "1,25,50,75,100,125,150,175,200,225,250");
    map_fuels = parse_list("--map-fuels", "0,1,5,10,15,20,30:10:250");
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      std::string opt = a, val;
      const bool has_eq = a.rfind("--", 0) == 0 && a.find('=') != std::string::npos;
      if (has_eq) opt = a.substr(0, a.find('=')), val = a.substr(a.find('=') + 1);
      auto value = [&]() -> std::string {
        if (has_eq) return val;
        if (i + 1 >= argc) throw UsageError(opt + " needs a value");
        return argv[++i];
      };
      if (opt == "--help" || opt == "-h") {
        std::cout << kUsage;
        return 0;
      } else if (opt == "--quiet") quiet = true;
      else if (opt == "--out") out_dir = value();
      else if (opt == "--parameters") param_file = value();
      else if (opt == "--fuel-maps") fuel_file = value();
      else if (opt == "--smoke-limiter") smoke_file = value();
      else if (opt == "--curve-speeds") curve_speeds = parse_list(opt, value());
      else if (opt == "--grid-speeds") bls.speeds_rpm = parse_list(opt, value());
      else if (opt == "--grid-fuels") bls.fuels_mg = parse_list(opt, value());
      else if (opt == "--map-fuels") map_fuels = parse_list(opt, value());
      else if (opt == "--lambda-min") fls.lambda_min = parse_double(opt, value());
      else if (opt == "--p-em-max") fls.p_em_max_kPa = parse_double(opt, value());
      else if (opt == "--n-t-max") fls.n_t_max_rpm = parse_double(opt, value());
      else if (opt == "--fuel-max") fls.w_inj_max_mg = parse_double(opt, value());
      else if (opt == "--k-nox") bls.k_NOx = parse_double(opt, value());
      else if (opt == "--soot-max") bls.soot_max_mg_m3 = parse_double(opt, value());
      else if (opt == "--smoothness") bls.smoothness = parse_double(opt, value());
      else if (opt == "--egr-max") bls.u_egr_max_pct = parse_double(opt, value());
      else if (opt == "--vgt-range") {
        const auto v = parse_list(opt, value());
        if (v.size() != 2 || v[0] < 20 || v[1] > 100) throw UsageError("--vgt-range: MIN,MAX within 20..100 %");
        bls.u_vgt_min_pct = v[0], bls.u_vgt_max_pct = v[1];
      }
      else if (opt == "--threads") {
        const double t = parse_double(opt, value());
        if (t < 1 || t > 256 || t != std::floor(t)) throw UsageError("--threads: an integer 1..256");
        run.threads = static_cast<unsigned>(t);
      } else throw UsageError("unknown option '" + a + "'");
    }
    if (!(fls.lambda_min > 1.0)) throw UsageError("--lambda-min must be above 1");
    if (!(fls.p_em_max_kPa > 101.325)) throw UsageError("--p-em-max must be above ambient pressure");
    if (!(fls.n_t_max_rpm > 0)) throw UsageError("--n-t-max must be positive");
    if (!(fls.w_inj_max_mg > 10 && fls.w_inj_max_mg <= 250)) throw UsageError("--fuel-max must be in (10, 250] mg");
    if (!(bls.k_NOx >= 0)) throw UsageError("--k-nox must not be negative");
    if (!(bls.soot_max_mg_m3 > 0)) throw UsageError("--soot-max must be positive");
    if (!(bls.smoothness >= 0)) throw UsageError("--smoothness must not be negative");
    if (map_fuels.front() != 0.0) throw UsageError("--map-fuels must start at 0 (the motoring row)");
    if (map_fuels.back() < fls.w_inj_max_mg) throw UsageError("--map-fuels must reach --fuel-max");
    for (const auto* axis : {&curve_speeds, &bls.speeds_rpm})
      if (axis->front() < 500 || axis->back() > 2000) throw UsageError("speeds must lie in the plant's 500..2000 rpm");
    if (bls.fuels_mg.front() < 1 || bls.fuels_mg.back() > 250) throw UsageError("--grid-fuels must lie in 1..250 mg");
  } catch (const UsageError& e) {
    std::cerr << "dieselmpc calibrate: " << e.what() << "\n(see dieselmpc calibrate --help)\n";
    return 2;
  }
  fls.speeds_rpm = curve_speeds;

  const auto t0 = std::chrono::steady_clock::now();
  std::mutex log_mutex;
  run.log = [&](const std::string& line) {
    if (quiet) return;
    std::lock_guard<std::mutex> lk(log_mutex);
    std::cout << line << "\n" << std::flush;
  };
  try {
    const Engine engine = Engine::load(param_file, fuel_file);
    // The ECU's smoke limiter acts where the ECU's lambda estimate (exact at steady state) falls below
    // lambda_min(N_e). The baseline grid's lambda bound is the full-load limit plus a margin, so a full-load
    // limit above the map at every speed keeps every calibrated steady point (and the full-load curve) clear
    // of the limiter: it acts only on transients, and the tables are those of the engine without it.
    const airpath::SmokeLimiterMap smoke_map = airpath::SmokeLimiterMap::load(smoke_file);
    double smoke_lambda_max = 0;
    for (double n : curve_speeds) {
      smoke_lambda_max = std::max(smoke_lambda_max, smoke_map.lambda_min(n));
      if (!(fls.lambda_min > smoke_map.lambda_min(n)))
        throw std::runtime_error("the full-load smoke limit lambda_O >= " + csv::format_number(fls.lambda_min) + " is not above the ECU smoke "
                                 "limiter's lambda_min = " + csv::format_number(smoke_map.lambda_min(n)) + " at " + csv::format_number(n) + " rpm (" +
                                 smoke_file + "): the limiter would cut the steady full load (raise --lambda-min)");
    }
    std::filesystem::create_directories(out_dir);

    TableHeader common;
    common.command = command;
    common.version = DIESELMPC_VERSION;
    common.entries = {{"plant parameters", source_relative(param_file)},
                      {"fuel-system maps", source_relative(fuel_file)},
                      {"ECU smoke limiter", source_relative(smoke_file) + " (lambda_min up to " + csv::format_number(smoke_lambda_max) +
                                                " < the full-load limit: no calibrated steady point is smoke-limited)"},
                      {"lambda_min (full load)", csv::format_number(fls.lambda_min)},
                      {"p_em_max_kPa", csv::format_number(fls.p_em_max_kPa)},
                      {"n_t_max_rpm", csv::format_number(fls.n_t_max_rpm)},
                      {"w_inj_max_mg", csv::format_number(fls.w_inj_max_mg)}};

    // 1. Full load (motoring torque filled in by the torque map step).
    FullLoadResult flr = compute_full_load(engine, fls, run);
    FullLoadCurve fl_tmp(flr.points);

    // 2. Baseline calibration.
    BaselineResult blr = compute_baseline(engine, bls, fl_tmp, fls.lambda_min, fls.p_em_max_kPa, fls.n_t_max_rpm, run);
    TableHeader blh = common;
    blh.title = "baseline EGR/VGT calibration and targets of the DieselAirpath plant (steady state)";
    blh.entries.emplace_back("grid N_e_rpm", join(bls.speeds_rpm));
    blh.entries.emplace_back("grid w_inj_mg", join(bls.fuels_mg));
    blh.entries.emplace_back(
        "objective", "min (k_NOx m_NOx - P_e/(eta_ref q_HV))/m_fuel_full_load(N_e) + smoothness * sum over grid neighbours of "
                     "((du_egr/100)^2 + (du_vgt/100)^2)");
    blh.entries.emplace_back("k_NOx", csv::format_number(bls.k_NOx));
    blh.entries.emplace_back("eta_ref", csv::format_number(bls.eta_ref));
    blh.entries.emplace_back("smoothness", csv::format_number(bls.smoothness));
    blh.entries.emplace_back("lambda_O bound", "lambda_min + " + csv::format_number(bls.lambda_margin_full_load) + " + " +
                                                   csv::format_number(bls.lambda_margin_part_load - bls.lambda_margin_full_load) +
                                                   " * (1 - w_inj/w_inj_full_load)");
    blh.entries.emplace_back("soot bound mg/m3", "max(" + csv::format_number(bls.soot_max_mg_m3) + ", " + csv::format_number(bls.soot_growth) +
                                                     " x least soot with the EGR valve closed)");
    blh.entries.emplace_back("regularisation", csv::format_number(bls.regularisation) + " * ((u_egr/100)^2 + ((u_vgt - " +
                                                   csv::format_number(bls.u_vgt_preferred_pct) + ")/100)^2)");
    blh.entries.emplace_back("actuator ranges", "u_egr 0.." + csv::format_number(bls.u_egr_max_pct) + " %, u_vgt " +
                                                    csv::format_number(bls.u_vgt_min_pct) + ".." + csv::format_number(bls.u_vgt_max_pct) +
                                                    " % (widened to include the full-load position)");
    blh.entries.emplace_back("full_load = 1", "w_inj >= full-load fuel: full-load actuator positions and full-load steady state");
    blh.entries.emplace_back("bsfc = 0", "no positive brake power");
    blh.entries.emplace_back("infeasible points", std::to_string(blr.infeasible));
    const BaselineCalibration baseline(bls.speeds_rpm, bls.fuels_mg, blr.points, blh);

    // 3. Torque map at the baseline positions; its motoring row completes the full-load curve.
    TorqueMapResult tm = compute_torque_map(engine, curve_speeds, map_fuels, fl_tmp, baseline, run);
    for (std::size_t i = 0; i < flr.points.size(); ++i) flr.points[i].M_motoring_Nm = tm.motoring_Nm[i];
    TableHeader flh = common;
    flh.title = "full-load torque curve of the DieselAirpath plant (steady state, max brake torque within the limits)";
    flh.entries.emplace_back("M_motoring", "closed-throttle torque -(W_p + W_fric)/(4 pi) at the baseline positions of the lowest fuel");
    const FullLoadCurve curve(flr.points, flh);
    std::vector<double> fuel_max;
    for (const auto& p : flr.points) fuel_max.push_back(p.w_inj_mg);
    TableHeader tmh = common;
    tmh.title = "steady-state torque <-> fuel map of the DieselAirpath plant at the baseline actuator positions";
    tmh.entries.emplace_back("grid N_e_rpm", join(curve_speeds));
    tmh.entries.emplace_back("grid w_inj_mg", join(map_fuels));
    tmh.entries.emplace_back("w_inj = 0 row", "motoring torque (as in full_load_curve.csv)");
    tmh.entries.emplace_back("w_inj_full_load", "full-load fuel at that speed: upper clamp of fuel_for_torque");
    const TorqueFuelMap map(tm.torque, fuel_max, tmh);

    const std::filesystem::path dir(out_dir);
    curve.save(dir / kFullLoadFile);
    map.save(dir / kTorqueFuelFile);
    baseline.save(dir / kBaselineFile);

    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (const auto& w : flr.warnings) std::cerr << "warning: " << w << "\n";
    for (const auto& w : blr.warnings) std::cerr << "warning: " << w << "\n";
    double chi_part = 0, chi_full = 0;
    int n_part = 0, n_full = 0;
    for (const auto& q : blr.points) (q.full_load ? (chi_full += q.chi_egr_trg_pct, ++n_full) : (chi_part += q.chi_egr_trg_pct, ++n_part));
    std::printf("full-load curve: %zu speeds, M_peak %.1f N.m at %.0f rpm, P_max %.1f kW at %.0f rpm\n",
                curve.points().size(), curve.M_peak_Nm(), curve.N_e_Mmax_rpm(), curve.P_max_kW(), curve.N_e_Pmax_rpm());
    std::printf("  speeds at 55 / 70 / 95 %% of P_max: lowest %.0f, highest %.0f / %.0f rpm (WHTC n_lo, n_hi, n_95h)\n",
                curve.lowest_speed_at_power_rpm(0.55), curve.highest_speed_at_power_rpm(0.70),
                curve.highest_speed_at_power_rpm(0.95));
    std::printf("baseline: %zu x %zu points, %d at full load, %d infeasible; mean chi_egr %.2f %% part load, %.2f %% full load\n",
                bls.speeds_rpm.size(), bls.fuels_mg.size(), n_full, blr.infeasible, n_part ? chi_part / n_part : 0.0,
                n_full ? chi_full / n_full : 0.0);
    std::printf("wrote %s, %s, %s in %s (%.1f s wall, %u threads)\n", kFullLoadFile, kTorqueFuelFile, kBaselineFile,
                out_dir.c_str(), wall, run.threads);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "dieselmpc calibrate: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace dieselmpc::calibrate
