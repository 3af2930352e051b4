// The DieselAirpath FMU: a thin FMI 2.0 Co-Simulation unit over the airpath library. Interface units of
// ../shared/DESIGN.md outside (kPa, %, g/s, rpm, MPa, mm3/stroke), SI inside.
#include <cmath>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>

#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/fuel_maps.hpp"
#include "dieselmpc/dieselairpath/input_policy.hpp"
#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/dieselairpath/smoke_limiter.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"
#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::airpath {

using namespace dieselmpc::fmu;

class DieselAirpathUnit final : public Unit {
  // Declared input ranges (N_e rpm, w_inj mg/stroke, u_egr %, u_vgt %) = the shipped parameter set's.
  static constexpr double kInputMin[4] = {500, 1, 0, 20};
  static constexpr double kInputMax[4] = {2000, 250, 100, 100};

 public:
  explicit DieselAirpathUnit(const UnitContext& ctx) : ctx_(ctx) {}

  ModelInfo model_info() const override {
    ModelInfo m;
    m.model_name = "DieselAirpath";
    m.model_identifier = "DieselAirpath";
    m.description =
        "Heavy-duty diesel airpath with EGR and VGT (Wahlstrom-Eriksson mean-value model, 8 states, SUNDIALS CVODE BDF) "
        "plus the ECU base maps of the fuel system and the ECU smoke limiter";
    m.author = "dieselmpc";
    m.version = "1.0";
    m.default_experiment.start_time_s = 0.0;
    // Alone, at its start inputs: 20 s on the operating point (2000 steps), not a whole cycle.
    m.default_experiment.stop_time_s = 20.0;
    m.default_experiment.step_size_s = 0.01;
    return m;
  }

