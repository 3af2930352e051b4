#pragma once
// The EmissionsPhysics FMU: the virtual test cell's engine-out NOx and soot (emissions-physics.md §B) from
// the plant's physical signals, as a quasi-static (direct-feedthrough, stateless) Co-Simulation unit. The
// inputs carry the plant unit's output names and interface units (../shared/DESIGN.md); the conversions to
// the model's units are in interface_units.hpp.
#include "dieselmpc/emissionsphysics/model.hpp"
#include "dieselmpc/fmu/unit.hpp"

namespace dieselmpc::emissionsphysics {

class EmissionsPhysicsUnit final : public fmu::Unit {
 public:
  explicit EmissionsPhysicsUnit(const fmu::UnitContext& ctx);

  fmu::ModelInfo model_info() const override;
  void declare(fmu::Declaration& d) override;
  void enter_initialization_mode(const fmu::Experiment& exp) override;
  void compute_initial_outputs() override;
  fmu::StepResult do_step(double t_s, double h_s) override;
  void update_feedthrough_outputs() override;
  // The only hidden value is the time (named in error messages); outputs are declared variables.
  void save_state(fmu::StateWriter& w) const override { w.write_f64(time_s_); }
  void load_state(fmu::StateReader& r) override { time_s_ = r.read_f64(); }

  // The model's inputs from the current interface inputs (unit conversions applied).
  Inputs model_inputs() const;

 private:
  void evaluate_and_publish(const char* where);

  fmu::UnitContext ctx_;
  Parameters params_;
  double time_s_ = 0;

  // inputs, interface units (start values: the plant's steady state at the reference point
  // 1500 rpm, 110 mg, u_egr 0 %, u_vgt 75 %, so the unit alone reads 1000 ppm and 2.7 %)
  double p_im_kPa_ = 155.82;
  double T_1_K_ = 313.79;
  double x_r_ = 0.02661;
  double x_O_im_ = 0.2314;
  double X_Oe_ = 0.12405;
  double lambda_O_ = 2.2349;
  double W_eo_g_s_ = 276.89;
  double N_e_rpm_ = 1500;
  double w_inj_mg_ = 110;
  double soi_main_deg_btdc_ = 6;
  double p_rail_MPa_ = 150;

  // outputs
  double NOx_ppm_ = 0;
  double soot_pct_ = 0;
  double soot_mg_m3_ = 0;
  // diagnostics (outputs too, so a recorder sees them)
  double X_Ocyl_ = 0, T_tdc_K_ = 0, p_tdc_kPa_ = 0, dT_st_K_ = 0, theta50_deg_atdc_ = 0, T_pk_K_ = 0;
  double tau_res_ms_ = 0, S_f_ = 0, eta_ox_ = 0, m_s_mg_ = 0, tau_ox_ms_ = 0, excess_O2_ = 0;
};

}  // namespace dieselmpc::emissionsphysics
