#include "dieselmpc/emissionsphysics/model.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "dieselmpc/emissionsphysics/errors.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"

namespace dieselmpc::emissionsphysics {

namespace {
constexpr std::string_view kComponent = "EmissionsPhysics";
constexpr double kDegToRad = std::numbers::pi / 180.0;
}  // namespace

void validate(const Parameters& p) {
  using detail::require_positive_parameter;
  auto pos = [](std::string_view n, double v, bool zero_ok = false) {
    require_positive_parameter(kComponent, n, v, zero_ok);
  };
  pos("r_c", p.r_c);
  pos("n_cyl", p.n_cyl);
  pos("q_HV_J_kg", p.q_HV_J_kg);
  pos("AFs", p.AFs);
  pos("X_Oc", p.X_Oc);
  pos("gamma_c", p.gamma_c);
  pos("gamma_b", p.gamma_b);
  pos("c_pb_J_kgK", p.c_pb_J_kgK);
  pos("R_l", p.R_l);
  pos("ignition_delay_deg", p.ignition_delay_deg, true);
  pos("burn_to_50_deg", p.burn_to_50_deg, true);
  pos("C_N", p.C_N, true);
  pos("E_N_K", p.E_N_K, true);
  pos("tau_res_end_deg", p.tau_res_end_deg);
  pos("tau_res_min_deg", p.tau_res_min_deg);
  pos("p_rail_ref_bar", p.p_rail_ref_bar);
  pos("E_sf_J_mol", p.E_sf_J_mol, true);
  pos("R_u_J_molK", p.R_u_J_molK);
  pos("oxidation_rate", p.oxidation_rate, true);
  pos("tau_ox_window_deg", p.tau_ox_window_deg);
  pos("tau_ox_late_threshold_deg", p.tau_ox_late_threshold_deg, true);
  pos("tau_ref_s", p.tau_ref_s);
  pos("A_f", p.A_f, true);
  pos("rho_exhaust_kg_m3", p.rho_exhaust_kg_m3);
  pos("sigma_m_m2_g", p.sigma_m_m2_g);
  pos("L_opacimeter_m", p.L_opacimeter_m);
  if (!(p.r_c > 1)) throw InvalidParameterError("EmissionsPhysics: parameter 'r_c' = " +
                                                 detail::format_number(p.r_c) + " must be > 1");
  if (!(p.R_l > 1)) throw InvalidParameterError("EmissionsPhysics: parameter 'R_l' = " +
                                                 detail::format_number(p.R_l) + " must be > 1 (rod longer than crank)");
  if (!std::isfinite(p.nox_p_rail_exponent) || !std::isfinite(p.soot_p_rail_exponent))
    throw InvalidParameterError("EmissionsPhysics: the rail-pressure exponents must be finite");
  // The oxidation window must stay open over the whole SOI range (tau_ox > 0).
  const double theta50_max = InputRanges::theta_soi_deg_max + p.ignition_delay_deg + p.burn_to_50_deg;
  if (p.tau_ox_window_deg - std::max(0.0, theta50_max - p.tau_ox_late_threshold_deg) <= 0)
    throw InvalidParameterError("EmissionsPhysics: parameter 'tau_ox_window_deg' = " +
                                detail::format_number(p.tau_ox_window_deg) +
                                " closes the oxidation window before the latest allowed theta50 = " +
                                detail::format_number(theta50_max) + " deg aTDC");
}

double volume_ratio(double theta_deg_atdc, double r_c, double R_l) {
  const double th = theta_deg_atdc * kDegToRad;
  const double s = std::sin(th);
  return 1.0 + 0.5 * (r_c - 1.0) * (R_l + 1.0 - std::cos(th) - std::sqrt(R_l * R_l - s * s));
}

double stoichiometric_flame_rise_K(const Parameters& p, double X_Ocyl) {
  // q_HV / (c_pb (1 + AFs X_Oc / X_Ocyl)), multiplied through by X_Ocyl so that an O2-free charge
  // gives no flame rise instead of a division by zero.
  return p.q_HV_J_kg * X_Ocyl / (p.c_pb_J_kgK * (X_Ocyl + p.AFs * p.X_Oc));
}

double peak_temperature_K(const Parameters& p, double T_tdc_K, double dT_st_K, double theta50_deg_atdc) {
  const double v = volume_ratio(theta50_deg_atdc, p.r_c, p.R_l);  // V(theta50)/V_c >= 1
  if (theta50_deg_atdc >= 0) {
    // Burn near TDC, then expand to theta50.
    return (T_tdc_K + dT_st_K) * std::pow(1.0 / v, p.gamma_b - 1.0);
  }
  // Burn before TDC at the charge temperature of theta50, then compress the burned gas to TDC.
  return (T_tdc_K * std::pow(1.0 / v, p.gamma_c - 1.0) + dT_st_K) * std::pow(v, p.gamma_b - 1.0);
}

double opacity_pct_from_soot_mg_m3(const Parameters& p, double soot_mg_m3) {
  const double k_1_m = p.sigma_m_m2_g * soot_mg_m3 * 1e-3;  // mg/m^3 -> g/m^3
  return -100.0 * std::expm1(-k_1_m * p.L_opacimeter_m);
}

double soot_mg_m3_from_opacity_pct(const Parameters& p, double opacity_pct) {
  if (!std::isfinite(opacity_pct) || opacity_pct < 0 || opacity_pct >= 100)
    throw InvalidInputError("EmissionsPhysics: opacity " + detail::format_number(opacity_pct) +
                            " % is outside [0, 100) and has no soot concentration");
  const double k_1_m = -std::log1p(-opacity_pct / 100.0) / p.L_opacimeter_m;
  return 1e3 * k_1_m / p.sigma_m_m2_g;
}

Outputs evaluate(const Parameters& p, const Inputs& in, std::string_view where) {
  using detail::require_in_range;
  using R = InputRanges;
  require_in_range(kComponent, "p_im", in.p_im_Pa, R::p_im_Pa_min, R::p_im_Pa_max, "Pa", where);
  require_in_range(kComponent, "T_1", in.T_1_K, R::T_1_K_min, R::T_1_K_max, "K", where);
  require_in_range(kComponent, "x_r", in.x_r, 0.0, 1.0, "", where);
  require_in_range(kComponent, "X_Oim", in.X_Oim, 0.0, 1.0, "", where);
  require_in_range(kComponent, "X_Oe", in.X_Oe, 0.0, 1.0, "", where);
  require_in_range(kComponent, "lambda_O", in.lambda_O, R::lambda_O_min, R::lambda_O_max, "", where);
  require_in_range(kComponent, "W_eo", in.W_eo_kg_s, R::W_eo_kg_s_min, R::W_eo_kg_s_max, "kg/s", where);
  require_in_range(kComponent, "n_e", in.n_e_rpm, R::n_e_rpm_min, R::n_e_rpm_max, "rpm", where);
  require_in_range(kComponent, "u_delta", in.u_delta_mg, R::u_delta_mg_min, R::u_delta_mg_max, "mg/stroke", where);
  require_in_range(kComponent, "theta_soi", in.theta_soi_deg_atdc, R::theta_soi_deg_min, R::theta_soi_deg_max,
                   "deg aTDC", where);
  require_in_range(kComponent, "p_rail", in.p_rail_bar, R::p_rail_bar_min, R::p_rail_bar_max, "bar", where);

  Outputs o{};
  // 1. Charge at TDC.
  o.X_Ocyl = (1.0 - in.x_r) * in.X_Oim + in.x_r * in.X_Oe;
  o.T_tdc_K = in.T_1_K * std::pow(p.r_c, p.gamma_c - 1.0);
  o.p_tdc_Pa = in.p_im_Pa * std::pow(p.r_c, p.gamma_c);
  const double p_tdc_bar = o.p_tdc_Pa / units::Pa_per_bar;
  // 2. Flame rise (EGR acts here, through X_Ocyl).
  o.dT_st_K = stoichiometric_flame_rise_K(p, o.X_Ocyl);
  // 3. Phasing and peak temperature.
  o.theta50_deg_atdc = in.theta_soi_deg_atdc + p.ignition_delay_deg + p.burn_to_50_deg;
  o.V_ratio_theta50 = volume_ratio(o.theta50_deg_atdc, p.r_c, p.R_l);
  o.T_pk_K = peak_temperature_K(p, o.T_tdc_K, o.dT_st_K, o.theta50_deg_atdc);

  const double crank_deg_per_s = units::crank_deg_per_s_from_rpm(in.n_e_rpm);
  const double p_rail_rel = in.p_rail_bar / p.p_rail_ref_bar;
  // Post-flame O2 share. Below lambda_O = 1 there is none: continuous extension by 0 (the doc's
  // sqrt(1 - 1/lambda) is undefined there; rich transients reach lambda_O < 1 at most briefly).
  const double lean = std::max(0.0, 1.0 - 1.0 / in.lambda_O);

  // 4. NOx.
  o.tau_res_s = std::max(p.tau_res_min_deg, p.tau_res_end_deg - o.theta50_deg_atdc) / crank_deg_per_s;
  o.NOx_ppm = p.C_N * (1.0 / in.lambda_O) * std::sqrt(lean) * std::exp(-p.E_N_K / o.T_pk_K) *
              std::sqrt(p_tdc_bar) * o.tau_res_s * std::pow(p_rail_rel, p.nox_p_rail_exponent);

  // 5. Soot: formation, oxidation, concentration, opacity.
  o.S_f = in.u_delta_mg * std::sqrt(p_tdc_bar) * std::exp(-p.E_sf_J_mol / (p.R_u_J_molK * o.T_pk_K)) *
          std::pow(p_rail_rel, p.soot_p_rail_exponent);
  o.excess_O2 = lean * o.X_Ocyl / p.X_Oc;
  o.tau_ox_s = (p.tau_ox_window_deg - std::max(0.0, o.theta50_deg_atdc - p.tau_ox_late_threshold_deg)) /
               crank_deg_per_s;
  o.eta_ox = -std::expm1(-p.oxidation_rate * o.excess_O2 * o.tau_ox_s / p.tau_ref_s);
  o.m_s_mg = p.A_f * o.S_f * (1.0 - o.eta_ox);
  const double soot_mg_s = o.m_s_mg * p.n_cyl * in.n_e_rpm / 120.0;  // 4-stroke: n_e/120 cycles per s
  const double exhaust_m3_s = in.W_eo_kg_s / p.rho_exhaust_kg_m3;
  o.soot_mg_m3 = soot_mg_s / exhaust_m3_s;
  o.extinction_1_m = p.sigma_m_m2_g * o.soot_mg_m3 * 1e-3;
  o.opacity_pct = opacity_pct_from_soot_mg_m3(p, o.soot_mg_m3);
  return o;
}

}  // namespace dieselmpc::emissionsphysics
