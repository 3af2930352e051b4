#include "emissions_physics_unit.hpp"

#include <cstdio>
#include <string>
#include <vector>

#include "dieselmpc/emissionsphysics/errors.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"
#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::emissionsphysics {

EmissionsPhysicsUnit::EmissionsPhysicsUnit(const fmu::UnitContext& ctx) : ctx_(ctx) {}

fmu::ModelInfo EmissionsPhysicsUnit::model_info() const {
  fmu::ModelInfo m;
  m.model_name = "EmissionsPhysics";
  m.model_identifier = "EmissionsPhysics";
  m.description =
      "Virtual test cell: physics-based engine-out NOx and soot (quasi-static per cycle; extended Zeldovich "
      "structure, two-step soot) from the airpath plant's signals, injection timing and rail pressure. Calibrated for "
      "the DieselAirpath engine (C_N, A_f: 1000 ppm and 8 mg/m^3 at its reference point, r_c, n_cyl of that engine): "
      "on another engine recalibrate them or leave the unit out (dieselmpc retarget leaves it out)";
  m.author = "dieselmpc";
  m.version = "1.0";
  m.default_experiment.start_time_s = 0.0;
  m.default_experiment.stop_time_s = 10.0;  // quasi-static: any interval; 1000 steps at its inputs
  m.default_experiment.step_size_s = 0.01;
  m.can_get_and_set_fmu_state = true;  // stateless: the declared variables are everything
  m.can_handle_variable_communication_step_size = true;
  return m;
}

