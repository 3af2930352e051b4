#include "dieselmpc/calibrate/command.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "dieselmpc/calibrate/calibration.hpp"
#include "dieselmpc/calibrate/fmi_plant.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/dieselairpath/smoke_limiter.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/datadir/datadir.hpp"

#ifndef DIESELMPC_VERSION
#define DIESELMPC_VERSION "unknown"
#endif

namespace dieselmpc::calibrate {

double parse_number(const std::string& opt, const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v)) throw UsageError(opt + ": '" + s + "' is not a finite number");
  return v;
}

std::vector<double> parse_grid(const std::string& opt, const std::string& text) {
  std::vector<double> out;
  std::size_t i = 0;
  while (i <= text.size()) {
    const std::size_t j = std::min(text.find(',', i), text.size());
    const std::string item = text.substr(i, j - i);
    if (item.empty()) throw UsageError(opt + ": empty item in '" + text + "'");
    const auto c1 = item.find(':');
    if (c1 == std::string::npos) {
      out.push_back(parse_number(opt, item));
    } else {
      const auto c2 = item.find(':', c1 + 1);
      if (c2 == std::string::npos) throw UsageError(opt + ": a range is first:step:last, got '" + item + "'");
      const double a = parse_number(opt, item.substr(0, c1)), st = parse_number(opt, item.substr(c1 + 1, c2 - c1 - 1)),
                   b = parse_number(opt, item.substr(c2 + 1));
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

namespace {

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

CalibrateOptions::CalibrateOptions()
    : parameters_file((datadir::resources_dir() / "dieselairpath/engine_parameters.txt").string()),
      fuel_maps_file((datadir::resources_dir() / "dieselairpath/fuel_system_maps.csv").string()),
      smoke_limiter_file((datadir::resources_dir() / "dieselairpath/smoke_limiter.csv").string()),
      curve_speeds_rpm(parse_grid("--curve-speeds", "500:50:2000")),
      map_fuels_mg(parse_grid("--map-fuels", "0,1,5,10,15,20,30:10:250")) {
  baseline.speeds_rpm = parse_grid("--grid-speeds", "500,700,900,1100,1300,1500,1700,1850,2000");
  baseline.fuels_mg = parse_grid("--grid-fuels", "1,25,50,75,100,125,150,175,200,225,250");
}

namespace {

// `count` values first..last, rounded to `quantum`.
std::vector<double> rescaled(const std::vector<double>& shipped, double shipped_lo, double shipped_hi, double lo, double hi,
                             double quantum) {
  std::vector<double> out;
  for (double x : shipped) {
    const double v = lo + (x - shipped_lo) / (shipped_hi - shipped_lo) * (hi - lo);
    out.push_back(std::round(v / quantum) * quantum);
  }
  return out;
}

}  // namespace

void adapt_to_plant(CalibrateOptions& o, const FmiPlant& plant) {
  const CalibrateOptions shipped;
  const double n_lo = plant.speed_range().min, n_hi = plant.speed_range().max;
  const double w_lo = plant.fuel_range().min, w_hi = plant.fuel_range().max;
  if (!o.given.curve_speeds) {
    // 50 rpm apart where the range allows it (DieselAirpath: 500:50:2000), else 31 speeds.
    const double count = (n_hi - n_lo) / 50.0;
    o.curve_speeds_rpm.clear();
    if (std::abs(count - std::round(count)) < 1e-9 && count >= 10) {
      for (long k = 0; k <= std::lround(count); ++k) o.curve_speeds_rpm.push_back(n_lo + 50.0 * double(k));
    } else {
      for (int k = 0; k <= 30; ++k) o.curve_speeds_rpm.push_back(std::round(n_lo + (n_hi - n_lo) * k / 30.0));
      o.curve_speeds_rpm.front() = n_lo, o.curve_speeds_rpm.back() = n_hi;
    }
  }
  if (!o.given.grid_speeds) {
    o.baseline.speeds_rpm = rescaled(shipped.baseline.speeds_rpm, 500, 2000, n_lo, n_hi, 1.0);
    o.baseline.speeds_rpm.front() = n_lo, o.baseline.speeds_rpm.back() = n_hi;
  }
  if (!o.given.fuel_max) o.full_load.w_inj_max_mg = w_hi;
  const double w_max = o.full_load.w_inj_max_mg;
  if (!o.given.grid_fuels) {
    // The smallest fuel, then tenths of the fuel limit (DieselAirpath: 1, 25, 50, ..., 250).
    o.baseline.fuels_mg = {w_lo};
    for (int k = 1; k <= 10; ++k)
      if (w_max * k / 10.0 > w_lo) o.baseline.fuels_mg.push_back(w_max * k / 10.0);
  }
  if (!o.given.map_fuels) {
    o.map_fuels_mg = {0.0, w_lo};
    for (double x : shipped.map_fuels_mg)
      if (x > 1.0 && x * w_max / 250.0 > w_lo) o.map_fuels_mg.push_back(std::round(x * w_max / 250.0 * 1e6) * 1e-6);
  }
  // Actuator search ranges: the shipped positions clipped to the plant's travel.
  const InputRange &egr = plant.egr_range(), &vgt = plant.vgt_range();
  o.full_load.u_egr_max_pct = std::clamp(o.full_load.u_egr_max_pct, egr.min, egr.max);
  o.full_load.u_vgt_min_pct = std::clamp(o.full_load.u_vgt_min_pct, vgt.min, vgt.max);
  o.full_load.u_vgt_max_pct = std::clamp(o.full_load.u_vgt_max_pct, vgt.min, vgt.max);
  o.baseline.u_egr_max_pct = std::clamp(o.baseline.u_egr_max_pct, egr.min, egr.max);
  o.baseline.u_vgt_min_pct = std::clamp(o.baseline.u_vgt_min_pct, vgt.min, vgt.max);
  o.baseline.u_vgt_max_pct = std::clamp(o.baseline.u_vgt_max_pct, vgt.min, vgt.max);
}

int run(const CalibrateOptions& options) {
  // The plant: the DieselAirpath library, or a plant FMU whose ranges the grids follow.
  CalibrateOptions o = options;
  std::unique_ptr<FmiPlant> fmi_plant;
  if (!o.plant_fmu.empty()) {
    try {
      FmiPlantOptions po = o.plant_options;
      po.parameters = o.plant_parameters;
      fmi_plant = std::make_unique<FmiPlant>(master::Fmu::load(o.plant_fmu), po);
    } catch (const std::exception& e) {
      std::cerr << "dieselmpc calibrate: " << e.what() << "\n";
      return 1;
    }
    adapt_to_plant(o, *fmi_plant);
  }
  const std::string &out_dir = o.out_dir, &param_file = o.parameters_file, &fuel_file = o.fuel_maps_file,
                    &smoke_file = o.smoke_limiter_file, &command = o.command_line;
  FullLoadSettings fls = o.full_load;
  BaselineSettings bls = o.baseline;
  RunSettings run;
  run.threads = o.threads;
  const bool quiet = o.quiet;
  const std::vector<double> &curve_speeds = o.curve_speeds_rpm, &map_fuels = o.map_fuels_mg;
  // The plant's ranges: DieselAirpath's 500..2000 rpm and 1..250 mg, or the FMU's.
  const double n_min = fmi_plant ? fmi_plant->speed_range().min : 500, n_max = fmi_plant ? fmi_plant->speed_range().max : 2000;
  const double w_min = fmi_plant ? fmi_plant->fuel_range().min : 1, w_max = fmi_plant ? fmi_plant->fuel_range().max : 250;
  if (!(fls.lambda_min > 1.0)) throw UsageError("--lambda-min must be above 1");
  if (!(fls.p_em_max_kPa > 101.325)) throw UsageError("--p-em-max must be above ambient pressure");
  if (!(fls.n_t_max_rpm > 0)) throw UsageError("--n-t-max must be positive");
  if (!(fls.w_inj_max_mg > 10 * w_min && fls.w_inj_max_mg <= w_max))
    throw UsageError("--fuel-max must be in (" + csv::format_number(10 * w_min) + ", " + csv::format_number(w_max) + "] mg");
  if (!(bls.k_NOx >= 0)) throw UsageError("--k-nox must not be negative");
  if (!(bls.soot_max_mg_m3 > 0)) throw UsageError("--soot-max must be positive");
  if (!(bls.smoothness >= 0)) throw UsageError("--smoothness must not be negative");
  if (map_fuels.front() != 0.0) throw UsageError("--map-fuels must start at 0 (the motoring row)");
  if (map_fuels.back() < fls.w_inj_max_mg) throw UsageError("--map-fuels must reach --fuel-max");
  for (const std::vector<double>* axis : std::initializer_list<const std::vector<double>*>{&curve_speeds, &bls.speeds_rpm})
    if (axis->front() < n_min || axis->back() > n_max)
      throw UsageError("speeds must lie in the plant's " + csv::format_number(n_min) + ".." + csv::format_number(n_max) + " rpm");
  if (bls.fuels_mg.front() < w_min || bls.fuels_mg.back() > w_max)
    throw UsageError("--grid-fuels must lie in " + csv::format_number(w_min) + ".." + csv::format_number(w_max) + " mg");
  fls.speeds_rpm = curve_speeds;

  const auto t0 = std::chrono::steady_clock::now();
  std::mutex log_mutex;
  run.log = [&](const std::string& line) {
    if (quiet) return;
    std::lock_guard<std::mutex> lk(log_mutex);
    std::cout << line << "\n" << std::flush;
  };
  try {
    TableHeader common;
    common.command = command;
    common.version = DIESELMPC_VERSION;
    std::optional<Engine> library_engine;
    std::string plant_name = "the DieselAirpath plant";
    if (fmi_plant) {
      plant_name = "the plant FMU " + std::filesystem::path(o.plant_fmu).filename().string();
      common.entries = fmi_plant->header_entries();
      common.entries.emplace_back("ECU smoke limiter", "the plant's own, if any (not readable through FMI): probed at every steady "
                                                       "point as the injected fuel (see 'plant fuel cap')");
    } else {
      library_engine = Engine::load(param_file, fuel_file);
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
      common.entries = {{"plant parameters", source_relative(param_file)},
                        {"fuel-system maps", source_relative(fuel_file)},
                        {"ECU smoke limiter", source_relative(smoke_file) + " (lambda_min up to " + csv::format_number(smoke_lambda_max) +
                                                  " < the full-load limit: no calibrated steady point is smoke-limited)"}};
    }
    const SteadyPlant& engine = fmi_plant ? static_cast<const SteadyPlant&>(*fmi_plant) : *library_engine;
    common.entries.emplace_back("lambda_min (full load)", csv::format_number(fls.lambda_min));
    common.entries.emplace_back("p_em_max_kPa", csv::format_number(fls.p_em_max_kPa));
    common.entries.emplace_back("n_t_max_rpm", csv::format_number(fls.n_t_max_rpm));
    common.entries.emplace_back("w_inj_max_mg", csv::format_number(fls.w_inj_max_mg));
    std::filesystem::create_directories(out_dir);
    if (fmi_plant) run.log("plant: " + fmi_plant->label() + "; " + fmi_plant->steady_state_method());

    // 1. Full load (motoring torque filled in by the torque map step).
    FullLoadResult flr = compute_full_load(engine, fls, run);
    FullLoadCurve fl_tmp(flr.points);
    if (engine.may_cut_fuel()) {
      // What the plant's own limiter did, probed: the full load is what it injects; part load must inject the grid's fuel.
      std::string caps;
      for (const auto& c : flr.plant_caps) caps += "; " + c;
      const std::string part = "; every part-load baseline point is held to injected = requested (within " +
                               csv::format_number(kFeasibilityTolerance) + ", a fifth constraint)";
      common.entries.emplace_back(
          "plant fuel cap",
          flr.plant_caps.empty()
              ? "none at the full-load optimum of any speed (injected = requested)" + part
              : "at " + std::to_string(flr.plant_caps.size()) + " of " + std::to_string(flr.points.size()) +
                    " full-load speeds the plant injected less than requested (active_limits 32): the full-load fuel there is "
                    "the injected fuel, and the torque map's full-load clamp with it" + caps + part);
      for (const auto& c : flr.plant_caps) run.log("full load capped by the plant: " + c);
    }

    // 2. Baseline calibration.
    BaselineResult blr = compute_baseline(engine, bls, fl_tmp, fls.lambda_min, fls.p_em_max_kPa, fls.n_t_max_rpm, run);
    TableHeader blh = common;
    blh.title = "baseline EGR/VGT calibration and targets of " + plant_name + " (steady state)";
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
    flh.title = "full-load torque curve of " + plant_name + " (steady state, max brake torque within the limits)";
    flh.entries.emplace_back("M_motoring", fmi_plant ? "brake torque extrapolated linearly to 0 mg from the two smallest fuels at the baseline positions of the lowest fuel"
                                                     : "closed-throttle torque -(W_p + W_fric)/(4 pi) at the baseline positions of the lowest fuel");
    const FullLoadCurve curve(flr.points, flh);
    const std::vector<double>& fuel_max = tm.fuel_clamp_mg;  // the full-load fuel, or lower where the plant's cut ends the rise
    TableHeader tmh = common;
    tmh.title = "steady-state torque <-> fuel map of " + plant_name + " at the baseline actuator positions";
    tmh.entries.emplace_back("grid N_e_rpm", join(curve_speeds));
    tmh.entries.emplace_back("grid w_inj_mg", join(map_fuels));
    tmh.entries.emplace_back("w_inj = 0 row", "motoring torque (as in full_load_curve.csv)");
    tmh.entries.emplace_back("w_inj_full_load", "full-load fuel at that speed: upper clamp of fuel_for_torque");
    if (engine.may_cut_fuel()) {
      std::string cuts;
      for (std::size_t k = 0; k < tm.plant_cuts.size() && k < 8; ++k) cuts += "; " + tm.plant_cuts[k];
      if (tm.plant_cuts.size() > 8) cuts += "; ...";
      tmh.entries.emplace_back("plant fuel cap below full load",
                               tm.plant_cuts.empty()
                                   ? "none: at every map point below the full-load fuel the plant injected the request"
                                   : std::to_string(tm.plant_cuts.size()) + " map points below the full-load fuel were cut by the "
                                     "plant at the (interpolated) baseline positions; M_e there is the plant's torque at the "
                                     "request" + cuts);
      std::string lowered;
      for (const auto& c : tm.clamp_lowered) lowered += "; " + c;
      if (!tm.clamp_lowered.empty())
        tmh.entries.emplace_back("w_inj_full_load lowered", "at " + std::to_string(tm.clamp_lowered.size()) + " speeds the torque stops "
                                 "rising along the baseline positions below the full-load fuel (the plant's cut), so the clamp is the "
                                 "last map fuel before" + lowered);
      for (const auto& c : tm.clamp_lowered) run.log("torque map clamp lowered by the plant's cut: " + c);
    }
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
    if (fmi_plant) {
      const auto e = fmi_plant->effort();
      std::printf("plant FMU: %ld steady points (%ld continued from a neighbour where its own start failed), %.0f s "
                  "simulated while settling\n", e.points, e.continued, e.simulated_s);
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "dieselmpc calibrate: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace dieselmpc::calibrate