  void declare(Declaration& d) override {
    // Parameters.
    d.string("parameter_file", parameter_file_).parameter()
        .description("engine parameter set: file name in resources/ or an absolute path");
    d.string("fuel_map_file", fuel_map_file_).parameter()
        .description("ECU fuel-system base maps: file name in resources/ or an absolute path");
    d.string("smoke_limiter_file", smoke_limiter_file_).parameter()
        .description("ECU smoke-limiter map lambda_min(N_e): file name in resources/ or an absolute path");
    d.boolean("smoke_limiter", smoke_limiter_).parameter()
        .description("ECU smoke limiter on: the injected fuel is limited so that the ECU's in-cylinder lambda "
                     "estimate (from maf, p_im, N_e) stays at or above lambda_min(N_e); false: injected = requested");
    d.real("rtol", rtol_).parameter().unit("1").range(1e-12, 1e-2)
        .description("CVODE relative tolerance; the absolute tolerances scale with it (1 Pa on the pressures at 1e-8, "
                     "10 Pa at the default 1e-7; a tighter fmi2SetupExperiment tolerance wins)");
    d.boolean("actuator_dynamics", actuator_dynamics_).parameter()
        .description("EGR (2nd order, overshoot) and VGT (1st order) actuator dynamics with transport delays; false: "
                     "actuators follow the commands at once");
    d.boolean("init_from_inputs", init_from_inputs_).parameter()
        .description("true: start at the steady state of the inputs at the end of initialization; false: at the "
                     "steady state of N_e_start, w_inj_start, u_egr_start, u_vgt_start");
    d.real("N_e_start", N_e_start_).parameter().unit("rpm").range(500, 2000).description("initial operating point: speed");
    d.real("w_inj_start", w_inj_start_).parameter().unit("mg/stroke").range(1, 250).description("initial operating point: fuel");
    d.real("u_egr_start", u_egr_start_).parameter().unit("%").range(0, 100).description("initial operating point: EGR valve");
    d.real("u_vgt_start", u_vgt_start_).parameter().unit("%").range(20, 100).description("initial operating point: VGT");
    // Inputs.
    // The declared ranges are the model's input ranges of the packed engine_parameters.txt (checked at
    // initialization); values outside are clamped into them, with one warning per excursion.
    d.real(signals::N_e, N_e_).input().unit("rpm").nominal(1000).range(kInputMin[0], kInputMax[0])
        .description("engine speed (clamped to 500..2000 rpm with a warning)");
    d.real(signals::w_inj, w_inj_).input().unit("mg/stroke").nominal(100).range(kInputMin[1], kInputMax[1])
        .description("requested fuel per cylinder and cycle (clamped to 1..250 mg with a warning; the ECU's smoke "
                     "limiter may inject less: w_inj_used)");
    d.real(signals::u_egr, u_egr_).input().unit("%").range(kInputMin[2], kInputMax[2])
        .description("EGR valve position, 0 = closed (clamped to 0..100 %)");
    d.real(signals::u_vgt, u_vgt_).input().unit("%").range(kInputMin[3], kInputMax[3])
        .description("VGT position, 100 = fully open (clamped to 20..100 %)");
    // Outputs. States only: no direct feedthrough. Through W_f and W_ei (fuel, speed) the cylinder-out
    // temperature, lambda, torque and the maps feed through at once; W_egr also on u_egr (no actuator dynamics).
    const std::vector<std::string> speed_fuel{signals::N_e, signals::w_inj};
    const std::vector<std::string> speed_fuel_egr{signals::N_e, signals::w_inj, signals::u_egr};
    d.real(signals::p_im, p_im_kPa_).output().unit("kPa").depends_on_nothing().description("intake manifold pressure");
    d.real(signals::p_em, p_em_kPa_).output().unit("kPa").depends_on_nothing().description("exhaust manifold pressure");
    d.real(signals::chi_egr, chi_egr_pct_).output().unit("%").depends_on(speed_fuel_egr)
        .description("EGR rate W_egr/(W_egr+W_c)");
    d.real(signals::maf, maf_gs_).output().unit("g/s").depends_on_nothing().description("fresh air mass flow (compressor)");
    d.real(signals::W_egr, W_egr_gs_).output().unit("g/s").depends_on(speed_fuel_egr).description("EGR mass flow");
    d.real(signals::lambda_O, lambda_O_).output().unit("1").depends_on(speed_fuel).description("oxygen-based air/fuel equivalence ratio");
    d.real(signals::x_O_im, x_O_im_).output().unit("1").depends_on_nothing().description("O2 mass fraction in the intake manifold");
    d.real(signals::T_em, T_em_K_).output().unit("K").depends_on(speed_fuel).description("exhaust manifold temperature");
    d.real(signals::n_t, n_t_rpm_).output().unit("rpm").depends_on_nothing().description("turbocharger speed");
    d.real(signals::M_e, M_e_Nm_).output().unit("N.m").depends_on(speed_fuel).description("brake torque");
    d.real(signals::p_rail, p_rail_MPa_).output().unit("MPa").depends_on(speed_fuel).description("rail pressure (ECU base map)");
    d.real(signals::soi_main, soi_main_deg_).output().unit("deg").depends_on(speed_fuel)
        .description("main injection timing, degrees before TDC (ECU base map)");
    d.real(signals::q_main, q_main_mm3_).output().unit("mm3/stroke").depends_on(speed_fuel).description("main injection quantity");
    d.real(signals::q_pilot, q_pilot_mm3_).output().unit("mm3/stroke").depends_on(speed_fuel).description("pilot injection quantity");
    d.real(signals::T_1, T_1_K_).output().unit("K").depends_on(speed_fuel).description("charge temperature at intake valve closing");
    d.real(signals::x_r, x_r_).output().unit("1").depends_on(speed_fuel).description("residual gas fraction");
    d.real(signals::X_Oe, X_Oe_).output().unit("1").depends_on(speed_fuel).description("O2 mass fraction of the cylinder-out gas");
    d.real("X_Oem", X_Oem_).output().unit("1").depends_on_nothing().description("O2 mass fraction in the exhaust manifold");
    d.real(signals::W_eo, W_eo_gs_).output().unit("g/s").depends_on(speed_fuel).description("cylinder-out mass flow");
    d.real("W_f", W_f_gs_).output().unit("g/s").depends_on(speed_fuel).description("fuel mass flow");
    d.real("T_e", T_e_K_).output().unit("K").depends_on(speed_fuel).description("cylinder-out temperature");
    d.real("N_e_used", N_e_used_).output().unit("rpm").depends_on({signals::N_e}).description("engine speed after clamping");
    d.real("w_inj_used", w_inj_used_).output().unit("mg/stroke").depends_on(speed_fuel)
        .description("injected fuel: the request after clamping and the ECU smoke limiter");
    d.real("w_inj_requested", w_inj_requested_).output().unit("mg/stroke").depends_on({signals::w_inj})
        .description("requested fuel after clamping to the plant's range (before the smoke limiter)");
    d.real("w_inj_smoke_max", w_inj_smoke_max_).output().unit("mg/stroke").depends_on({signals::N_e})
        .description("the smoke limiter's largest fuel at the current air (lambda estimate = lambda_min(N_e))");
    d.boolean("smoke_limiter_active", smoke_limiter_active_).output().depends_on(speed_fuel)
        .description("true while the smoke limiter cuts the requested fuel");
    d.real("u_egr_eff", u_egr_eff_).output().unit("%").depends_on({signals::u_egr}).description("effective EGR valve position");
    d.real("u_vgt_eff", u_vgt_eff_).output().unit("%").depends_on({signals::u_vgt}).description("effective VGT position");
    // At initialization every output is the steady state of the inputs (init_from_inputs) or of the start
    // point, with the engine and map files: declared, so an importer need not assume every known.
    const std::vector<std::string> initial{signals::N_e,         signals::w_inj,         signals::u_egr,           signals::u_vgt,
                                           "N_e_start",   "w_inj_start",   "u_egr_start",     "u_vgt_start",
                                           "init_from_inputs", "actuator_dynamics", "parameter_file",
                                           "fuel_map_file", "smoke_limiter", "smoke_limiter_file"};
    for (auto& bv : d.variables())
      if (bv.info.causality == Causality::output) bv.info.initial_depends_on = initial;
  }

