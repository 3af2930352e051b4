#pragma once
// The ECU's smoke limiter: the injected fuel is limited so that the in-cylinder (oxygen-based) lambda the
// ECU estimates stays at or above a lambda_min(N_e) map (resources/dieselairpath/smoke_limiter.csv).
//
// What the ECU measures: the fresh air flow MAF (W_c), the intake manifold pressure p_im and the speed N_e.
// From them (docs/dieselairpath.md, "ECU smoke limiter"):
//   charge flow (speed-density)  W_ei = eta_vol(p_im, N_e) p_im N_e V_d / (120 R_a T_im)
//   EGR flow (intake mass balance) W_egr = max(0, W_ei - MAF + V_im/(R_a T_im) dp_im/dt)
//   EGR O2 (quasi-steady)        X_Oegr = X_Oc (MAF - AFs W_f) / (MAF + W_f)   (exhaust of the current fuel)
//   in-cylinder lambda           lambda = (MAF + W_egr X_Oegr / X_Oc) / (AFs W_f)
// At steady state this is exactly the plant's lambda_O; lambda(W_f) = lambda_min is a quadratic in W_f with one
// positive root, the limiter's maximum fuel (used for the steady state with the limiter acting).
//
// In transients the intake manifold's gas lags the flows (an EGR valve that has just closed leaves EGR gas in
// the manifold: the quasi-steady estimate then over-reads the oxygen, by up to 0.07 in lambda on the WHTC).
// So the ECU runs an intake-oxygen observer, the manifold mixing balance with the estimated flows,
//   dX/dt = R_a T_im / (p_im V_im) [MAF (X_Oc - X) + W_egr (X_Oe - X)],  X_Oe = (W_ei X - AFs X_Oc W_f)/(W_ei + W_f),
// stepped exactly over each ECU sample with the flows held (ecu_intake_o2_step), and limits the fuel to
//   W_f <= W_ei X / (lambda_min AFs X_Oc)   (the in-cylinder lambda_O of the observed intake oxygen).
// The observer's equilibrium is the quasi-steady estimate, so both agree at steady state.
#include <string>
#include <vector>

#include "dieselmpc/dieselairpath/parameters.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {

class SmokeLimiterMap {
 public:
  // File: '#' comment lines, the header 'N_e_rpm,lambda_min', rows with ascending speed and
  // 1 < lambda_min <= 3. Throws ResourceFileError naming file and line.
  static SmokeLimiterMap load(const std::string& path);
  static SmokeLimiterMap parse(const std::string& text, const std::string& source);

  // Linear in speed, clamped at the table's ends. Non-finite speed throws InvalidInputError.
  double lambda_min(double N_e_rpm) const;

  const std::vector<double>& speeds_rpm() const { return speeds_; }
  const std::vector<double>& lambda_mins() const { return lambda_; }

 private:
  std::vector<double> speeds_, lambda_;
};

// What the ECU measures, in SI.
struct EcuMeasurement {
  double maf_kg_s;
  double p_im_Pa;
  double N_e_rpm;
  // The ECU's difference quotient of p_im over its last sample (0 at steady state): the manifold's filling,
  // V_im/(R_a T_im) dp_im/dt, belongs to the EGR flow, W_egr = W_ei - MAF + V_im/(R_a T_im) dp_im/dt.
  double dp_im_dt_Pa_s = 0;
};

// The ECU's estimates at one fuel quantity.
struct EcuAirEstimate {
  double W_ei_kg_s;    // speed-density charge flow
  double W_egr_kg_s;   // W_ei - MAF + manifold filling, not below 0
  double lambda_O;     // in-cylinder oxygen-based lambda at the given fuel
};
EcuAirEstimate estimate_in_cylinder_lambda(const Parameters& p, const EcuMeasurement& m, double w_inj_mg);

// The largest fuel [mg per cylinder and cycle] with estimated lambda >= lambda_min (not below 0).
double smoke_limited_fuel_mg(const Parameters& p, const EcuMeasurement& m, double lambda_min);

// The limit with the observer's intake O2 mass fraction X_Oim_est: W_ei X / (lambda_min AFs X_Oc), in mg.
double smoke_limited_fuel_mg(const Parameters& p, const EcuMeasurement& m, double X_Oim_est, double lambda_min);

// One ECU sample of the intake-oxygen observer: X after h_s seconds, flows held at their values of `m` and
// the fuel w_inj_mg (exact solution of the linear mixing balance, stable for any h_s).
double ecu_intake_o2_step(const Parameters& p, const EcuMeasurement& m, double X_Oim_est, double w_inj_mg, double h_s);

// The observer's equilibrium at constant flows and fuel (the quasi-steady intake O2 mass fraction).
double ecu_intake_o2_steady(const Parameters& p, const EcuMeasurement& m, double w_inj_mg);

struct SmokeLimiterResult {
  double requested_mg;
  double limit_mg;     // smoke_limited_fuel_mg at the map's lambda_min(N_e)
  double injected_mg;  // min(requested, limit), never below the plant's minimum fuel
  bool active;         // the limit cut the request
};
// The limiter as the ECU applies it to a request (already within the plant's fuel range).
// X_Oim_est < 0: the quasi-steady estimate (steady state); otherwise the observer's intake O2.
SmokeLimiterResult apply_smoke_limiter(const Parameters& p, const SmokeLimiterMap& map, const EcuMeasurement& m,
                                       double requested_mg, double X_Oim_est = -1);

// Steady state with the limiter acting: the injected fuel is the fixed point w = min(request, limit(x_ss(w)))
// (more fuel gives more boost, so the limit rises with the fuel, but by far less than 1 mg per mg).
// Throws SteadyStateError when the fixed point is not found in 60 iterations.
struct SmokeLimitedSteadyState {
  Inputs injected;           // the request with the injected fuel
  SteadyStateResult steady;  // at `injected`
  SmokeLimiterResult limiter;
};
SmokeLimitedSteadyState solve_smoke_limited_steady_state(const Parameters& p, const SmokeLimiterMap& map,
                                                         const Inputs& requested, const SteadyStateOptions& opt = {});

}  // namespace dieselmpc::airpath
