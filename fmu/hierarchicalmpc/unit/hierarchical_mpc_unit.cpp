// The HierarchicalMPC FMU: a thin FMI 2.0 Co-Simulation unit over HierarchicalController (EMPC over the
// airpath MPC). Interface and parameter names of ../shared/DESIGN.md; the timing contract, the declared
// dependencies and the tunings are explained in docs/hierarchicalmpc.md ("The FMU").
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/hierarchicalmpc/airpath_parameters.hpp"
#include "dieselmpc/hierarchicalmpc/hierarchical_controller.hpp"
#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::hierarchicalmpc {

using namespace dieselmpc::fmu;

class HierarchicalMpcUnit final : public Unit {
 public:
  // Parameters start at the library's defaults (tuning EMPC-A): the declaration binds the members of
  // parameters_ itself, so the start values are those of ControllerParameters.
  explicit HierarchicalMpcUnit(const UnitContext& ctx) : ctx_(ctx) {}

  ModelInfo model_info() const override {
    ModelInfo m;
    m.model_name = "HierarchicalMPC";
    m.model_identifier = "HierarchicalMPC";
    m.description =
        "Hierarchical diesel-engine controller: economic MPC (NOx, soot limit, fuel) adjusting the p_im, EGR-rate and "
        "fuel targets of a feedforward + rate-based feedback airpath MPC on EGR valve and VGT (LPV models, own "
        "interior-point QP solver)";
    m.author = "dieselmpc";
    m.version = "1.0";
    m.default_experiment.start_time_s = 0.0;
    m.default_experiment.stop_time_s = 10.0;  // 100 EMPC samples at its start inputs
    m.default_experiment.step_size_s = 0.05;  // = Ts_airpath (any step works: docs/hierarchicalmpc.md 9.3)
    m.can_get_and_set_fmu_state = true;
    m.can_handle_variable_communication_step_size = true;  // any step: the loops sample at their own instants
    return m;
  }

