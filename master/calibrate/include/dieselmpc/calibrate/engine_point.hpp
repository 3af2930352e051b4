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

struct PointResult {
  airpath::SteadyStateResult ss;
  emissionsphysics::Outputs em;
  // interface units
  double M_e_Nm, P_e_kW, lambda_O, p_im_kPa, p_em_kPa, n_t_rpm, chi_egr_pct, T_em_K;
  double w_inj_applied_mg;  // the fuel the plant injected: the request, or less where its own limiter cut it
  double fuel_g_s;      // fuel mass flow
  double NOx_g_s;       // NOx mass flow (as NO2, UN GTR 4 u_gas = 0.001586 for raw diesel exhaust)
  double soot_mg_m3;
  double bsfc_g_kWh;    // NaN where the brake power is not positive
  double motoring_torque_Nm;  // -(W_p + W_fric)/(4 pi): the torque without the indicated work of the fuel (library only)
};

// What the calibration optimises on: the plant at steady state with its engine-out emissions. Two
// implementations: Engine (the DieselAirpath C++ library, a steady-state solver) and FmiPlant (any plant FMU
// through the master's import layer, calibrate/fmi_plant.hpp). evaluate() may be called from several threads.
class SteadyPlant {
public:
  virtual ~SteadyPlant() = default;
  // Steady state at constant inputs, then the emissions at that state. `warm_start` is a previous point's
  // state (only the library's solver uses it). Throws CalibrationError naming the point.
  virtual PointResult evaluate(double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct,
                               const std::optional<airpath::State>& warm_start) const = 0;
  // The closed-throttle torque (fuel -> 0) at this speed and these actuator positions, given `at_min_fuel`,
  // the point evaluated there with the smallest fuel (w_inj_min_mg).
  virtual double motoring_torque_Nm(double N_e_rpm, double u_egr_pct, double u_vgt_pct,
                                    const PointResult& at_min_fuel) const = 0;
  virtual double w_inj_min_mg() const = 0;  // the plant's smallest fuel
  // Whether the injected fuel can fall short of the request (a plant FMU's own smoke limiter or fuel cap);
  // the library's steady state injects what is asked (its ECU smoke limiter is checked against the limits).
  virtual bool may_cut_fuel() const { return false; }
  virtual double n_cyl() const = 0;         // cylinders (fuel flow per stroke -> per second)
  virtual double q_HV_J_kg() const = 0;     // the fuel's lower heating value
};

struct Engine : SteadyPlant {
  airpath::Parameters plant;
  airpath::FuelSystemMaps fuel_maps;
  emissionsphysics::Parameters emissions;
  // Loads the plant parameter file and the fuel-system maps; the emissions constants are the model's
  // defaults with the engine constants (r_c, n_cyl, q_HV, AFs, X_Oc) taken from the plant parameters.
  static Engine load(const std::string& parameter_file, const std::string& fuel_map_file);

  PointResult evaluate(double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct,
                       const std::optional<airpath::State>& warm_start) const override;
  // -(W_p + W_fric)/(4 pi): the brake torque without the indicated work of the fuel
  double motoring_torque_Nm(double N_e_rpm, double u_egr_pct, double u_vgt_pct,
                            const PointResult& at_min_fuel) const override;
  double w_inj_min_mg() const override { return plant.w_inj_min_mg; }
  double n_cyl() const override { return plant.n_cyl; }
  double q_HV_J_kg() const override { return plant.q_HV; }
};

// A plant's steady outputs in interface units (../shared/DESIGN.md): what the calibration and the emissions
// model read, from the library's signals or an FMU's outputs.
struct PlantOutputs {
  double N_e_rpm = 0, w_inj_mg = 0;  // as applied (after the plant's clamps and smoke limiter)
  double M_e_Nm = 0, lambda_O = 0, p_em_kPa = 0, n_t_rpm = 0, chi_egr_pct = 0, T_em_K = 0;
  double p_im_Pa = 0, W_eo_kg_s = 0;  // SI: the emissions model's units (the library's values unconverted)
  double W_f_g_s = 0, T_1_K = 0, x_r = 0, X_Oim = 0, X_Oe = 0;
  double soi_main_deg_btdc = 0, p_rail_MPa = 0;
};

// Fills `r` (emissions, derived figures) from the outputs; `where` names the point in errors.
void complete_point(const emissionsphysics::Parameters& emissions, const PlantOutputs& outputs,
                    const std::string& where, PointResult& r);

// "N_e = 1200 rpm, w_inj = 150 mg, u_egr = 20 %, u_vgt = 60 %"
std::string describe_point(double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct);

// Steady state at constant inputs, then the emissions at that state. Throws CalibrationError naming the
// point for a steady state that does not converge or emissions inputs outside the model's range.
PointResult evaluate_point(const SteadyPlant& e, double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct,
                           const std::optional<airpath::State>& warm_start = std::nullopt);

}  // namespace dieselmpc::calibrate
