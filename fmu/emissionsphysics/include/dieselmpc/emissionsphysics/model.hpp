#pragma once
// The physics-based engine-out NOx / soot model of ../shared/models/emissions-physics.md §B: quasi-static
// per engine cycle, driven by the mean-value airpath signals plus injection timing and rail pressure.
// SI inside, except where the doc's formulas fix another unit (named in the member): crank angles in
// degrees, engine speed in rpm, fuel in mg per cylinder and cycle, rail pressure in bar, NOx in ppm, soot in
// mg/m^3 and opacity in %. See docs/emissionsphysics.md for the derivation and the ambiguities resolved.
#include <string_view>

namespace dieselmpc::emissionsphysics {

// Model constants. Defaults are the doc's values; the engine constants (r_c, q_HV, AFs, X_Oc, n_cyl) must
// equal the plant's parameter set (they do for the Wahlstrom-Eriksson engine).
struct Parameters {
  // engine and fuel (shared with the plant)
  double r_c = 17.0;            // compression ratio [1]
  double n_cyl = 6.0;           // cylinders [1]
  double q_HV_J_kg = 42.9e6;    // lower heating value [J/kg]
  double AFs = 14.57;           // stoichiometric air/fuel ratio [1]
  double X_Oc = 0.2314;         // O2 mass fraction of air [1]
  // compression / expansion
  double gamma_c = 1.35;        // polytropic exponent of compression [1]
  double gamma_b = 1.25;        // polytropic exponent of burned gas [1]
  double c_pb_J_kgK = 1450.0;   // burned-gas heat capacity of the flame rise [J/(kg K)]
  double R_l = 3.5;             // connecting-rod length / crank radius [1]
  // combustion phasing: theta50 = theta_soi + ignition delay + soi-to-50%-burn
  double ignition_delay_deg = 2.0;
  double burn_to_50_deg = 8.0;
  // NOx (step 4)
  double C_N = 1.75796e13;      // calibration: 1000 ppm at the reference point [ppm/(bar^0.5 s)]
  double E_N_K = 52000.0;       // effective activation temperature [K]
  double tau_res_end_deg = 44.0;  // residence window ends at 44 deg aTDC ...
  double tau_res_min_deg = 10.0;  // ... but lasts at least 10 deg
  double p_rail_ref_bar = 1500.0;
  double nox_p_rail_exponent = 0.4;
  // soot (step 5)
  double E_sf_J_mol = 52335.0;  // formation activation energy (12.5 kcal/mol) [J/mol]
  double R_u_J_molK = 8.314462618;  // universal gas constant [J/(mol K)]
  double soot_p_rail_exponent = -1.0;
  double oxidation_rate = 7.8;          // eta_ox = 1 - exp(-oxidation_rate * eps * tau_ox / tau_ref)
  double tau_ox_window_deg = 40.0;      // oxidation window, shortened by late phasing ...
  double tau_ox_late_threshold_deg = 8.0;  // ... once theta50 is later than this
  double tau_ref_s = 40.0 / 9000.0;     // 40 crank deg at 1500 rpm [s]
  double A_f = 0.0191141;               // calibration: 8 mg/m^3 at the reference point
  double rho_exhaust_kg_m3 = 1.2;       // exhaust density of the concentration (standard conditions)
  double sigma_m_m2_g = 8.0;            // mass-specific extinction of soot [m^2/g]
  double L_opacimeter_m = 0.43;         // effective optical length of the opacimeter [m]
};

// Throws InvalidParameterError naming the first non-finite or physically impossible constant.
void validate(const Parameters& p);

// One cylinder cycle's inputs. Units in the names; see interface_units.hpp for the FMU-interface units.
struct Inputs {
  double p_im_Pa = 0;            // intake manifold pressure
  double T_1_K = 0;              // charge temperature at intake valve closing
  double x_r = 0;                // residual gas fraction [1]
  double X_Oim = 0;              // O2 mass fraction in the intake manifold [1]
  double X_Oe = 0;               // O2 mass fraction of the cylinder-out gas [1]
  double lambda_O = 0;           // oxygen-based air/fuel equivalence ratio [1]
  double W_eo_kg_s = 0;          // cylinder-out mass flow
  double n_e_rpm = 0;            // engine speed
  double u_delta_mg = 0;         // injected fuel per cylinder and cycle
  double theta_soi_deg_atdc = -6.0;  // start of main injection, deg AFTER TDC (negative = before)
  double p_rail_bar = 1500.0;    // rail pressure
};

// Every signal of the model for one input; the first block is the diagnostics the FMU exposes.
struct Outputs {
  double X_Ocyl;            // in-cylinder O2 mass fraction [1]
  double T_tdc_K;           // motored temperature at TDC
  double p_tdc_Pa;          // motored pressure at TDC
  double dT_st_K;           // stoichiometric flame temperature rise
  double theta50_deg_atdc;  // 50 % burn angle
  double V_ratio_theta50;   // V(theta50)/V_c [1]
  double T_pk_K;            // peak burned-gas temperature
  double tau_res_s;         // NOx residence time
  double S_f;               // soot formation term [mg bar^0.5]
  double eta_ox;            // soot oxidation efficiency [1]
  double m_s_mg;            // engine-out soot per cylinder and cycle
  // further intermediate signals
  double excess_O2;         // eps = (1 - 1/lambda_O)_+ X_Ocyl/X_Oc [1]
  double tau_ox_s;          // soot oxidation time
  double extinction_1_m;    // k = sigma_m C_soot
  // results
  double NOx_ppm;
  double soot_mg_m3;        // soot mass concentration in the exhaust
  double opacity_pct;       // opacimeter reading N [%]
};

// Valid input ranges (documented in docs/emissionsphysics.md). Outside them evaluate() throws.
struct InputRanges {
  static constexpr double p_im_Pa_min = 1e4, p_im_Pa_max = 2e6;
  static constexpr double T_1_K_min = 200, T_1_K_max = 1200;
  static constexpr double n_e_rpm_min = 100, n_e_rpm_max = 5000;
  static constexpr double u_delta_mg_min = 0, u_delta_mg_max = 500;
  static constexpr double theta_soi_deg_min = -30, theta_soi_deg_max = 20;
  static constexpr double p_rail_bar_min = 100, p_rail_bar_max = 3500;
  static constexpr double lambda_O_min = 1e-3, lambda_O_max = 1e6;
  static constexpr double W_eo_kg_s_min = 1e-6, W_eo_kg_s_max = 100;
};

// Evaluates the model. Throws InvalidInputError naming the offending input, its value and `where` (the
// caller's context, e.g. "t = 1.2 s in instance 'cell'"). Pure function: thread-safe, no allocation
// unless it throws.
Outputs evaluate(const Parameters& p, const Inputs& in, std::string_view where = {});

// Building blocks, exposed for tests and diagnostics.
// Slider-crank cylinder volume over clearance volume at crank angle theta (deg aTDC).
double volume_ratio(double theta_deg_atdc, double r_c, double R_l);
// Stoichiometric flame rise q_HV / (c_pb (1 + AFs X_Oc / X_Ocyl)), written so that X_Ocyl = 0 gives 0.
double stoichiometric_flame_rise_K(const Parameters& p, double X_Ocyl);
// Peak burned-gas temperature of step 3, both branches of theta50.
double peak_temperature_K(const Parameters& p, double T_tdc_K, double dT_st_K, double theta50_deg_atdc);
// Beer-Lambert opacimeter: opacity [%] from soot concentration [mg/m^3], and its inverse (opacity < 100).
double opacity_pct_from_soot_mg_m3(const Parameters& p, double soot_mg_m3);
double soot_mg_m3_from_opacity_pct(const Parameters& p, double opacity_pct);

}  // namespace dieselmpc::emissionsphysics
