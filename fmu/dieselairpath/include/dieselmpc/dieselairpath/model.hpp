#pragma once
// The Wahlstrom-Eriksson mean-value model (EGR + VGT) as a plain function: states and inputs in,
// state derivatives and every derived signal out. SI inside (Pa, K, kg/s, rad/s, W, J, N.m) except the
// inputs, which keep the engine's units (rpm, mg per cylinder and cycle, % actuator position).
#include <array>

#include "dieselmpc/dieselairpath/parameters.hpp"

namespace dieselmpc::airpath {

inline constexpr int kNumStates = 8;
enum StateIndex : int {
  kPim = 0,   // intake manifold pressure [Pa]
  kPem = 1,   // exhaust manifold pressure [Pa]
  kXOim = 2,  // O2 mass fraction, intake manifold [1]
  kXOem = 3,  // O2 mass fraction, exhaust manifold [1]
  kOmegaT = 4,  // turbo speed [rad/s]
  kUegr1 = 5,   // EGR actuator lag state 1 [%]
  kUegr2 = 6,   // EGR actuator lag state 2 [%]
  kUvgt = 7,    // VGT actuator state [%]
};
using State = std::array<double, kNumStates>;

// Engine inputs as the model sees them. For u_egr / u_vgt this is the command reaching the actuator, i.e.
// after the transport delay when actuator dynamics are on (the Simulator does the time shift).
struct Inputs {
  double N_e_rpm = 1500;
  double w_inj_mg = 110;    // fuel per cylinder and cycle
  double u_egr_pct = 0;     // 0 = closed
  double u_vgt_pct = 100;   // 100 = fully open
  bool operator==(const Inputs&) const = default;
};

// How the cylinder-out temperature is found.
enum class TemperatureModel {
  kFixedPoint,  // iterate x_r, T_1 to a fixed point inside every evaluation (the physical model)
  kSinglePass,  // ONE pass from x_r = 0, T_1 = 300.6418 K (the mpc_thesis MATLAB variant; for cross-checks)
};

struct ModelOptions {
  bool actuator_dynamics = true;  // false: u_egr_eff = u_egr, u_vgt_eff = u_vgt, actuator states frozen
  TemperatureModel temperature = TemperatureModel::kFixedPoint;
};

// Every signal of the model at one instant. SI; kg/s for mass flows.
struct Signals {
  // inputs after saturation, effective actuator positions
  double N_e_rpm, w_inj_mg, u_egr_cmd_pct, u_vgt_cmd_pct, u_egr_eff_pct, u_vgt_eff_pct;
  // states
  double p_im_Pa, p_em_Pa, X_Oim, X_Oem, omega_t_radps;
  // cylinder
  double eta_vol, W_ei, W_f, W_eo, lambda_O, lambda_air, X_Oe;
  double W_ig_J, W_p_J, W_fric_J, M_e_Nm;
  // cylinder-out temperature
  double q_in_Jkg, x_p, x_v, Pi_e, x_r, T_e_K, T_1_K, T_em_K;
  int temperature_iterations;
  bool temperature_converged;
  // EGR
  double f_egr, Pi_egr, Psi_egr, W_egr, x_egr;
  // compressor
  double Pi_c, Psi_c, Phi_c, c_Psi1, c_Phi1, W_c, eta_c, T_c_K, P_c_W;
  // turbine
  double f_vgt, Pi_t, BSR, c_m, eta_tm, W_t, P_t_W;  // P_t_W is turbine power times mechanical efficiency
  double n_t_rpm;
};

// Evaluates the model. Returns false (leaving derivatives unspecified) if the state is outside the domain
// where the equations are defined: non-finite values, p_im <= 0, p_em <= 0, omega_t <= 0, or a non-finite
// result. Inputs are saturated to the ranges of the parameter set first. `dxdt` and `out` may be null.
bool evaluate(const Parameters& p, const ModelOptions& opt, const State& x, const Inputs& u, State* dxdt,
              Signals* out);

// The exact oxygen columns of the Jacobian of the five physical states' derivatives (issue 16). The O2 mass
// fractions X_Oim and X_Oem enter no flow, temperature or power of the model (they only carry oxygen): the
// derivatives of p_im, p_em and omega_t do not depend on them, and those of X_Oim and X_Oem are linear in
// them (X_Oe is clamped at 0: its slope is taken on the side the state is on). d_dX_Oim[i] and d_dX_Oem[i] are
// d(dx_i/dt)/dX_Oim and d(dx_i/dt)/dX_Oem for i = p_im, p_em, X_Oim, X_Oem, omega_t, from the signals `s` of
// an evaluation at the state (tested against difference quotients of evaluate()).
struct OxygenJacobianColumns {
  std::array<double, 5> d_dX_Oim{}, d_dX_Oem{};
};
OxygenJacobianColumns oxygen_jacobian_columns(const Parameters& p, const Signals& s);

// Algebraic sub-models, exposed for tests and for users of the maps.
double f_egr(const Parameters& p, double u_egr_eff_pct);        // effective EGR area fraction
double f_vgt(const Parameters& p, double u_vgt_eff_pct);        // effective VGT area fraction
double eta_vol(const Parameters& p, double p_im_Pa, double N_e_rpm);  // volumetric efficiency

// Dimensionless steady-state balances: the five conservation laws whose zero is an equilibrium, each
// divided by its throughput (mass flow W_ei or W_eo, O2 flow, turbine/compressor power). Order: intake mass,
// exhaust mass, intake O2, exhaust O2, turbo power.
std::array<double, 5> balance_residuals(const Parameters& p, const Signals& s);

// Saturates the inputs to the parameter set's ranges.
Inputs saturate(const Parameters& p, const Inputs& u);

}  // namespace dieselmpc::airpath
