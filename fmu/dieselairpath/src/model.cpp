#include "dieselmpc/dieselairpath/model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace dieselmpc::airpath {
namespace {

constexpr double kPi = std::numbers::pi;
// Start of the single-pass temperature variant (airpath-mvem.md section 3, "init").
constexpr double kSinglePassT1_K = 300.6418;
constexpr int kMaxTemperatureIterations = 60;

double sat(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

}  // namespace

Inputs saturate(const Parameters& p, const Inputs& u) {
  return Inputs{sat(u.N_e_rpm, p.N_e_min_rpm, p.N_e_max_rpm), sat(u.w_inj_mg, p.w_inj_min_mg, p.w_inj_max_mg),
                sat(u.u_egr_pct, p.u_egr_min_pct, p.u_egr_max_pct), sat(u.u_vgt_pct, p.u_vgt_min_pct, p.u_vgt_max_pct)};
}

double f_egr(const Parameters& p, double u_egr_eff_pct) {
  // Beyond the vertex of the parabola the area stays at its maximum.
  const double v = std::min(u_egr_eff_pct, -p.c_egr2 / (2.0 * p.c_egr1));
  return std::max(0.0, p.c_egr1 * v * v + p.c_egr2 * v + p.c_egr3);
}

double f_vgt(const Parameters& p, double u_vgt_eff_pct) {
  const double r = (u_vgt_eff_pct - p.c_vgt2) / p.c_vgt1;
  return std::max(0.0, p.c_f2 + p.c_f1 * std::sqrt(std::max(0.0, 1.0 - r * r)));
}

double eta_vol(const Parameters& p, double p_im_Pa, double N_e_rpm) {
  return p.c_vol1 * std::sqrt(p_im_Pa) + p.c_vol2 * std::sqrt(N_e_rpm) + p.c_vol3;
}

bool evaluate(const Parameters& p, const ModelOptions& opt, const State& x, const Inputs& u_raw, State* dxdt,
              Signals* out) {
  for (double v : x)
    if (!std::isfinite(v)) return false;
  const double p_im = x[kPim], p_em = x[kPem], X_Oim = x[kXOim], X_Oem = x[kXOem], w_t = x[kOmegaT];
  if (!(p_im > 0) || !(p_em > 0) || !(w_t > 0)) return false;

  Signals s_local;
  Signals& s = out ? *out : s_local;
  const Inputs u = saturate(p, u_raw);
  s.N_e_rpm = u.N_e_rpm;
  s.w_inj_mg = u.w_inj_mg;
  s.u_egr_cmd_pct = u.u_egr_pct;
  s.u_vgt_cmd_pct = u.u_vgt_pct;
  s.p_im_Pa = p_im;
  s.p_em_Pa = p_em;
  s.X_Oim = X_Oim;
  s.X_Oem = X_Oem;
  s.omega_t_radps = w_t;
  s.n_t_rpm = w_t * 30.0 / kPi;
  const double n_e = u.N_e_rpm;

  // Actuators: 2nd-order EGR with overshoot, 1st-order VGT (transport delays are applied by the caller).
  if (opt.actuator_dynamics) {
    s.u_egr_eff_pct = p.K_egr * x[kUegr1] - (p.K_egr - 1.0) * x[kUegr2];
    s.u_vgt_eff_pct = x[kUvgt];
  } else {
    s.u_egr_eff_pct = u.u_egr_pct;
    s.u_vgt_eff_pct = u.u_vgt_pct;
  }

  // Cylinder flow, fuel, oxygen.
  s.eta_vol = eta_vol(p, p_im, n_e);
  s.W_ei = s.eta_vol * p_im * n_e * p.V_d / (120.0 * p.R_a * p.T_im);
  s.W_f = 1e-6 * u.w_inj_mg * n_e * p.n_cyl / 120.0;
  s.W_eo = s.W_ei + s.W_f;
  if (!(s.W_ei > 0)) return false;
  s.lambda_O = s.W_ei * X_Oim / (s.W_f * p.AFs * p.X_Oc);
  s.lambda_air = s.W_ei / (s.W_f * p.AFs);
  s.X_Oe = std::max(0.0, (s.W_ei * X_Oim - s.W_f * p.AFs * p.X_Oc) / s.W_eo);

  // Torque.
  s.W_ig_J = p.eta_igch * std::min(s.lambda_O, 1.0) * (1.0 - std::pow(p.r_c, 1.0 - p.gamma_c)) * u.w_inj_mg * 1e-6 *
             p.q_HV * p.n_cyl;
  s.W_p_J = p.V_d * (p_em - p_im);
  const double nn = n_e / 1000.0;
  s.W_fric_J = p.V_d * 1e5 * (p.c_fr1 * nn * nn + p.c_fr2 * nn + p.c_fr3);
  s.M_e_Nm = (s.W_ig_J - s.W_p_J - s.W_fric_J) / (4.0 * kPi);

  // Cylinder-out temperature (Seiliger-type cycle), solved for the residual gas fraction x_r and the
  // charge temperature T_1 that it feeds back on.
  {
    const double ga = p.gamma_a;
    const double rc_g = std::pow(p.r_c, ga - 1.0);
    s.Pi_e = p_em / p_im;
    const double Pi_e_inv_ga = std::pow(s.Pi_e, 1.0 / ga);
    const double Pi_e_1m = std::pow(s.Pi_e, 1.0 - 1.0 / ga);
    // The loop-invariant part of T_e's product, out of the fixed-point loop (the same factors in the same
    // order, so the same value; issue 16: the loop's pow calls were the plant's largest cost).
    const double T_e_factor = p.eta_sc * Pi_e_1m * std::pow(p.r_c, 1.0 - ga);
    const double fuel_share = s.W_f * p.q_HV / (s.W_f + s.W_ei);
    double x_r = 0.0;
    double T_1 = opt.temperature == TemperatureModel::kFixedPoint ? p.T_im : kSinglePassT1_K;
    const int max_iter = opt.temperature == TemperatureModel::kFixedPoint ? kMaxTemperatureIterations : 1;
    s.temperature_converged = opt.temperature == TemperatureModel::kSinglePass;
    int it = 0;
    double q_in = 0, x_p = 1, x_v = 1, T_e = 0;
    // The two powers of x_p, recomputed only when x_p changed: near convergence x_p repeats to the last bit
    // while T_1 still settles (the same pow of the same value, so the same results; issue 16).
    double x_p_powered = std::numeric_limits<double>::quiet_NaN(), x_p_pow_inv_ga = 0, x_p_pow_1m = 0;
    while (it < max_iter) {
      ++it;
      q_in = fuel_share * (1.0 - x_r);
      x_p = 1.0 + q_in * p.x_cv / (p.c_va * T_1 * rc_g);
      x_v = 1.0 + q_in * (1.0 - p.x_cv) / (p.c_pa * (q_in * p.x_cv / p.c_va + T_1 * rc_g));
      if (!(x_p == x_p_powered)) {
        x_p_pow_inv_ga = std::pow(x_p, -1.0 / ga);
        x_p_pow_1m = std::pow(x_p, 1.0 / ga - 1.0);
        x_p_powered = x_p;
      }
      const double x_r_new = sat(Pi_e_inv_ga * x_p_pow_inv_ga / (p.r_c * x_v), 0.0, 1.0);
      T_e = std::min(p.T_e_max, T_e_factor * x_p_pow_1m *
                                    (q_in * ((1.0 - p.x_cv) / p.c_pa + p.x_cv / p.c_va) + T_1 * rc_g));
      const double T_1_new = std::max(p.T_1_min, x_r_new * T_e + (1.0 - x_r_new) * p.T_im);
      const double dT = std::abs(T_1_new - T_1), dx = std::abs(x_r_new - x_r);
      x_r = x_r_new;
      T_1 = T_1_new;
      // Iterate to round-off so that the right-hand side is a smooth function of the state for CVODE.
      if (opt.temperature == TemperatureModel::kFixedPoint && dT <= 1e-13 * T_1 && dx <= 1e-15) {
        s.temperature_converged = true;
        break;
      }
    }
    if (!std::isfinite(T_1) || !std::isfinite(x_r) || !s.temperature_converged) return false;
    s.temperature_iterations = it;
    s.q_in_Jkg = q_in;
    s.x_p = x_p;
    s.x_v = x_v;
    s.x_r = x_r;
    s.T_e_K = T_e;
    s.T_1_K = T_1;
    s.T_em_K = p.T_w + (T_e - p.T_w) * std::exp(-p.h_tot * kPi * p.d_pipe * p.l_pipe * p.n_pipe / (s.W_eo * p.c_pe));
  }
  const double T_em = s.T_em_K;
  const double sqrt_RT_em = std::sqrt(T_em * p.R_e);

  // EGR valve; the clamp of the pressure ratio at 1 stops the flow (no backflow) when p_im >= p_em.
  s.f_egr = f_egr(p, s.u_egr_eff_pct);
  s.Pi_egr = sat(p_im / p_em, p.Pi_egropt, 1.0);
  {
    const double r = (1.0 - s.Pi_egr) / (1.0 - p.Pi_egropt) - 1.0;
    s.Psi_egr = 1.0 - r * r;
  }
  s.W_egr = p.A_egrmax * s.f_egr * p_em * s.Psi_egr / sqrt_RT_em;

  // Compressor.
  {
    s.Pi_c = std::max(1.0, p_im / p.p_amb);
    const double Pi_c_pow = std::pow(s.Pi_c, 1.0 - 1.0 / p.gamma_a) - 1.0;
    s.Psi_c = 2.0 * p.c_pa * p.T_amb * Pi_c_pow / (p.R_c * p.R_c * w_t * w_t);
    s.c_Psi1 = std::max(0.0, p.c_wPsi1 * w_t * w_t + p.c_wPsi2 * w_t + p.c_wPsi3);
    s.c_Phi1 = std::max(p.c_Phi1_min, p.c_wPhi1 * w_t * w_t + p.c_wPhi2 * w_t + p.c_wPhi3);
    const double d = s.Psi_c - p.c_Psi2;
    s.Phi_c = std::max(0.0, p.c_Phi2 + std::sqrt(std::max(0.0, 1.0 - s.c_Psi1 * d * d) / s.c_Phi1));
    s.W_c = std::max(p.W_c_min, p.p_amb * kPi * p.R_c * p.R_c * p.R_c * w_t * s.Phi_c / (p.R_a * p.T_amb));
    const double pi_c = std::pow(s.Pi_c - 1.0, p.c_pi);
    const double c1 = s.W_c - p.W_copt, c2 = pi_c - p.pi_copt;
    s.eta_c = std::max(p.eta_c_min, p.eta_cmax - (p.Q_c11 * c1 * c1 + 2.0 * p.Q_c12 * c1 * c2 + p.Q_c22 * c2 * c2));
    s.T_c_K = p.T_amb + p.T_amb * Pi_c_pow / s.eta_c;
    s.P_c_W = s.W_c * p.c_pa * (s.T_c_K - p.T_amb);
  }
  {
    const double xe = s.W_egr / (s.W_c + s.W_egr);
    s.x_egr = std::min(p.x_egr_max, xe);
  }

  // Turbine and VGT.
  {
    s.Pi_t = std::min(p.Pi_t_max, p.p_amb / p_em);
    const double expansion = 1.0 - std::pow(s.Pi_t, 1.0 - 1.0 / p.gamma_e);
    s.BSR = sat(p.R_t * w_t / std::sqrt(2.0 * p.c_pe * T_em * expansion), 0.0, 2.0 * p.BSR_opt);
    const double w_m = std::max(w_t, p.c_m2);
    s.c_m = w_m >= p.omega_tlin ? p.c_m1 * std::pow(w_m - p.c_m2, p.c_m3)
                                : p.c_mlin * (w_m - p.c_m2) / (p.omega_tlin - p.c_m2);
    const double db = s.BSR - p.BSR_opt;
    s.eta_tm = sat(p.eta_tmmax - s.c_m * db * db, p.eta_tm_min, p.eta_tm_max);
    s.f_vgt = f_vgt(p, s.u_vgt_eff_pct);
    s.W_t = p.A_vgtmax * p_em * s.f_vgt * std::sqrt(1.0 - std::pow(s.Pi_t, p.K_t)) / sqrt_RT_em;
    s.P_t_W = s.W_t * p.c_pe * s.eta_tm * T_em * expansion;
  }

  if (dxdt) {
    State& f = *dxdt;
    f[kPim] = p.R_a * p.T_im / p.V_im * (s.W_c + s.W_egr - s.W_ei);
    f[kPem] = p.R_e * T_em / p.V_em * (s.W_eo - s.W_t - s.W_egr);
    f[kXOim] = p.R_a * p.T_im / (p_im * p.V_im) * ((X_Oem - X_Oim) * s.W_egr + (p.X_Oc - X_Oim) * s.W_c);
    f[kXOem] = p.R_e * T_em / (p_em * p.V_em) * (s.X_Oe - X_Oem) * s.W_eo;
    f[kOmegaT] = (s.P_t_W - s.P_c_W) / (p.J_t * w_t);
    if (opt.actuator_dynamics) {
      f[kUegr1] = (u.u_egr_pct - x[kUegr1]) / p.tau_egr1;
      f[kUegr2] = (u.u_egr_pct - x[kUegr2]) / p.tau_egr2;
      f[kUvgt] = (u.u_vgt_pct - x[kUvgt]) / p.tau_vgt;
    } else {
      f[kUegr1] = f[kUegr2] = f[kUvgt] = 0.0;
    }
    for (double v : f)
      if (!std::isfinite(v)) return false;
  }
  return std::isfinite(s.M_e_Nm) && std::isfinite(s.W_c) && std::isfinite(s.W_t) && std::isfinite(s.W_egr) &&
         std::isfinite(s.P_t_W) && std::isfinite(s.P_c_W);
}

OxygenJacobianColumns oxygen_jacobian_columns(const Parameters& p, const Signals& s) {
  // dX_Oim/dt = c_im ((X_Oem - X_Oim) W_egr + (X_Oc - X_Oim) W_c), c_im = R_a T_im / (p_im V_im);
  // dX_Oem/dt = c_em (X_Oe - X_Oem) W_eo, c_em = R_e T_em / (p_em V_em), X_Oe = (W_ei X_Oim - W_f AFs X_Oc) / W_eo.
  const double c_im = p.R_a * p.T_im / (s.p_im_Pa * p.V_im);
  const double c_em = p.R_e * s.T_em_K / (s.p_em_Pa * p.V_em);
  OxygenJacobianColumns j;
  j.d_dX_Oim[kXOim] = -c_im * (s.W_egr + s.W_c);
  j.d_dX_Oem[kXOim] = c_im * s.W_egr;
  j.d_dX_Oim[kXOem] = s.X_Oe > 0 ? c_em * s.W_ei : 0.0;  // W_eo dX_Oe/dX_Oim = W_ei where X_Oe is not clamped
  j.d_dX_Oem[kXOem] = -c_em * s.W_eo;
  return j;
}

std::array<double, 5> balance_residuals(const Parameters& p, const Signals& s) {
  const double o2_ref = s.W_ei * p.X_Oc;
  const double p_ref = std::max({s.P_c_W, s.P_t_W, 1.0});
  return {(s.W_c + s.W_egr - s.W_ei) / s.W_ei, (s.W_eo - s.W_t - s.W_egr) / s.W_eo,
          ((s.X_Oem - s.X_Oim) * s.W_egr + (p.X_Oc - s.X_Oim) * s.W_c) / o2_ref,
          (s.X_Oe - s.X_Oem) * s.W_eo / (s.W_eo * p.X_Oc), (s.P_t_W - s.P_c_W) / p_ref};
}

}  // namespace dieselmpc::airpath
