#include "dieselmpc/identify/validation.hpp"

#include "dieselmpc/hierarchicalmpc/empc.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/cycles/cycle_table.hpp"
#include "dieselmpc/cycles/denormalize.hpp"
#include "dieselmpc/cycles/from_calibration.hpp"
#include "dieselmpc/cycles/scenario.hpp"
#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::identify {

namespace fs = std::filesystem;

ValidationResult score_lpv_readings(const hierarchicalmpc::LpvTable& table, const CoSimulationRecord& rec, double warmup_s) {
  const double h = table.sample_time_airpath_s;
  const long r = std::lround(table.sample_time_emissions_s / h);
  if (r < 1 || std::abs(r * h - table.sample_time_emissions_s) > 1e-9)
    throw std::invalid_argument("validation: the table's EMPC sample time is not a multiple of its airpath one");
  const std::size_t n = rec.N_e_rpm.size();
  for (const auto* v : {&rec.w_inj_mg, &rec.u_egr_pct, &rec.u_vgt_pct, &rec.p_im_kPa, &rec.chi_egr_pct, &rec.nox_ppm,
                        &rec.soot_pct, &rec.lambda_O, &rec.p_im_trg_kPa, &rec.chi_egr_trg_pct})
    if (v->size() != n) throw std::invalid_argument("validation: the co-simulation record's signals differ in length");
  const long k0 = std::lround(warmup_s / h);
  if (n < 2 || k0 < 0 || k0 >= static_cast<long>(n))
    throw std::invalid_argument("validation: the co-simulation record is empty or no longer than the warm-up");
  const long n_steps = static_cast<long>(n) - 1;
  const auto& speed = rec.N_e_rpm;
  const auto& fuel = rec.w_inj_mg;
  const auto& P = rec.p_im_kPa;
  const auto& C = rec.chi_egr_pct;
  const auto& NX = rec.nox_ppm;
  const auto& S = rec.soot_pct;
  ValidationResult res;
  auto& tr = res.trace;
  // Airpath model, free run at its sample time.
  Eigen::Vector2d z(P[0], C[0]);
  double sp = 0, sc2 = 0;
  long na = 0;
  std::vector<Eigen::Vector2d> Z_lpv;  // the airpath model's free run at every airpath sample (the chained reading)
  Z_lpv.reserve(n);
  for (long k = 0; k <= n_steps; ++k) {
    Z_lpv.push_back(z);
    if (k >= k0) {
      tr.t_air_s.push_back(k * h - warmup_s);
      tr.p_im_air.push_back(P[k]);
      tr.chi_air.push_back(C[k]);
      tr.p_im_lpv.push_back(z(0));
      tr.chi_lpv.push_back(z(1));
      sp += std::abs(z(0) - P[k]);
      sc2 += std::abs(z(1) - C[k]);
      ++na;
    }
    if (k == n_steps) break;
    const auto a = table.airpath_at(speed[k], fuel[k]);
    const Eigen::Vector2d v(rec.u_egr_pct[k], rec.u_vgt_pct[k]);
    z = a.z_ss + a.A * (z - a.z_ss) + a.B * (v - a.v_ss) + a.B_f * (fuel[k] - a.w_inj_ss_mg);
  }
  res.mae_p_im = sp / na;
  res.mae_chi = sc2 / na;
  // Emissions model, free run at the EMPC sample time, in four readings. Each reading feeds one airpath u to its model:
  // the state equation and the format-3 output terms (the soot row's g(λ̂), the NOx row's EGR term) alike, so only the
  // "actual" reading sees the measured airpath. The states start where each reading's output is the co-simulation's.
  // The airpath u of each reading at sample k (the lagged targets after taking in the targets at k).
  const int lag_steps = hierarchicalmpc::airpath_steps_per_sample(table);
  Eigen::Vector2d u_lag(P[0], C[0]);  // the lagged targets start at the co-simulation's airpath state
  auto inputs_at = [&](long k) {
    const double w = fuel[k];
    const Eigen::Vector2d trg(rec.p_im_trg_kPa[k], rec.chi_egr_trg_pct[k]);
    const Eigen::Vector2d a = hierarchicalmpc::predicted_airpath_lag(table.airpath_at(speed[k], w), lag_steps);
    u_lag = a.cwiseProduct(u_lag) + (Eigen::Vector2d::Ones() - a).cwiseProduct(trg);
    const Eigen::Vector2d& za = Z_lpv[static_cast<std::size_t>(k)];
    // An EGR rate is a share of the charge: the linear model's excursions below 0 on fast valve moves are fed as 0.
    return std::array<Eigen::Vector3d, 4>{Eigen::Vector3d(trg(0), trg(1), w), Eigen::Vector3d(P[k], C[k], w),
                                          Eigen::Vector3d(u_lag(0), u_lag(1), w),
                                          Eigen::Vector3d(za(0), std::clamp(za(1), 0.0, 100.0), w)};
  };
  enum { kTargets, kActual, kLagged, kAirpathModel };
  std::array<Eigen::Vector3d, 4> u = inputs_at(0);
  std::array<Eigen::Vector2d, 4> x;
  {
    const auto m0 = table.emissions_at(speed[0], fuel[0]);
    const Eigen::Vector2d y0(NX[0], S[0]);
    for (int i = 0; i < 4; ++i) x[i] = y0 - (hierarchicalmpc::emissions_output(m0, y0, u[i]) - y0);
  }
  double e[8] = {0, 0, 0, 0, 0, 0, 0, 0}, mn = 0, ms = 0;
  long ne = 0;
  for (long k = 0; k <= n_steps; k += r) {
    if (k > 0) u = inputs_at(k);
    const double N = speed[k], w = fuel[k];
    const auto m = table.emissions_at(N, w);
    if (k >= k0) {
      std::array<Eigen::Vector2d, 4> y;
      for (int i = 0; i < 4; ++i) y[i] = hierarchicalmpc::emissions_output(m, x[i], u[i]);
      tr.t_s.push_back(k * h - warmup_s);
      tr.N_e.push_back(N);
      tr.w_inj.push_back(w);
      tr.u_egr.push_back(rec.u_egr_pct[k]);
      tr.u_vgt.push_back(rec.u_vgt_pct[k]);
      tr.p_im_trg.push_back(rec.p_im_trg_kPa[k]);
      tr.chi_trg.push_back(rec.chi_egr_trg_pct[k]);
      tr.nox.push_back(NX[k]);
      tr.soot.push_back(S[k]);
      tr.p_im.push_back(P[k]);
      tr.chi.push_back(C[k]);
      tr.lambda_O.push_back(rec.lambda_O[k]);
      tr.nox_lpv_trg.push_back(y[kTargets](0));
      tr.soot_lpv_trg.push_back(y[kTargets](1));
      tr.nox_lpv_act.push_back(y[kActual](0));
      tr.soot_lpv_act.push_back(y[kActual](1));
      tr.nox_lpv_lag.push_back(y[kLagged](0));
      tr.soot_lpv_lag.push_back(y[kLagged](1));
      tr.nox_lpv_air.push_back(y[kAirpathModel](0));
      tr.soot_lpv_air.push_back(y[kAirpathModel](1));
      for (int i = 0; i < 4; ++i) {
        e[2 * i] += std::abs(y[i](0) - NX[k]);
        e[2 * i + 1] += std::abs(y[i](1) - S[k]);
      }
      mn += NX[k];
      ms += S[k];
      ++ne;
    }
    if (k + r > n_steps) break;
    // One step in the model's state coordinates (log soot with a format-2 table), physical in and out.
    for (int i = 0; i < 4; ++i) x[i] = hierarchicalmpc::emissions_step(m, x[i], u[i]);
  }
  res.mae_nox_trg = e[2 * kTargets] / ne;
  res.mae_soot_trg = e[2 * kTargets + 1] / ne;
  res.mae_nox_act = e[2 * kActual] / ne;
  res.mae_soot_act = e[2 * kActual + 1] / ne;
  res.mae_nox_lag = e[2 * kLagged] / ne;
  res.mae_soot_lag = e[2 * kLagged + 1] / ne;
  res.mae_nox_air = e[2 * kAirpathModel] / ne;
  res.mae_soot_air = e[2 * kAirpathModel + 1] / ne;
  res.mean_nox = mn / ne;
  res.mean_soot = ms / ne;
  return res;
}

