#include "dieselmpc/calibrate/engine_point.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"

namespace dieselmpc::calibrate {

Engine Engine::load(const std::string& parameter_file, const std::string& fuel_map_file) {
  Engine e;
  e.plant = airpath::load_parameters(parameter_file);
  e.fuel_maps = airpath::FuelSystemMaps::load(fuel_map_file, e.plant.rho_fuel);
  e.emissions.r_c = e.plant.r_c;
  e.emissions.n_cyl = e.plant.n_cyl;
  e.emissions.q_HV_J_kg = e.plant.q_HV;
  e.emissions.AFs = e.plant.AFs;
  e.emissions.X_Oc = e.plant.X_Oc;
  emissionsphysics::validate(e.emissions);
  return e;
}

std::string describe_point(double n, double w, double egr, double vgt) {
  char b[160];
  std::snprintf(b, sizeof b, "N_e = %.6g rpm, w_inj = %.6g mg, u_egr = %.6g %%, u_vgt = %.6g %%", n, w, egr, vgt);
  return b;
}

PointResult evaluate_point(const SteadyPlant& plant, double n, double w, double egr, double vgt,
                           const std::optional<airpath::State>& warm) {
  return plant.evaluate(n, w, egr, vgt, warm);
}

double Engine::motoring_torque_Nm(double, double, double, const PointResult& r) const { return r.motoring_torque_Nm; }

PointResult Engine::evaluate(double n, double w, double egr, double vgt, const std::optional<airpath::State>& warm) const {
  const Engine& e = *this;
  if (!std::isfinite(n) || !std::isfinite(w) || !std::isfinite(egr) || !std::isfinite(vgt))
    throw CalibrationError("operating point not finite: " + describe_point(n, w, egr, vgt));
  PointResult r{};
  airpath::SteadyStateOptions opt;
  opt.initial_guess = warm;
  try {
    r.ss = airpath::solve_steady_state(e.plant, airpath::Inputs{n, w, egr, vgt}, opt);
  } catch (const airpath::SteadyStateError& ex) {
    if (!warm) throw CalibrationError("no steady state at " + describe_point(n, w, egr, vgt) + ": " + ex.what());
    // A warm start from a distant point can lead the continuation astray; the generic guess is the fallback.
    try {
      r.ss = airpath::solve_steady_state(e.plant, airpath::Inputs{n, w, egr, vgt});
    } catch (const airpath::AirpathError& ex2) {
      throw CalibrationError("no steady state at " + describe_point(n, w, egr, vgt) + ": " + ex2.what());
    }
  } catch (const airpath::AirpathError& ex) {
    throw CalibrationError("no steady state at " + describe_point(n, w, egr, vgt) + ": " + ex.what());
  }
  const airpath::Signals& s = r.ss.signals;
  const auto fuel = e.fuel_maps.evaluate(s.N_e_rpm, s.w_inj_mg);
  PlantOutputs o;
  o.N_e_rpm = s.N_e_rpm;
  o.w_inj_mg = s.w_inj_mg;
  o.M_e_Nm = s.M_e_Nm;
  o.lambda_O = s.lambda_O;
  o.p_im_Pa = s.p_im_Pa;
  o.p_em_kPa = s.p_em_Pa * 1e-3;
  o.n_t_rpm = s.n_t_rpm;
  const double w_total = s.W_egr + s.W_c;
  o.chi_egr_pct = w_total > 0 ? 100.0 * s.W_egr / w_total : 0.0;
  o.T_em_K = s.T_em_K;
  o.W_f_g_s = s.W_f * 1e3;
  o.W_eo_kg_s = s.W_eo;
  o.T_1_K = s.T_1_K;
  o.x_r = s.x_r;
  o.X_Oim = s.X_Oim;
  o.X_Oe = s.X_Oe;
  o.soi_main_deg_btdc = fuel.soi_main_degBTDC;
  o.p_rail_MPa = fuel.p_rail_MPa;
  complete_point(e.emissions, o, describe_point(n, w, egr, vgt), r);
  r.motoring_torque_Nm = -(s.W_p_J + s.W_fric_J) / (4.0 * std::numbers::pi);
  return r;
}

void complete_point(const emissionsphysics::Parameters& emissions, const PlantOutputs& s, const std::string& where,
                    PointResult& r) {
  namespace u = emissionsphysics::units;
  emissionsphysics::Inputs in;
  in.p_im_Pa = s.p_im_Pa;
  in.T_1_K = s.T_1_K;
  in.x_r = s.x_r;
  in.X_Oim = s.X_Oim;
  in.X_Oe = s.X_Oe;
  in.lambda_O = s.lambda_O;
  in.W_eo_kg_s = s.W_eo_kg_s;
  in.n_e_rpm = s.N_e_rpm;
  in.u_delta_mg = s.w_inj_mg;
  in.theta_soi_deg_atdc = u::theta_soi_deg_atdc_from_soi_main_deg_btdc(s.soi_main_deg_btdc);
  in.p_rail_bar = u::p_rail_bar_from_MPa(s.p_rail_MPa);
  try {
    r.em = emissionsphysics::evaluate(emissions, in, where);
  } catch (const std::exception& ex) {
    throw CalibrationError("emissions model failed at " + where + ": " + ex.what());
  }
  const double omega = s.N_e_rpm * 2.0 * std::numbers::pi / 60.0;
  r.M_e_Nm = s.M_e_Nm;
  r.P_e_kW = s.M_e_Nm * omega * 1e-3;
  r.lambda_O = s.lambda_O;
  r.p_im_kPa = s.p_im_Pa * 1e-3;
  r.p_em_kPa = s.p_em_kPa;
  r.n_t_rpm = s.n_t_rpm;
  r.chi_egr_pct = s.chi_egr_pct;
  r.T_em_K = s.T_em_K;
  r.w_inj_applied_mg = s.w_inj_mg;
  r.fuel_g_s = s.W_f_g_s;
  constexpr double kUgasNOx = 0.001586;  // g/s per (ppm * kg/s), UN GTR No. 4, raw diesel exhaust
  r.NOx_g_s = kUgasNOx * r.em.NOx_ppm * in.W_eo_kg_s;
  r.soot_mg_m3 = r.em.soot_mg_m3;
  r.bsfc_g_kWh = r.P_e_kW > 0 ? r.fuel_g_s * 3600.0 / r.P_e_kW : std::numeric_limits<double>::quiet_NaN();
  r.motoring_torque_Nm = std::numeric_limits<double>::quiet_NaN();
  if (!std::isfinite(r.M_e_Nm) || !std::isfinite(r.NOx_g_s) || !std::isfinite(r.soot_mg_m3))
    throw CalibrationError("non-finite result at " + where);
}

}  // namespace dieselmpc::calibrate