  void enter_initialization_mode(const Experiment& exp) override {
    experiment_ = exp;
    load_resources();
  }

  void compute_initial_outputs() override {
    load_resources();
    const Inputs u0 = init_from_inputs_ ? clamp_inputs(0) : clamp_start_point();
    start_simulator(u0);
    ecu_command(u0);  // the limiter's outputs at the start
    publish(sim_->signals());
  }

  void exit_initialization_mode() override { compute_initial_outputs(); }

  StepResult do_step(double t_s, double h_s) override {
    if (!sim_) return StepResult::error("DieselAirpath: doStep before initialization");
    Inputs u;
    try {
      u = ecu_command(clamp_inputs(t_s), h_s);
    } catch (const InvalidInputError& e) {
      return StepResult::error(std::string("DieselAirpath: ") + e.what());
    }
    try {
      sim_->step(t_s + h_s, u);
    } catch (const SolverError& e) {
      publish_safely();
      StepResult r = StepResult::discard(std::string("DieselAirpath: ") + e.what());
      r.last_successful_time_s = sim_->time();
      return r;
    }
    publish(sim_->signals());
    return StepResult::ok();
  }

  void update_feedthrough_outputs() override {
    if (!sim_) return;
    const Inputs u = ecu_command(clamp_inputs(sim_->time()));
    Inputs seen = sim_->delayed_command();
    seen.N_e_rpm = u.N_e_rpm;
    seen.w_inj_mg = u.w_inj_mg;
    if (!actuator_dynamics_) {
      seen.u_egr_pct = u.u_egr_pct;
      seen.u_vgt_pct = u.u_vgt_pct;
    }
    Signals s;
    if (!evaluate(sim_->parameters(), model_options(), sim_->state(), seen, nullptr, &s))
      throw AirpathError("DieselAirpath: the model is undefined at the current state");
    publish(s);
  }