ValidationResult validate_on_whtc(const hierarchicalmpc::LpvTable& table, const ValidationConfig& cfg) {
  const double h = table.sample_time_airpath_s;
  const long r = std::lround(table.sample_time_emissions_s / h);
  if (r < 1 || std::abs(r * h - table.sample_time_emissions_s) > 1e-9)
    throw std::invalid_argument("validation: the table's EMPC sample time is not a multiple of its airpath one");
  const fs::path dir(cfg.calibration_dir);
  auto curve = std::make_shared<const calibrate::FullLoadCurve>(calibrate::FullLoadCurve::load(dir / calibrate::kFullLoadFile));
  auto map = std::make_shared<const calibrate::TorqueFuelMap>(calibrate::TorqueFuelMap::load(dir / calibrate::kTorqueFuelFile));
  auto cal = std::make_shared<const calibrate::BaselineCalibration>(
      calibrate::BaselineCalibration::load(dir / calibrate::kBaselineFile));
  const fs::path cycle_file = cfg.cycle_file.empty() ? cycles::default_cycles_dir() / (cfg.ftp ? "ftp_hd.csv" : "whtc.csv")
                                                    : fs::path(cfg.cycle_file);
  const cycles::ReferenceCycle ref = cycles::denormalize(cfg.ftp ? cycles::load_ftp(cycle_file) : cycles::load_whtc(cycle_file),
                                                         cycles::engine_curves(curve));
  cycles::ScenarioOptions so;
  so.step_s = h;
  so.warmup_s = cfg.warmup_s;
  const cycles::Scenario sc = cycles::cycle_scenario(ref, cycles::engine_curves(curve), cycles::fuel_map(map), so);
  const long n_steps = cfg.duration_s > 0 ? std::lround((cfg.warmup_s + cfg.duration_s) / h) : static_cast<long>(sc.size()) - 2;
  if (static_cast<long>(sc.size()) <= n_steps) throw std::runtime_error("validation: the scenario is shorter than asked");
  // The plant takes at least 1 mg (its input range); motoring records are fed that, to both models alike.
  auto fuel = std::make_shared<std::vector<double>>(sc.w_inj_trg_mg.begin(), sc.w_inj_trg_mg.begin() + n_steps + 1);
  auto speed = std::make_shared<std::vector<double>>(sc.N_e_rpm.begin(), sc.N_e_rpm.begin() + n_steps + 1);
  for (auto& w : *fuel) w = std::max(w, 1.0);
  auto egr = std::make_shared<std::vector<double>>(), vgt = std::make_shared<std::vector<double>>();
  for (long k = 0; k <= n_steps; ++k) {
    egr->push_back(cal->u_egr_pct((*speed)[k], (*fuel)[k]));
    vgt->push_back(cal->u_vgt_pct((*speed)[k], (*fuel)[k]));
  }
  const bool closed = !cfg.controller.fmu.empty();

  ControllerConfig ctrl = cfg.controller;
  if (closed) {
    if (cfg.table_file.empty()) throw std::invalid_argument("validation: closed loop needs the table file for the controller");
    ctrl.params.insert(ctrl.params.begin(), std::string(kController) + ".lpv_file=" + fs::absolute(cfg.table_file).string());
    // The targets the cycle's look-up uses, not those packed in the FMU (another plant's calibration).
    ctrl.params.insert(ctrl.params.begin() + 1,
                       std::string(kController) + ".targets_file=" + fs::absolute(dir / calibrate::kBaselineFile).string());
  }
  const master::System sys = closed ? build_closed_loop_system(cfg.system, ctrl) : build_identification_system(cfg.system);
  master::ExecutionOptions o;
  o.start = 0.0;
  o.step = h;
  o.stop = static_cast<double>(n_steps) * h;
  master::Execution exe(sys, o);
  auto at = [h, n_steps](std::shared_ptr<std::vector<double>> v) {
    return std::function<double(double)>([v, h, n_steps](double t) {
      const long k = std::clamp(std::lround(t / h), 0L, n_steps);
      return (*v)[static_cast<std::size_t>(k)];
    });
  };
  exe.set_input(signals::N_e, at(speed));
  if (closed) {
    exe.set_input(signals::w_inj_trg, at(fuel));
  } else {
    exe.set_input(signals::w_inj, at(fuel));
    exe.set_input(signals::u_egr, at(egr));
    exe.set_input(signals::u_vgt, at(vgt));
  }
  const std::size_t ip = exe.add_signal(plant_signal(cfg.system, signals::p_im));
  const std::size_t ic = exe.add_signal(plant_signal(cfg.system, signals::chi_egr));
  const std::size_t in = exe.add_signal(emissions_signal(cfg.system, signals::NOx));
  const std::size_t is = exe.add_signal(emissions_signal(cfg.system, signals::soot));
  // The commands the plant received: after the step to t_{k+1} its inputs hold what it got over [t_k, t_{k+1}),
  // whatever order the master stepped the controller and the plant in.
  const std::size_t ie = exe.add_signal(plant_signal(cfg.system, signals::u_egr));
  const std::size_t iv = exe.add_signal(plant_signal(cfg.system, signals::u_vgt));
  const std::size_t iw = exe.add_signal(plant_signal(cfg.system, signals::w_inj));
  const std::string lambda_name = applied_signal(sys, cfg.system, signals::lambda_O);
  const std::size_t il = lambda_name.empty() ? 0 : exe.add_signal(lambda_name);
  std::vector<double> P, C, NX, S, L;
  exe.initialize();
  auto rec = [&]() {
    P.push_back(exe.value(ip));
    C.push_back(exe.value(ic));
    NX.push_back(exe.value(in));
    S.push_back(exe.value(is));
    L.push_back(lambda_name.empty() ? std::nan("") : exe.value(il));
  };
  rec();
  long k_step = 0;
  for (bool more = true; more; ++k_step) {
    more = exe.step();
    rec();
    if (closed) {
      (*egr)[k_step] = exe.value(ie);
      (*vgt)[k_step] = exe.value(iv);
      (*fuel)[k_step] = exe.value(iw);
    }
  }
  exe.finish();

  CoSimulationRecord record;
  record.N_e_rpm = *speed;
  record.w_inj_mg = *fuel;
  record.u_egr_pct = *egr;
  record.u_vgt_pct = *vgt;
  record.p_im_kPa = std::move(P);
  record.chi_egr_pct = std::move(C);
  record.nox_ppm = std::move(NX);
  record.soot_pct = std::move(S);
  record.lambda_O = std::move(L);
  for (long k = 0; k <= n_steps; ++k) {
    record.p_im_trg_kPa.push_back(cal->p_im_trg_kPa((*speed)[k], (*fuel)[k]));
    record.chi_egr_trg_pct.push_back(cal->chi_egr_trg_pct((*speed)[k], (*fuel)[k]));
  }
  ValidationResult res = score_lpv_readings(table, record, cfg.warmup_s);
  std::ostringstream d;
  d << (closed ? "closed loop (" + cfg.controller.fmu.filename().string() + ", " +
                     (cfg.controller.ssv.empty() ? std::string("FMU defaults") : cfg.controller.ssv.filename().string()) +
                     ")"
                : std::string("open loop (look-up positions)"))
    << (cfg.ftp ? ", FTP " : ", WHTC ") << cycle_file.string()
    << (cfg.duration_s > 0 ? ", first " + std::to_string(static_cast<long>(cfg.duration_s)) + " s" : std::string(", whole cycle"))
    << " after a " << cfg.warmup_s
    << " s warm-up; calibration " << cfg.calibration_dir << "; " << ref.clamped_count() << " speed records clamped";
  res.description = d.str();
  res.closed_loop = closed;
  return res;
}