void EmissionsPhysicsUnit::declare(fmu::Declaration& d) {
  using R = InputRanges;
  // Parameters: engine constants (must match the plant) and the model's calibration.
  d.real("r_c", params_.r_c).parameter().unit("1").min(1.0001).description("compression ratio");
  d.real("n_cyl", params_.n_cyl).parameter().unit("1").min(1).description("number of cylinders");
  d.real("AFs", params_.AFs).parameter().unit("1").min(1).description("stoichiometric air/fuel ratio");
  d.real("X_Oc", params_.X_Oc).parameter().unit("1").range(0.01, 1).description("O2 mass fraction of air");
  d.real("C_N", params_.C_N).parameter().unit("1").min(0)
      .description("NOx calibration constant (1000 ppm at the DieselAirpath engine's reference point), ppm/(bar^0.5 s)");
  d.real("E_N", params_.E_N_K).parameter().unit("K").min(0).description("effective NOx activation temperature");
  d.real("A_f", params_.A_f).parameter().unit("1").min(0)
      .description("soot calibration constant (8 mg/m^3 at the DieselAirpath engine's reference point)");
  d.real("ignition_delay", params_.ignition_delay_deg).parameter().unit("deg").min(0)
      .description("crank angle from start of injection to ignition");
  d.real("burn_to_50", params_.burn_to_50_deg).parameter().unit("deg").min(0)
      .description("crank angle from ignition to 50 % burned");
  d.real("nox_p_rail_exponent", params_.nox_p_rail_exponent).parameter().unit("1")
      .description("NOx ~ (p_rail/1500 bar)^exponent");
  d.real("soot_p_rail_exponent", params_.soot_p_rail_exponent).parameter().unit("1")
      .description("soot formation ~ (p_rail/1500 bar)^exponent");
  d.real("L_opacimeter", params_.L_opacimeter_m).parameter().unit("m").min(1e-6)
      .description("effective optical length of the opacimeter");

  // Inputs: the plant's outputs.
  d.real(signals::p_im, p_im_kPa_).input().unit("kPa").range(R::p_im_Pa_min * 1e-3, R::p_im_Pa_max * 1e-3)
      .description("intake manifold pressure");
  d.real(signals::T_1, T_1_K_).input().unit("K").range(R::T_1_K_min, R::T_1_K_max)
      .description("cylinder charge temperature at intake valve closing");
  d.real(signals::x_r, x_r_).input().unit("1").range(0, 1).description("residual gas fraction");
  d.real(signals::x_O_im, x_O_im_).input().unit("1").range(0, 1).description("O2 mass fraction in the intake manifold");
  d.real(signals::X_Oe, X_Oe_).input().unit("1").range(0, 1).description("O2 mass fraction of the cylinder-out gas");
  d.real(signals::lambda_O, lambda_O_).input().unit("1").range(R::lambda_O_min, R::lambda_O_max)
      .description("oxygen-based air/fuel equivalence ratio");
  d.real(signals::W_eo, W_eo_g_s_).input().unit("g/s").range(R::W_eo_kg_s_min * 1e3, R::W_eo_kg_s_max * 1e3)
      .description("cylinder-out mass flow");
  d.real(signals::N_e, N_e_rpm_).input().unit("rpm").range(R::n_e_rpm_min, R::n_e_rpm_max).description("engine speed");
  d.real(signals::w_inj, w_inj_mg_).input().unit("mg/stroke").range(R::u_delta_mg_min, R::u_delta_mg_max)
      .description("injected fuel per cylinder and cycle");
  d.real(signals::soi_main, soi_main_deg_btdc_).input().unit("deg")
      .range(units::soi_main_deg_btdc_from_theta_soi_deg_atdc(R::theta_soi_deg_max),
             units::soi_main_deg_btdc_from_theta_soi_deg_atdc(R::theta_soi_deg_min))
      .description("start of main injection, degrees BEFORE TDC (positive = advanced)");
  d.real(signals::p_rail, p_rail_MPa_).input().unit("MPa")
      .range(units::p_rail_MPa_from_bar(R::p_rail_bar_min), units::p_rail_MPa_from_bar(R::p_rail_bar_max))
      .description("common-rail pressure");

  // Outputs, with their direct dependencies on the inputs.
  const std::vector<std::string> all = {signals::p_im, signals::T_1,  signals::x_r,  signals::x_O_im,   signals::X_Oe,  signals::lambda_O,
                                        signals::W_eo, signals::N_e, signals::w_inj, signals::soi_main, signals::p_rail};
  const std::vector<std::string> o2 = {signals::x_r, signals::x_O_im, signals::X_Oe};
  const std::vector<std::string> t_pk = {signals::T_1, signals::x_r, signals::x_O_im, signals::X_Oe, signals::soi_main};
  d.real(signals::NOx, NOx_ppm_).output().unit("ppm")
      .depends_on({signals::p_im, signals::T_1, signals::x_r, signals::x_O_im, signals::X_Oe, signals::lambda_O, signals::N_e, signals::soi_main, signals::p_rail})
      .description("engine-out NOx at the cylinder (no sensor dynamics)");
  d.real(signals::soot, soot_pct_).output().unit("%").depends_on(all)
      .description("engine-out smoke opacity at the cylinder (no sensor dynamics)");
  d.real("soot_mg_m3", soot_mg_m3_).output().unit("mg/m3").depends_on(all)
      .description("engine-out soot mass concentration [mg/m^3]");
  d.real("X_Ocyl", X_Ocyl_).output().unit("1").depends_on(o2).description("in-cylinder O2 mass fraction");
  d.real("T_tdc", T_tdc_K_).output().unit("K").depends_on({signals::T_1}).description("motored temperature at TDC");
  d.real("p_tdc", p_tdc_kPa_).output().unit("kPa").depends_on({signals::p_im}).description("motored pressure at TDC");
  d.real("dT_st", dT_st_K_).output().unit("K").depends_on(o2).description("stoichiometric flame temperature rise");
  d.real("theta50", theta50_deg_atdc_).output().unit("deg").depends_on({signals::soi_main})
      .description("50 % burn angle, degrees AFTER TDC");
  d.real("T_pk", T_pk_K_).output().unit("K").depends_on(t_pk).description("peak burned-gas temperature");
  d.real("tau_res", tau_res_ms_).output().unit("ms").depends_on({signals::N_e, signals::soi_main})
      .description("NOx residence time");
  d.real("S_f", S_f_).output().unit("1")
      .depends_on({signals::p_im, signals::T_1, signals::x_r, signals::x_O_im, signals::X_Oe, signals::w_inj, signals::soi_main, signals::p_rail})
      .description("soot formation term [mg bar^0.5]");
  d.real("eta_ox", eta_ox_).output().unit("1").depends_on({signals::x_r, signals::x_O_im, signals::X_Oe, signals::lambda_O, signals::N_e, signals::soi_main})
      .description("soot oxidation efficiency");
  d.real("m_s", m_s_mg_).output().unit("mg")
      .depends_on({signals::p_im, signals::T_1, signals::x_r, signals::x_O_im, signals::X_Oe, signals::lambda_O, signals::N_e, signals::w_inj, signals::soi_main, signals::p_rail})
      .description("engine-out soot per cylinder and cycle");
  d.real("tau_ox", tau_ox_ms_).output().unit("ms").depends_on({signals::N_e, signals::soi_main}).description("soot oxidation time");
  d.real("excess_O2", excess_O2_).output().unit("1").depends_on({signals::x_r, signals::x_O_im, signals::X_Oe, signals::lambda_O})
      .description("excess O2 of the soot oxidation, (1 - 1/lambda_O) X_Ocyl / X_Oc");
  // Quasi-static: at initialization each output is the same function of the same inputs.
  for (auto& bv : d.variables())
    if (bv.info.causality == fmu::Causality::output && bv.info.depends_on)
      bv.info.initial_depends_on = bv.info.depends_on;
}

