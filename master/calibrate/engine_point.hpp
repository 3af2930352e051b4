// One steady operating point of the plant with its engine-out emissions: the function every calibration
// optimisation evaluates. Uses the plant library (dmpc_airpath_model) and the emissions physics model
// (dmpc_emissions_physics) as they are; no second engine model.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>

#include "dieselmpc/dieselairpath/fuel_maps.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"

namespace dieselmpc::calibrate {

// A calibration step failed; the message names the operating point.
class CalibrationError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct Engine {
  airpath::Parameters plant;
  airpath::FuelSystemMaps fuel_maps;
  emissionsphysics::Parameters emissions;
  // Loads the plant parameter file and the fuel-system maps; the emissions constants are the model's
  // defaults with the engine constants (r_c, n_cyl, q_HV, AFs, X_Oc) taken from the plant parameters.
  static Engine load(const std::string& parameter_file, const std::string& fuel_map_file);
};

struct PointResult {
  airpath::SteadyStateResult ss;
  emissionsphysics::Outputs em;
  // interface units
  double M_e_Nm, P_e_kW, lambda_O, p_im_kPa, p_em_kPa, n_t_rpm, chi_egr_pct, T_em_K;
  double fuel_g_s;      // fuel mass flow
  double NOx_g_s;       // NOx mass flow (as NO2, UN GTR 4 u_gas = 0.001586 for raw diesel exhaust)
  double soot_mg_m3;
  double bsfc_g_kWh;    // NaN where the brake power is not positive
  double motoring_torque_Nm;  // -(W_p + W_fric)/(4 pi): the torque without the indicated work of the fuel
};

// "N_e = 1200 rpm, w_inj = 150 mg, u_egr = 20 %, u_vgt = 60 %"
std::string describe_point(double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct);

// Steady state at constant inputs, then the emissions at that state. Throws CalibrationError naming the
// point for a steady state that does not converge or emissions inputs outside the model's range.
PointResult evaluate_point(const Engine& e, double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct,
                           const std::optional<airpath::State>& warm_start = std::nullopt);

}  // namespace dieselmpc::calibrate