plot::Figure validation_figure(const ValidationResult& r) {
  const auto& t = r.trace;
  char title[128], pa[160], pb[160], pc[96], pd[96];
  std::snprintf(title, sizeof title, "WHTC 0-600 s, %s", r.closed_loop ? "closed loop (baseline MPC)" : "open loop");
  std::snprintf(pa, sizeof pa, "(a) NOx, MAE %.0f ppm (targets), %.0f ppm (lagged), %.0f ppm (actual), %.0f ppm (airpath model)",
                r.mae_nox_trg, r.mae_nox_lag, r.mae_nox_act, r.mae_nox_air);
  std::snprintf(pb, sizeof pb, "(b) soot, MAE %.2f %% (targets), %.2f %% (lagged), %.2f %% (actual), %.2f %% (airpath model)",
                r.mae_soot_trg, r.mae_soot_lag, r.mae_soot_act, r.mae_soot_air);
  std::snprintf(pc, sizeof pc, "(c) intake pressure, MAE %.2f kPa", r.mae_p_im);
  std::snprintf(pd, sizeof pd, "(d) EGR rate, MAE %.2f %%", r.mae_chi);
  plot::Figure f;
  f.title = title;
  f.x_label = "time after warm-up [s]";
  f.width_px = 1400;
  f.panel_height_px = 230;
  auto series = [](std::string label, const std::vector<double>& x, const std::vector<double>& y, double w) {
    plot::Series s;
    s.label = std::move(label);
    s.t = x;
    s.y = y;
    s.width_px = w;
    return s;
  };
  auto panel = [](std::string title, std::string y_label, std::vector<plot::Series> series) {
    plot::Panel p;
    p.title = std::move(title);
    p.y_label = std::move(y_label);
    p.series = std::move(series);
    return p;
  };
  f.panels.push_back(panel(pa, "NOx [ppm]",
                           {series("co-simulation", t.t_s, t.nox, 1.5), series("LPV, u = look-up targets", t.t_s, t.nox_lpv_trg, 1.0),
                            series("LPV, u = lagged targets", t.t_s, t.nox_lpv_lag, 1.0),
                            series("LPV, u = co-sim. p_im, chi_egr", t.t_s, t.nox_lpv_act, 1.0),
                            series("LPV, u = airpath LPV model", t.t_s, t.nox_lpv_air, 1.0)}));
  f.panels.push_back(panel(pb, "soot [%]",
                           {series("co-simulation", t.t_s, t.soot, 1.5), series("LPV, u = look-up targets", t.t_s, t.soot_lpv_trg, 1.0),
                            series("LPV, u = lagged targets", t.t_s, t.soot_lpv_lag, 1.0),
                            series("LPV, u = co-sim. p_im, chi_egr", t.t_s, t.soot_lpv_act, 1.0),
                            series("LPV, u = airpath LPV model", t.t_s, t.soot_lpv_air, 1.0)}));
  f.panels.push_back(panel(pc, "p_im [kPa]",
                           {series("co-simulation", t.t_air_s, t.p_im_air, 1.5), series("airpath LPV", t.t_air_s, t.p_im_lpv, 1.0)}));
  f.panels.push_back(panel(pd, "chi_egr [%]",
                           {series("co-simulation", t.t_air_s, t.chi_air, 1.5), series("airpath LPV", t.t_air_s, t.chi_lpv, 1.0)}));
  return f;
}