  void declare(Declaration& d) override {
    parameters_bound_.clear();
    // Parameters: bound to the library's ControllerParameters (and the two file names).
    parameter(d, "empc_enabled", parameters_.empc_enabled)
        .description("true: the EMPC adjusts the targets; false: the paper's baseline (look-up targets, fuel as "
                     "demanded)");
    parameter(d, "alpha", parameters_.empc.alpha).unit("1/kPa2").min(0).description("EMPC weight on (p_im_trg - p_im_adj)^2 [1/kPa^2]");
    parameter(d, "beta", parameters_.empc.beta).unit("1/%2").min(0).description("EMPC weight on (chi_egr_trg - chi_egr_adj)^2 [1/%^2]");
    parameter(d, "gamma", parameters_.empc.gamma).unit("1/mg").min(0).description("EMPC weight on the fuel cut w_inj_trg - w_inj_adj [1/mg]");
    parameter(d, "eta", parameters_.empc.eta).unit("1/ppm").min(0).description("EMPC weight on predicted NOx [1/ppm]");
    parameter(d, "zeta", parameters_.empc.zeta).unit("1/%").min(0).description("EMPC weight on the soot-limit slack [1/%]");
    parameter(d, "R_p_im", parameters_.empc.R(0)).unit("1").min(0)
        .description("EMPC weight on the normalised rate of p_im_adj (dimensionless)");
    parameter(d, "R_chi_egr", parameters_.empc.R(1)).unit("1").min(0)
        .description("EMPC weight on the normalised rate of chi_egr_adj (dimensionless)");
    parameter(d, "R_w_inj", parameters_.empc.R(2)).unit("1").min(0)
        .description("EMPC weight on the normalised rate of w_inj_adj (dimensionless)");
    parameter(d, "soot_limit_enabled", parameters_.empc.soot_limit_enabled)
        .description("soft soot constraint soot <= soot_max + slack over the EMPC horizon");
    parameter(d, "soot_max", parameters_.empc.soot_max_pct).unit("%").min(0).description("soot (opacity) limit of the EMPC");
    parameter(d, "soot_fuel_min_fraction", parameters_.empc.soot_fuel_min_fraction).unit("1").min(0.01).max(1)
        .description("EMPC fuel authority of the soot limit: when the soot limit is not met with w_inj_adj >= 0.9 "
                     "w_inj_trg (the paper's bound), the sample is solved again with w_inj_adj >= this * w_inj_trg");
    parameter(d, "soot_margin_rms", parameters_.empc.soot_margin_rms).unit("1").min(0)
        .description("EMPC soot constraint tightened by this many one-step RMS residuals of the LPV soot model at the "
                     "operating point (0: soot_max as it is)");
    parameter(d, "predict_airpath_lag", parameters_.empc.predict_airpath_lag)
        .description("EMPC predicts the emissions from the actual p_im, chi_egr approaching its targets with the "
                     "airpath model's poles (false: the paper's reading, actual = target at once)");
    parameter(d, "free_response_from_model", parameters_.empc.free_response_from_model)
        .description("EMPC free response from the model's own predicted increment (false: the paper's, the measured "
                     "increment of NOx and soot extrapolated over the horizon)");
    parameter(d, "soot_fuel_release_on_prediction", parameters_.empc.soot_fuel_release_on_prediction)
        .description("the soot limit's fuel authority is released whenever the plan needs soot slack (false: only "
                     "while the measured soot is also above the tightened limit)");
    parameter(d, "N_empc", parameters_.empc.horizon).min(1).max(200).description("EMPC horizon (samples)");
    parameter(d, "N_empc_cost", parameters_.empc.prediction_horizon).min(0).max(1000)
        .description("EMPC prediction horizon of the cost (samples): the stage cost summed over it with the plan held "
                     "after N_empc moves; 0 or <= N_empc: N_empc (the paper's)");
    parameter(d, "Ts_empc", parameters_.empc.sample_time_s).unit("s").min(1e-4)
        .description("EMPC sample time (must equal the LPV table's emissions sample time)");
    parameter(d, "N_airpath", parameters_.airpath.horizon).min(1).max(200).description("airpath MPC horizon (samples)");
    parameter(d, "Ts_airpath", parameters_.airpath.sample_time_s).unit("s").min(1e-4)
        .description("airpath MPC sample time (must equal the LPV table's airpath sample time)");
    parameter(d, "lpv_file", lpv_file_)
        .description("LPV table (dieselmpc-lpv 3, 2 or 1): file name in resources/ or an absolute path");
    parameter(d, "targets_file", targets_file_)
        .description("baseline calibration with p_im_trg, chi_egr_trg over (N_e, w_inj): file name in resources/ or "
                     "an absolute path");
    // Inputs: the controller's Measurements and the fuel demand.
    // Declared ranges, clamped into by the adapter with one warning per excursion: speed and fuel = the LPV
    // grid's and the plant's (fuel from 0: motoring), measurements their physical ranges.
    d.real(signals::N_e, measurements_.N_e_rpm).input().unit("rpm").nominal(1000).range(500, 2000).description("engine speed");
    d.real(signals::w_inj_trg, w_inj_trg_mg_).input().unit("mg/stroke").nominal(100).range(0, 250)
        .description("fuel demand per cylinder and cycle");
    d.real(signals::p_im, measurements_.p_im_kPa).input().unit("kPa").nominal(100).range(10, 2000)
        .description("measured intake manifold pressure");
    d.real(signals::chi_egr, measurements_.chi_egr_pct).input().unit("%").range(0, 100).description("measured EGR rate");
    d.real(signals::NOx, measurements_.NOx_ppm).input().unit("ppm").nominal(100).range(0, 10000)
        .description("measured engine-out NOx");
    d.real(signals::soot, measurements_.soot_pct).input().unit("%").range(0, 100).description("measured smoke opacity");
    // Outputs: the controller's Commands and Diagnostics, published as they are. The loops sample their
    // inputs at the start of a communication step and publish at its end (strictly proper): commands and diagnostics depend on no input. The look-up targets are a static map
    // of (N_e, w_inj_trg), the baseline hands them and the fuel demand straight through, and between EMPC
    // samples w_inj_adj is clamped into the band of the current demand: those feed through.
    const std::vector<std::string> schedule{signals::N_e, signals::w_inj_trg};
    // At initialization the commands are the baseline calibration's positions and the targets its look-up at
    // (N_e, w_inj_trg), the fuel the demand; the diagnostics start at their constants.
    const std::vector<std::string> initial_schedule{signals::N_e, signals::w_inj_trg, "targets_file"};
    d.real(signals::u_egr, commands_.u_egr_pct).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing().description("EGR valve command, 0 = closed");
    d.real(signals::u_vgt, commands_.u_vgt_pct).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing()
        .description("VGT command, % open (100 = fully open)");
    d.real(signals::w_inj_adj, commands_.w_inj_adj_mg).output().initial_depends_on({signals::w_inj_trg}).unit("mg/stroke").depends_on({signals::w_inj_trg})
        .description("fuel command (EMPC-adjusted, within [0.9, 1] w_inj_trg)");
    d.real(signals::p_im_trg, commands_.p_im_trg_kPa).output().initial_depends_on(initial_schedule).unit("kPa").depends_on(schedule).description("look-up p_im target");
    d.real(signals::chi_egr_trg, commands_.chi_egr_trg_pct).output().initial_depends_on(initial_schedule).unit("%").depends_on(schedule).description("look-up EGR-rate target");
    d.real(signals::p_im_adj, commands_.p_im_adj_kPa).output().initial_depends_on(initial_schedule).unit("kPa").depends_on(schedule)
        .description("EMPC-adjusted p_im target tracked by the airpath MPC");
    d.real(signals::chi_egr_adj, commands_.chi_egr_adj_pct).output().initial_depends_on(initial_schedule).unit("%").depends_on(schedule)
        .description("EMPC-adjusted EGR-rate target tracked by the airpath MPC");
    d.integer("empc_status", diagnostics_.empc_status).output().initial_depends_on({}).depends_on_nothing()
        .description("EMPC QP status: 0 optimal, 1 iteration limit, 2 primal infeasible, 3 dual infeasible, 4 "
                     "numerical failure, 5 invalid input");
    d.integer("empc_iterations", diagnostics_.empc_iterations).output().initial_depends_on({}).depends_on_nothing().description("EMPC QP iterations");
    d.real("soot_slack", diagnostics_.soot_slack_pct).output().initial_depends_on({}).unit("%").depends_on_nothing()
        .description("largest soot-limit slack of the EMPC solution");
    d.boolean("empc_fallback", diagnostics_.empc_fallback).output().initial_depends_on({}).depends_on_nothing()
        .description("the last EMPC sample applied the look-up targets (QP failure or invalid input)");
    d.integer("empc_fallback_count", diagnostics_.empc_fallback_count).output().initial_depends_on({}).depends_on_nothing()
        .description("EMPC fallbacks since the start");
    d.integer("airpath_ff_status", diagnostics_.airpath_ff_status).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath feedforward QP status (codes as empc_status)");
    d.integer("airpath_fb_status", diagnostics_.airpath_fb_status).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath feedback QP status (codes as empc_status)");
    d.integer("airpath_iterations", diagnostics_.airpath_iterations).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath QP iterations (feedforward + feedback)");
    d.boolean("airpath_fallback", diagnostics_.airpath_fallback).output().initial_depends_on({}).depends_on_nothing()
        .description("the last airpath sample held a part of the command (QP failure or invalid input)");
    d.integer("airpath_fallback_count", diagnostics_.airpath_fallback_count).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath fallbacks since the start");
    d.real("u_egr_ff", diagnostics_.u_egr_ff_pct).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing()
        .description("feedforward part of the EGR command (u_egr - u_egr_ff is the feedback's)");
    d.real("u_vgt_ff", diagnostics_.u_vgt_ff_pct).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing()
        .description("feedforward part of the VGT command, % open");
    d.boolean("airpath_limited", diagnostics_.airpath_limited).output().initial_depends_on({}).depends_on_nothing()
        .description("an actuator command sits at its position limit: the adjusted targets may be out of reach");
    // The airpath MPC's weights and rate limits (issue 14 item 3), from the library's table and bound to
    // parameters_.airpath; declared last so the value references above stay what they were.
    for (const AirpathParameter& a : airpath_parameters())
      parameter(d, a.name, a.bind(parameters_.airpath)).unit(a.unit).min(a.min).description(a.description);
  }

