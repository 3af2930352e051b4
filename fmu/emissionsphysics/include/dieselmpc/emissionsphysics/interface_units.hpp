#pragma once
// The one place where the FMU-interface units (../shared/DESIGN.md) meet the units the model is written
// in (emissions-physics.md §B, SI inside). Every conversion the unit and the tests need is here, once.
namespace dieselmpc::emissionsphysics::units {

// The plant reports main injection timing in degrees BEFORE TDC (positive = advanced); the model's
// theta_soi is in degrees AFTER TDC (the doc's default -6 deg aTDC = 6 deg BTDC).
constexpr double theta_soi_deg_atdc_from_soi_main_deg_btdc(double soi_main_deg_btdc) { return -soi_main_deg_btdc; }
constexpr double soi_main_deg_btdc_from_theta_soi_deg_atdc(double theta_soi_deg_atdc) { return -theta_soi_deg_atdc; }

// Rail pressure: MPa at the interface, bar in the model's formulas (1500 bar = 150 MPa).
constexpr double p_rail_bar_from_MPa(double p_rail_MPa) { return 10.0 * p_rail_MPa; }
constexpr double p_rail_MPa_from_bar(double p_rail_bar) { return 0.1 * p_rail_bar; }

// Pressures: kPa at the interface, Pa inside.
constexpr double Pa_from_kPa(double p_kPa) { return 1e3 * p_kPa; }
constexpr double kPa_from_Pa(double p_Pa) { return 1e-3 * p_Pa; }
constexpr double Pa_per_bar = 1e5;

// Mass flows: g/s at the interface, kg/s inside.
constexpr double kg_s_from_g_s(double W_g_s) { return 1e-3 * W_g_s; }
constexpr double g_s_from_kg_s(double W_kg_s) { return 1e3 * W_kg_s; }

// Engine speed stays in rpm (the doc's formulas are written with n_e in rpm: 6 n_e = crank deg/s).
constexpr double crank_deg_per_s_from_rpm(double n_e_rpm) { return 6.0 * n_e_rpm; }

}  // namespace dieselmpc::emissionsphysics::units
