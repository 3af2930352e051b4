#pragma once
// The engine parameter set of the Wahlstrom-Eriksson MVEM, loaded from a resource file
// (resources/dieselairpath/engine_parameters.txt). SI units unless the name says otherwise.
#include <string>

namespace dieselmpc::airpath {

struct Parameters {
  // gas properties
  double c_pa, c_va, c_pe, c_ve, R_a, R_e, gamma_a, gamma_e, gamma_c;
  // boundary conditions
  double p_amb, T_amb, T_w, T_im;
  // geometry
  double V_im, V_em, V_d, n_cyl, r_c;
  // fuel
  double q_HV, AFs, X_Oc, rho_fuel;
  // cylinder
  double c_vol1, c_vol2, c_vol3, eta_igch, c_fr1, c_fr2, c_fr3, eta_sc, x_cv;
  // exhaust pipe
  double h_tot, d_pipe, l_pipe, n_pipe;
  // EGR
  double A_egrmax, c_egr1, c_egr2, c_egr3, Pi_egropt, tau_egr1, tau_egr2, K_egr, tau_degr;
  // turbine and VGT
  double A_vgtmax, K_t, c_f1, c_f2, c_vgt1, c_vgt2, tau_vgt, tau_dvgt, R_t, BSR_opt, eta_tmmax;
  double c_m1, c_m2, c_m3, omega_tlin, c_mlin;
  double J_t;
  // compressor
  double R_c, c_Psi2, c_Phi2, c_wPsi1, c_wPsi2, c_wPsi3, c_wPhi1, c_wPhi2, c_wPhi3;
  double Q_c11, Q_c12, Q_c22, eta_cmax, W_copt, pi_copt, c_pi;
  // input ranges
  double N_e_min_rpm, N_e_max_rpm, w_inj_min_mg, w_inj_max_mg;
  double u_egr_min_pct, u_egr_max_pct, u_vgt_min_pct, u_vgt_max_pct;
  // saturations
  double x_egr_max, T_e_max, T_1_min, W_c_min, c_Phi1_min, eta_c_min, eta_tm_min, eta_tm_max, Pi_t_max;
};

// Reads a parameter file. Throws ResourceFileError naming file and line for: unreadable file, syntax error,
// unknown or duplicate name, wrong unit, non-finite value, missing names, or physically impossible values
// (non-positive volumes, time constants, ...).
Parameters load_parameters(const std::string& path);

// Parses parameter text; `source` names it in error messages.
Parameters parse_parameters(const std::string& text, const std::string& source);

}  // namespace dieselmpc::airpath