  void enter_initialization_mode(const Experiment&) override { build(); }

  void compute_initial_outputs() override {
    build();
    controller_->reset();
    const Targets trg = targets();
    // The airpath starts from the baseline calibration's actuator positions at the initial operating point,
    // the steady state the plant initialises to when it receives them.
    const double N_e_rpm = measurements_.N_e_rpm;
    controller_->set_initial_actuators(calibration_->u_egr_pct(N_e_rpm, w_inj_trg_mg_),
                                       calibration_->u_vgt_pct(N_e_rpm, w_inj_trg_mg_));
    commands_.u_egr_pct = calibration_->u_egr_pct(N_e_rpm, w_inj_trg_mg_);
    commands_.u_vgt_pct = calibration_->u_vgt_pct(N_e_rpm, w_inj_trg_mg_);
    commands_.w_inj_adj_mg = trg.w_inj_trg_mg;
    commands_.p_im_trg_kPa = commands_.p_im_adj_kPa = trg.p_im_trg_kPa;
    commands_.chi_egr_trg_pct = commands_.chi_egr_adj_pct = trg.chi_egr_trg_pct;
    held_w_inj_adj_ = commands_.w_inj_adj_mg;
    diagnostics_ = Diagnostics{};
    diagnostics_.u_egr_ff_pct = commands_.u_egr_pct;
    diagnostics_.u_vgt_ff_pct = commands_.u_vgt_pct;
  }