  void save_state(StateWriter& w) const override {
    w.write_bool(sim_ != nullptr);
    if (!sim_) return;
    const std::vector<double> snap = Simulator::serialize(sim_->snapshot());
    w.write_f64_array(snap);
    for (int e : policy_->excursions()) w.write_i64(e);
    w.write_f64(ecu_x_oim_);
    w.write_f64(ecu_p_im_prev_Pa_);
    w.write_f64(ecu_h_prev_s_);
  }

  void load_state(StateReader& r) override {
    if (!r.read_bool()) {
      sim_.reset();
      return;
    }
    const std::vector<double> snap = r.read_f64_array();
    std::array<int, 4> exc{};
    for (int& e : exc) e = static_cast<int>(r.read_i64());
    load_resources();
    if (!sim_) sim_ = std::make_unique<Simulator>(*params_, simulator_options());
    sim_->restore(Simulator::deserialize(snap));
    policy_->set_excursions(exc);
    ecu_x_oim_ = r.read_f64();
    ecu_p_im_prev_Pa_ = r.read_f64();
    ecu_h_prev_s_ = r.read_f64();
  }

 private:
  std::filesystem::path resolve(const std::string& name) const {
    const std::filesystem::path p(name);
    return p.is_absolute() ? p : ctx_.resource_dir / p;
  }

  void load_resources() {
    if (params_) return;
    params_ = load_parameters(resolve(parameter_file_).string());
    const Parameters& q = *params_;
    const double lo[4] = {q.N_e_min_rpm, q.w_inj_min_mg, q.u_egr_min_pct, q.u_vgt_min_pct};
    const double hi[4] = {q.N_e_max_rpm, q.w_inj_max_mg, q.u_egr_max_pct, q.u_vgt_max_pct};
    static const char* const names[4] = {signals::N_e, signals::w_inj, signals::u_egr, signals::u_vgt};
    for (int i = 0; i < 4; ++i)
      if (lo[i] != kInputMin[i] || hi[i] != kInputMax[i]) {
        std::ostringstream os;
        os << "DieselAirpath: " << parameter_file_ << ": input range of " << names[i] << " [" << lo[i] << ", "
           << hi[i] << "] differs from the declared [" << kInputMin[i] << ", " << kInputMax[i]
           << "]: values outside the declared range are clamped at fmi2SetReal, then the model clamps to its own";
        ctx_.logger->warning(os.str());
      }
    maps_ = FuelSystemMaps::load(resolve(fuel_map_file_).string(), params_->rho_fuel);
    smoke_map_ = SmokeLimiterMap::load(resolve(smoke_limiter_file_).string());
    policy_.emplace(*params_);
  }

  ModelOptions model_options() const { return ModelOptions{actuator_dynamics_, TemperatureModel::kFixedPoint}; }

  SimulatorOptions simulator_options() const {
    double rtol = rtol_;
    if (experiment_.tolerance_defined && experiment_.tolerance > 0 && experiment_.tolerance < rtol)
      rtol = experiment_.tolerance;
    SimulatorOptions o = options_for_tolerance(rtol);
    o.actuator_dynamics = actuator_dynamics_;
    return o;
  }

  Inputs clamp_inputs(double t_s) {
    InputPolicy::Result r = policy_->apply(Inputs{N_e_, w_inj_, u_egr_, u_vgt_}, t_s);
    for (const std::string& w : r.warnings) ctx_.logger->warning("DieselAirpath: " + w);
    return r.clamped;
  }

  Inputs clamp_start_point() const {
    InputPolicy start_policy(*params_);
    return start_policy.apply(Inputs{N_e_start_, w_inj_start_, u_egr_start_, u_vgt_start_}, 0).clamped;
  }