void write_validation_csv(const std::string& path, const ValidationResult& r) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open for writing");
  const auto& t = r.trace;
  f << "# " << r.description << "\n";
  f << "time,N_e,w_inj,u_egr,u_vgt,p_im_trg,chi_egr_trg,p_im,chi_egr,NOx,soot,NOx_lpv_targets,soot_lpv_targets,"
       "NOx_lpv_actual,soot_lpv_actual,NOx_lpv_lagged,soot_lpv_lagged,NOx_lpv_airpath_model,soot_lpv_airpath_model,lambda_O\n";
  f << "s,rpm,mg/stroke,%,%,kPa,%,kPa,%,ppm,%,ppm,%,ppm,%,ppm,%,ppm,%,1\n";
  f.precision(9);
  for (std::size_t k = 0; k < t.t_s.size(); ++k)
    f << t.t_s[k] << ',' << t.N_e[k] << ',' << t.w_inj[k] << ',' << t.u_egr[k] << ',' << t.u_vgt[k] << ','
      << t.p_im_trg[k] << ',' << t.chi_trg[k] << ',' << t.p_im[k] << ',' << t.chi[k] << ',' << t.nox[k] << ','
      << t.soot[k] << ',' << t.nox_lpv_trg[k] << ',' << t.soot_lpv_trg[k] << ',' << t.nox_lpv_act[k] << ','
      << t.soot_lpv_act[k] << ',' << t.nox_lpv_lag[k] << ',' << t.soot_lpv_lag[k] << ',' << t.nox_lpv_air[k] << ','
      << t.soot_lpv_air[k] << ',' << t.lambda_O[k] << '\n';
}

}  // namespace dieselmpc::identify