  StepResult do_step(double t_s, double h_s) override {
    if (!controller_) return StepResult::error("HierarchicalMPC: doStep before initialization");
    const double Ts_airpath = parameters_.airpath.sample_time_s;
    if (!(h_s <= Ts_airpath * (1 + 1e-6)) && !warned_coarse_) {
      warned_coarse_ = true;
      std::ostringstream os;
      os << "HierarchicalMPC: communication step " << h_s << " s is longer than Ts_airpath = " << Ts_airpath
         << " s: both loops still sample at their own rates, but on the measurements of the step's start, held "
            "over the step; use a step <= Ts_airpath for measurements at every sample";
      ctx_.logger->warning(os.str());
    }
    const auto empc_fallbacks = controller_->output().diagnostics.empc_fallback_count;
    const auto air_fallbacks = controller_->output().diagnostics.airpath_fallback_count;
    const ControllerOutput& out = controller_->step(t_s, h_s, measurements_, targets());
    commands_ = out.commands;
    diagnostics_ = out.diagnostics;
    held_w_inj_adj_ = commands_.w_inj_adj_mg;
    const bool new_fallback = out.diagnostics.empc_fallback_count > empc_fallbacks ||
                              out.diagnostics.airpath_fallback_count > air_fallbacks;
    if (new_fallback) return StepResult::warning(std::string("HierarchicalMPC: ") + out.diagnostics.message);
    return StepResult::ok();
  }

  void update_feedthrough_outputs() override {
    if (!controller_) return;
    const Targets trg = targets();
    commands_.p_im_trg_kPa = trg.p_im_trg_kPa;
    commands_.chi_egr_trg_pct = trg.chi_egr_trg_pct;
    if (!parameters_.empc_enabled) {
      commands_.p_im_adj_kPa = trg.p_im_trg_kPa;
      commands_.chi_egr_adj_pct = trg.chi_egr_trg_pct;
      commands_.w_inj_adj_mg = trg.w_inj_trg_mg;
    } else {
      // As the controller does between EMPC samples: never more fuel than demanded, nor below the band.
      const EmpcParameters& e = controller_->parameters().empc;
      commands_.w_inj_adj_mg = std::clamp(held_w_inj_adj_, e.fuel_floor_fraction() * trg.w_inj_trg_mg,
                              e.fuel_max_fraction * trg.w_inj_trg_mg);
    }
  }

  // The QP solve times measure the host, so they are not outputs (a replay could not repeat them): each
  // instance reports its own at the end, as an event (enable logEvents to see it).
  void terminate() override {
    if (!controller_) return;
    auto line = [](const char* what, const SolveTimeStatistics& s) {
      std::ostringstream os;
      os.precision(3);
      os << what << " " << s.samples << " samples, total " << s.total_s << " s, mean "
         << (s.samples ? 1e6 * s.total_s / double(s.samples) : 0.0) << " us, max " << 1e6 * s.max_s << " us";
      return os.str();
    };
    ctx_.logger->event("HierarchicalMPC: QP solve times (wall clock) of this instance: " +
                       line("EMPC", controller_->empc_solve_times()) + "; " +
                       line("airpath FF + FB", controller_->airpath_solve_times()));
  }

  void save_state(StateWriter& w) const override {
    w.write_bool(warned_coarse_);
    w.write_f64(held_w_inj_adj_);
    w.write_bool(controller_ != nullptr);
    if (controller_) w.write_f64_array(controller_->save_state());
  }

  void load_state(StateReader& r) override {
    warned_coarse_ = r.read_bool();
    held_w_inj_adj_ = r.read_f64();
    const bool has_controller = r.read_bool();
    if (!has_controller) {
      controller_.reset();
      return;
    }
    const std::vector<double> s = r.read_f64_array();
    build();  // a fresh instance or another process: parameters are restored by now, reload the tables
    controller_->restore_state(s);
  }