  // The start is the steady state with the smoke limiter acting (the injected fuel a fixed point of the limiter).
  void start_simulator(const Inputs& requested) {
    sim_ = std::make_unique<Simulator>(*params_, simulator_options());
    Inputs u0 = requested;
    if (smoke_limiter_) u0 = solve_smoke_limited_steady_state(*params_, *smoke_map_, requested).injected;
    ecu_x_oim_ = -1;  // set from the steady state by the first ecu_command
    const double res = sim_->initialize_at_steady_state(experiment_.start_time_s, u0);
    std::ostringstream os;
    os << "DieselAirpath: initialized at the steady state of N_e=" << u0.N_e_rpm << " rpm, w_inj=" << u0.w_inj_mg
       << " mg";
    if (u0.w_inj_mg != requested.w_inj_mg) os << " (smoke-limited from " << requested.w_inj_mg << " mg)";
    os << ", u_egr=" << u0.u_egr_pct << " %, u_vgt=" << u0.u_vgt_pct << " % (balance residual " << res << ")";
    ctx_.logger->event(os.str());
  }

  // The ECU: the smoke limiter on the clamped request, from what it measures at the current state (maf and
  // p_im are states; the speed is the current one) and its intake-oxygen observer. Remembers the result for
  // the outputs. With step_s > 0 (doStep) the observer then advances over the step with the injected fuel.
  Inputs ecu_command(const Inputs& requested, double step_s = 0) {
    Inputs u = requested;
    w_inj_requested_ = requested.w_inj_mg;
    smoke_limiter_active_ = false;
    w_inj_smoke_max_ = params_->w_inj_max_mg;
    if (!smoke_limiter_ || !sim_) return u;
    const Signals now = sim_->signals();
    if (!(ecu_x_oim_ >= 0)) {  // the ECU starts from the engine at rest (its observer's equilibrium)
      ecu_x_oim_ = now.X_Oim;
      ecu_p_im_prev_Pa_ = now.p_im_Pa;
      ecu_h_prev_s_ = 0;
    }
    const double dp_dt = ecu_h_prev_s_ > 0 ? (now.p_im_Pa - ecu_p_im_prev_Pa_) / ecu_h_prev_s_ : 0.0;
    const EcuMeasurement m{now.W_c, now.p_im_Pa, requested.N_e_rpm, dp_dt};
    const SmokeLimiterResult r = apply_smoke_limiter(*params_, *smoke_map_, m, requested.w_inj_mg, ecu_x_oim_);
    u.w_inj_mg = r.injected_mg;
    smoke_limiter_active_ = r.active;
    w_inj_smoke_max_ = std::min(r.limit_mg, params_->w_inj_max_mg);
    if (step_s > 0) {
      ecu_x_oim_ = ecu_intake_o2_step(*params_, m, ecu_x_oim_, u.w_inj_mg, step_s);
      ecu_p_im_prev_Pa_ = now.p_im_Pa;
      ecu_h_prev_s_ = step_s;
    }
    return u;
  }

  void publish_safely() {
    try {
      publish(sim_->signals());
    } catch (const std::exception&) {
      // Outputs keep their last values; the discard message says why.
    }
  }