void EmissionsPhysicsUnit::enter_initialization_mode(const fmu::Experiment& exp) {
  time_s_ = exp.start_time_s;
  validate(params_);
}

Inputs EmissionsPhysicsUnit::model_inputs() const {
  Inputs in;
  in.p_im_Pa = units::Pa_from_kPa(p_im_kPa_);
  in.T_1_K = T_1_K_;
  in.x_r = x_r_;
  in.X_Oim = x_O_im_;
  in.X_Oe = X_Oe_;
  in.lambda_O = lambda_O_;
  in.W_eo_kg_s = units::kg_s_from_g_s(W_eo_g_s_);
  in.n_e_rpm = N_e_rpm_;
  in.u_delta_mg = w_inj_mg_;
  in.theta_soi_deg_atdc = units::theta_soi_deg_atdc_from_soi_main_deg_btdc(soi_main_deg_btdc_);
  in.p_rail_bar = units::p_rail_bar_from_MPa(p_rail_MPa_);
  return in;
}

void EmissionsPhysicsUnit::evaluate_and_publish(const char* where) {
  char ctx[96];
  std::snprintf(ctx, sizeof ctx, "t = %.9g s (%s)", time_s_, where);
  const Outputs o = evaluate(params_, model_inputs(), ctx);
  NOx_ppm_ = o.NOx_ppm;
  soot_pct_ = o.opacity_pct;
  soot_mg_m3_ = o.soot_mg_m3;
  X_Ocyl_ = o.X_Ocyl;
  T_tdc_K_ = o.T_tdc_K;
  p_tdc_kPa_ = units::kPa_from_Pa(o.p_tdc_Pa);
  dT_st_K_ = o.dT_st_K;
  theta50_deg_atdc_ = o.theta50_deg_atdc;
  T_pk_K_ = o.T_pk_K;
  tau_res_ms_ = 1e3 * o.tau_res_s;
  S_f_ = o.S_f;
  eta_ox_ = o.eta_ox;
  m_s_mg_ = o.m_s_mg;
  tau_ox_ms_ = 1e3 * o.tau_ox_s;
  excess_O2_ = o.excess_O2;
}

void EmissionsPhysicsUnit::compute_initial_outputs() { evaluate_and_publish("initialization"); }

void EmissionsPhysicsUnit::update_feedthrough_outputs() { evaluate_and_publish("inputs set between steps"); }

fmu::StepResult EmissionsPhysicsUnit::do_step(double t_s, double h_s) {
  // Quasi-static: the outputs at t + h are the model at the inputs held over the step.
  time_s_ = t_s + h_s;
  try {
    evaluate_and_publish("end of doStep");
  } catch (const EmissionsPhysicsError& e) {
    return fmu::StepResult::error(e.what());
  }
  return fmu::StepResult::ok();
}

}  // namespace dieselmpc::emissionsphysics

DIESELMPC_FMU_UNIT(dieselmpc::emissionsphysics::EmissionsPhysicsUnit)