 private:
  std::filesystem::path resolve(const std::string& name) const {
    const std::filesystem::path p(name);
    return p.is_absolute() ? p : ctx_.resource_dir / p;
  }

  // Loads the tables and builds the controller from the current parameters (once; parameters are fixed).
  void build() {
    const std::string sig = parameter_signature();
    if (controller_ && sig == built_signature_) return;
    controller_.reset();
    if (lpv_file_.empty()) throw ParameterError("HierarchicalMPC: parameter lpv_file is empty");
    if (targets_file_.empty()) throw ParameterError("HierarchicalMPC: parameter targets_file is empty");
    const std::filesystem::path lpv = resolve(lpv_file_), trg = resolve(targets_file_);
    if (!std::filesystem::is_regular_file(lpv))
      throw ParameterError("HierarchicalMPC: lpv_file '" + lpv_file_ + "': no such file (" + lpv.string() + ")");
    if (!std::filesystem::is_regular_file(trg))
      throw ParameterError("HierarchicalMPC: targets_file '" + targets_file_ + "': no such file (" + trg.string() +
                           ")");
    LpvTable table = read_lpv_table_file(lpv.string());
    auto cal = std::make_unique<calibrate::BaselineCalibration>(calibrate::BaselineCalibration::load(trg));
    for (const auto& [i, j] : table.unstable_points())
      ctx_.logger->warning("HierarchicalMPC: " + lpv.string() + ": the model at grid point (" + std::to_string(i) +
                           ", " + std::to_string(j) + ") is unstable (spectral radius >= 1)");
    try {
      parameters_.empc.validate();
      parameters_.airpath.validate();
      controller_ = std::make_unique<HierarchicalController>(std::move(table), parameters_);
    } catch (const std::exception& e) {
      throw ParameterError(std::string("HierarchicalMPC: ") + e.what() + " (lpv_file " + lpv.string() + ")");
    }
    calibration_ = std::move(cal);
    built_signature_ = sig;
  }

  // Declares a parameter bound to `member` and remembers the binding for parameter_signature().
  template <class T>
  VariableBuilder parameter(Declaration& d, const char* name, T& member) {
    parameters_bound_.emplace_back(&member);
    if constexpr (std::is_same_v<T, double>) return d.real(name, member).parameter();
    else if constexpr (std::is_same_v<T, std::int32_t>) return d.integer(name, member).parameter();
    else if constexpr (std::is_same_v<T, bool>) return d.boolean(name, member).parameter();
    else return d.string(name, member).parameter();
  }

  // Parameters may still be set in initialization mode: the controller is rebuilt when any changed.
  std::string parameter_signature() const {
    std::ostringstream os;
    os.precision(17);
    for (const VariableRef& ref : parameters_bound_) std::visit([&os](const auto* v) { os << *v << '\n'; }, ref);
    return os.str();
  }

  Targets targets() const {
    Targets t;
    t.w_inj_trg_mg = w_inj_trg_mg_;
    t.p_im_trg_kPa = calibration_->p_im_trg_kPa(measurements_.N_e_rpm, w_inj_trg_mg_);
    t.chi_egr_trg_pct = calibration_->chi_egr_trg_pct(measurements_.N_e_rpm, w_inj_trg_mg_);
    return t;
  }

  UnitContext ctx_;
  std::unique_ptr<HierarchicalController> controller_;
  std::unique_ptr<calibrate::BaselineCalibration> calibration_;
  std::string built_signature_;
  double held_w_inj_adj_ = 0;  // the controller's fuel command before the feedthrough clamp
  bool warned_coarse_ = false;

  // The variables, bound by declare(): the controller's own structs wherever it has one.
  ControllerParameters parameters_;  // start values = the library's defaults (tuning EMPC-A)
  std::string lpv_file_ = "lpv_tables.txt";
  std::string targets_file_ = "baseline_calibration.csv";
  std::vector<VariableRef> parameters_bound_;  // every parameter's binding, in declaration order
  // inputs (start values: a mid-load point of the calibration grid)
  Measurements measurements_{.N_e_rpm = 1300, .p_im_kPa = 150, .chi_egr_pct = 10, .NOx_ppm = 500, .soot_pct = 1};
  double w_inj_trg_mg_ = 100;
  // outputs
  Commands commands_;
  Diagnostics diagnostics_;
};

}  // namespace dieselmpc::hierarchicalmpc

DIESELMPC_FMU_UNIT(dieselmpc::hierarchicalmpc::HierarchicalMpcUnit)