  void publish(const Signals& s) {
    p_im_kPa_ = s.p_im_Pa * 1e-3;
    p_em_kPa_ = s.p_em_Pa * 1e-3;
    chi_egr_pct_ = 100.0 * s.W_egr / (s.W_egr + s.W_c);
    maf_gs_ = s.W_c * 1e3;
    W_egr_gs_ = s.W_egr * 1e3;
    lambda_O_ = s.lambda_O;
    x_O_im_ = s.X_Oim;
    T_em_K_ = s.T_em_K;
    n_t_rpm_ = s.n_t_rpm;
    M_e_Nm_ = s.M_e_Nm;
    T_1_K_ = s.T_1_K;
    x_r_ = s.x_r;
    X_Oe_ = s.X_Oe;
    X_Oem_ = s.X_Oem;
    W_eo_gs_ = s.W_eo * 1e3;
    W_f_gs_ = s.W_f * 1e3;
    T_e_K_ = s.T_e_K;
    N_e_used_ = s.N_e_rpm;
    w_inj_used_ = s.w_inj_mg;
    u_egr_eff_ = s.u_egr_eff_pct;
    u_vgt_eff_ = s.u_vgt_eff_pct;
    // The ECU's turbo-speed gradient (the model's exact d(omega_t)/dt; zero in steady state).
    const double dn_t_dt_rpm_s = (s.P_t_W - s.P_c_W) / (params_->J_t * s.omega_t_radps) * 60.0 / (2.0 * std::numbers::pi);
    const FuelSystemCommand c = maps_->evaluate(s.N_e_rpm, s.w_inj_mg, dn_t_dt_rpm_s);
    p_rail_MPa_ = c.p_rail_MPa;
    soi_main_deg_ = c.soi_main_degBTDC;
    q_main_mm3_ = c.q_main_mm3;
    q_pilot_mm3_ = c.q_pilot_mm3;
  }

  UnitContext ctx_;
  Experiment experiment_;
  std::optional<Parameters> params_;
  std::optional<FuelSystemMaps> maps_;
  std::optional<SmokeLimiterMap> smoke_map_;
  std::optional<InputPolicy> policy_;
  std::unique_ptr<Simulator> sim_;

  // parameters
  std::string parameter_file_ = "engine_parameters.txt";
  std::string fuel_map_file_ = "fuel_system_maps.csv";
  std::string smoke_limiter_file_ = "smoke_limiter.csv";
  bool smoke_limiter_ = true;
  // 1e-7 by the closed-loop tolerance study (docs/dieselairpath.md, issue 16): against the tightest run (1e-11)
  // p99 0.78 kPa p_im, 1.65 %-points chi_egr, 34.5 ppm NOx, every study table cell within 0.375 %-points,
  // a fifth less plant CPU than 1e-8 in the WHTC closed loop. The library's SimulatorOptions keep 1e-8.
  double rtol_ = 1e-7;
  bool actuator_dynamics_ = true;
  bool init_from_inputs_ = true;
  double N_e_start_ = 1500, w_inj_start_ = 110, u_egr_start_ = 0, u_vgt_start_ = 75;
  // inputs
  double N_e_ = 1500, w_inj_ = 110, u_egr_ = 0, u_vgt_ = 75;
  // outputs
  double p_im_kPa_ = 0, p_em_kPa_ = 0, chi_egr_pct_ = 0, maf_gs_ = 0, W_egr_gs_ = 0, lambda_O_ = 0, x_O_im_ = 0;
  double T_em_K_ = 0, n_t_rpm_ = 0, M_e_Nm_ = 0, p_rail_MPa_ = 0, soi_main_deg_ = 0, q_main_mm3_ = 0, q_pilot_mm3_ = 0;
  double T_1_K_ = 0, x_r_ = 0, X_Oe_ = 0, X_Oem_ = 0, W_eo_gs_ = 0, W_f_gs_ = 0, T_e_K_ = 0;
  double N_e_used_ = 0, w_inj_used_ = 0, u_egr_eff_ = 0, u_vgt_eff_ = 0;
  double w_inj_requested_ = 0, w_inj_smoke_max_ = 0;
  bool smoke_limiter_active_ = false;
  // The ECU's intake O2 observer and its last p_im sample (part of the FMU state); x < 0: not started.
  double ecu_x_oim_ = -1, ecu_p_im_prev_Pa_ = 0, ecu_h_prev_s_ = 0;
};

}  // namespace dieselmpc::airpath

DIESELMPC_FMU_UNIT(dieselmpc::airpath::DieselAirpathUnit)
