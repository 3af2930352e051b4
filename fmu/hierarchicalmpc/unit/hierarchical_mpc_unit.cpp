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
#include <vector>

#include "dieselmpc/calibration/tables.hpp"
#include "controller/hierarchical_controller.hpp"
#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"

namespace dieselmpc::hierarchicalmpc {

using namespace dieselmpc::fmu;

class HierarchicalMpcUnit final : public Unit {
 public:
  explicit HierarchicalMpcUnit(const UnitContext& ctx) : ctx_(ctx) {
    const ControllerParameters d;  // start values = the library's defaults (tuning EMPC-A)
    empc_enabled_ = d.empc_enabled;
    alpha_ = d.empc.alpha;
    beta_ = d.empc.beta;
    gamma_ = d.empc.gamma;
    eta_ = d.empc.eta;
    zeta_ = d.empc.zeta;
    R_p_im_ = d.empc.R(0);
    R_chi_egr_ = d.empc.R(1);
    R_w_inj_ = d.empc.R(2);
    soot_limit_enabled_ = d.empc.soot_limit_enabled;
    soot_max_ = d.empc.soot_max_pct;
    N_empc_ = d.empc.horizon;
    Ts_empc_ = d.empc.sample_time_s;
    N_airpath_ = d.airpath.horizon;
    Ts_airpath_ = d.airpath.sample_time_s;
  }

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
    // Parameters.
    d.boolean("empc_enabled", empc_enabled_).parameter()
        .description("true: the EMPC adjusts the targets; false: the paper's baseline (look-up targets, fuel as "
                     "demanded)");
    d.real("alpha", alpha_).parameter().unit("1/kPa2").min(0).description("EMPC weight on (p_im_trg - p_im_adj)^2 [1/kPa^2]");
    d.real("beta", beta_).parameter().unit("1/%2").min(0).description("EMPC weight on (chi_egr_trg - chi_egr_adj)^2 [1/%^2]");
    d.real("gamma", gamma_).parameter().unit("1/mg").min(0).description("EMPC weight on the fuel cut w_inj_trg - w_inj_adj [1/mg]");
    d.real("eta", eta_).parameter().unit("1/ppm").min(0).description("EMPC weight on predicted NOx [1/ppm]");
    d.real("zeta", zeta_).parameter().unit("1/%").min(0).description("EMPC weight on the soot-limit slack [1/%]");
    d.real("R_p_im", R_p_im_).parameter().unit("1").min(0)
        .description("EMPC weight on the normalised rate of p_im_adj (dimensionless)");
    d.real("R_chi_egr", R_chi_egr_).parameter().unit("1").min(0)
        .description("EMPC weight on the normalised rate of chi_egr_adj (dimensionless)");
    d.real("R_w_inj", R_w_inj_).parameter().unit("1").min(0)
        .description("EMPC weight on the normalised rate of w_inj_adj (dimensionless)");
    d.boolean("soot_limit_enabled", soot_limit_enabled_).parameter()
        .description("soft soot constraint soot <= soot_max + slack over the EMPC horizon");
    d.real("soot_max", soot_max_).parameter().unit("%").min(0).description("soot (opacity) limit of the EMPC");
    d.integer("N_empc", N_empc_).parameter().min(1).max(200).description("EMPC horizon (samples)");
    d.real("Ts_empc", Ts_empc_).parameter().unit("s").min(1e-4)
        .description("EMPC sample time (must equal the LPV table's emissions sample time)");
    d.integer("N_airpath", N_airpath_).parameter().min(1).max(200).description("airpath MPC horizon (samples)");
    d.real("Ts_airpath", Ts_airpath_).parameter().unit("s").min(1e-4)
        .description("airpath MPC sample time (must equal the LPV table's airpath sample time)");
    d.string("lpv_file", lpv_file_).parameter()
        .description("LPV table (dieselmpc-lpv 1): file name in resources/ or an absolute path");
    d.string("targets_file", targets_file_).parameter()
        .description("baseline calibration with p_im_trg, chi_egr_trg over (N_e, w_inj): file name in resources/ or "
                     "an absolute path");
    // Inputs.
    // Declared ranges, clamped into by the adapter with one warning per excursion: speed and fuel = the LPV
    // grid's and the plant's (fuel from 0: motoring), measurements their physical ranges.
    d.real("N_e", N_e_).input().unit("rpm").nominal(1000).range(500, 2000).description("engine speed");
    d.real("w_inj_trg", w_inj_trg_).input().unit("mg/stroke").nominal(100).range(0, 250)
        .description("fuel demand per cylinder and cycle");
    d.real("p_im", p_im_).input().unit("kPa").nominal(100).range(10, 2000)
        .description("measured intake manifold pressure");
    d.real("chi_egr", chi_egr_).input().unit("%").range(0, 100).description("measured EGR rate");
    d.real("NOx", NOx_).input().unit("ppm").nominal(100).range(0, 10000)
        .description("measured engine-out NOx");
    d.real("soot", soot_).input().unit("%").range(0, 100).description("measured smoke opacity");
    // Outputs. The loops sample their inputs at the start of a communication step and publish at its end
    // (strictly proper): commands and diagnostics depend on no input. The look-up targets are a static map
    // of (N_e, w_inj_trg), the baseline hands them and the fuel demand straight through, and between EMPC
    // samples w_inj_adj is clamped into the band of the current demand: those feed through.
    const std::vector<std::string> schedule{"N_e", "w_inj_trg"};
    // At initialization the commands are the baseline calibration's positions and the targets its look-up at
    // (N_e, w_inj_trg), the fuel the demand; the diagnostics start at their constants.
    const std::vector<std::string> initial_schedule{"N_e", "w_inj_trg", "targets_file"};
    d.real("u_egr", u_egr_).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing().description("EGR valve command, 0 = closed");
    d.real("u_vgt", u_vgt_).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing()
        .description("VGT command, % open (100 = fully open)");
    d.real("w_inj_adj", w_inj_adj_).output().initial_depends_on({"w_inj_trg"}).unit("mg/stroke").depends_on({"w_inj_trg"})
        .description("fuel command (EMPC-adjusted, within [0.9, 1] w_inj_trg)");
    d.real("p_im_trg", p_im_trg_).output().initial_depends_on(initial_schedule).unit("kPa").depends_on(schedule).description("look-up p_im target");
    d.real("chi_egr_trg", chi_egr_trg_).output().initial_depends_on(initial_schedule).unit("%").depends_on(schedule).description("look-up EGR-rate target");
    d.real("p_im_adj", p_im_adj_).output().initial_depends_on(initial_schedule).unit("kPa").depends_on(schedule)
        .description("EMPC-adjusted p_im target tracked by the airpath MPC");
    d.real("chi_egr_adj", chi_egr_adj_).output().initial_depends_on(initial_schedule).unit("%").depends_on(schedule)
        .description("EMPC-adjusted EGR-rate target tracked by the airpath MPC");
    d.integer("empc_status", empc_status_).output().initial_depends_on({}).depends_on_nothing()
        .description("EMPC QP status: 0 optimal, 1 iteration limit, 2 primal infeasible, 3 dual infeasible, 4 "
                     "numerical failure, 5 invalid input");
    d.integer("empc_iterations", empc_iterations_).output().initial_depends_on({}).depends_on_nothing().description("EMPC QP iterations");
    d.real("soot_slack", soot_slack_).output().initial_depends_on({}).unit("%").depends_on_nothing()
        .description("largest soot-limit slack of the EMPC solution");
    d.boolean("empc_fallback", empc_fallback_).output().initial_depends_on({}).depends_on_nothing()
        .description("the last EMPC sample applied the look-up targets (QP failure or invalid input)");
    d.integer("empc_fallback_count", empc_fallback_count_).output().initial_depends_on({}).depends_on_nothing()
        .description("EMPC fallbacks since the start");
    d.integer("airpath_ff_status", airpath_ff_status_).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath feedforward QP status (codes as empc_status)");
    d.integer("airpath_fb_status", airpath_fb_status_).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath feedback QP status (codes as empc_status)");
    d.integer("airpath_iterations", airpath_iterations_).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath QP iterations (feedforward + feedback)");
    d.boolean("airpath_fallback", airpath_fallback_).output().initial_depends_on({}).depends_on_nothing()
        .description("the last airpath sample held a part of the command (QP failure or invalid input)");
    d.integer("airpath_fallback_count", airpath_fallback_count_).output().initial_depends_on({}).depends_on_nothing()
        .description("airpath fallbacks since the start");
    d.real("u_egr_ff", u_egr_ff_).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing()
        .description("feedforward part of the EGR command (u_egr - u_egr_ff is the feedback's)");
    d.real("u_vgt_ff", u_vgt_ff_).output().initial_depends_on(initial_schedule).unit("%").depends_on_nothing()
        .description("feedforward part of the VGT command, % open");
    d.boolean("airpath_limited", airpath_limited_).output().initial_depends_on({}).depends_on_nothing()
        .description("an actuator command sits at its position limit: the adjusted targets may be out of reach");
  }

  void enter_initialization_mode(const Experiment&) override { build(); }

  void compute_initial_outputs() override {
    build();
    controller_->reset();
    const Targets trg = targets();
    // The airpath starts from the baseline calibration's actuator positions at the initial operating point,
    // the steady state the plant initialises to when it receives them.
    controller_->set_initial_actuators(calibration_->u_egr_pct(N_e_, w_inj_trg_), calibration_->u_vgt_pct(N_e_, w_inj_trg_));
    u_egr_ = calibration_->u_egr_pct(N_e_, w_inj_trg_);
    u_vgt_ = calibration_->u_vgt_pct(N_e_, w_inj_trg_);
    w_inj_adj_ = trg.w_inj_trg_mg;
    p_im_trg_ = p_im_adj_ = trg.p_im_trg_kPa;
    chi_egr_trg_ = chi_egr_adj_ = trg.chi_egr_trg_pct;
    held_w_inj_adj_ = w_inj_adj_;
    Diagnostics initial;
    initial.u_egr_ff_pct = u_egr_;
    initial.u_vgt_ff_pct = u_vgt_;
    publish_diagnostics(initial);
  }

  StepResult do_step(double t_s, double h_s) override {
    if (!controller_) return StepResult::error("HierarchicalMPC: doStep before initialization");
    if (!(h_s <= Ts_airpath_ * (1 + 1e-6)) && !warned_coarse_) {
      warned_coarse_ = true;
      std::ostringstream os;
      os << "HierarchicalMPC: communication step " << h_s << " s is longer than Ts_airpath = " << Ts_airpath_
         << " s: both loops still sample at their own rates, but on the measurements of the step's start, held "
            "over the step; use a step <= Ts_airpath for measurements at every sample";
      ctx_.logger->warning(os.str());
    }
    Measurements m;
    m.N_e_rpm = N_e_;
    m.p_im_kPa = p_im_;
    m.chi_egr_pct = chi_egr_;
    m.NOx_ppm = NOx_;
    m.soot_pct = soot_;
    const std::size_t empc_fallbacks = static_cast<std::size_t>(controller_->output().diagnostics.empc_fallback_count);
    const std::size_t air_fallbacks = static_cast<std::size_t>(controller_->output().diagnostics.airpath_fallback_count);
    const ControllerOutput& out = controller_->step(t_s, h_s, m, targets());
    const Commands& c = out.commands;
    u_egr_ = c.u_egr_pct;
    u_vgt_ = c.u_vgt_pct;
    held_w_inj_adj_ = c.w_inj_adj_mg;
    w_inj_adj_ = c.w_inj_adj_mg;
    p_im_trg_ = c.p_im_trg_kPa;
    chi_egr_trg_ = c.chi_egr_trg_pct;
    p_im_adj_ = c.p_im_adj_kPa;
    chi_egr_adj_ = c.chi_egr_adj_pct;
    publish_diagnostics(out.diagnostics);
    const bool new_fallback = out.diagnostics.empc_fallback_count > empc_fallbacks ||
                              out.diagnostics.airpath_fallback_count > air_fallbacks;
    if (new_fallback) return StepResult::warning(std::string("HierarchicalMPC: ") + out.diagnostics.message);
    return StepResult::ok();
  }

  void update_feedthrough_outputs() override {
    if (!controller_) return;
    const Targets trg = targets();
    p_im_trg_ = trg.p_im_trg_kPa;
    chi_egr_trg_ = trg.chi_egr_trg_pct;
    if (!empc_enabled_) {
      p_im_adj_ = trg.p_im_trg_kPa;
      chi_egr_adj_ = trg.chi_egr_trg_pct;
      w_inj_adj_ = trg.w_inj_trg_mg;
    } else {
      // As the controller does between EMPC samples: never more fuel than demanded, nor below the band.
      const EmpcParameters& e = controller_->parameters().empc;
      w_inj_adj_ = std::clamp(held_w_inj_adj_, e.fuel_min_fraction * trg.w_inj_trg_mg,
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
    ControllerParameters p;
    p.empc_enabled = empc_enabled_;
    p.empc.alpha = alpha_;
    p.empc.beta = beta_;
    p.empc.gamma = gamma_;
    p.empc.eta = eta_;
    p.empc.zeta = zeta_;
    p.empc.R = Eigen::Vector3d(R_p_im_, R_chi_egr_, R_w_inj_);
    p.empc.soot_limit_enabled = soot_limit_enabled_;
    p.empc.soot_max_pct = soot_max_;
    p.empc.horizon = N_empc_;
    p.empc.sample_time_s = Ts_empc_;
    p.airpath.horizon = N_airpath_;
    p.airpath.sample_time_s = Ts_airpath_;
    try {
      p.empc.validate();
      p.airpath.validate();
      controller_ = std::make_unique<HierarchicalController>(std::move(table), std::move(p));
    } catch (const std::exception& e) {
      throw ParameterError(std::string("HierarchicalMPC: ") + e.what() + " (lpv_file " + lpv.string() + ")");
    }
    calibration_ = std::move(cal);
    built_signature_ = sig;
  }

  // Parameters may still be set in initialization mode: the controller is rebuilt when any changed.
  std::string parameter_signature() const {
    std::ostringstream os;
    os.precision(17);
    os << empc_enabled_ << ' ' << alpha_ << ' ' << beta_ << ' ' << gamma_ << ' ' << eta_ << ' ' << zeta_ << ' '
       << R_p_im_ << ' ' << R_chi_egr_ << ' ' << R_w_inj_ << ' ' << soot_limit_enabled_ << ' ' << soot_max_ << ' '
       << N_empc_ << ' ' << Ts_empc_ << ' ' << N_airpath_ << ' ' << Ts_airpath_ << '\n'
       << lpv_file_ << '\n' << targets_file_;
    return os.str();
  }

  Targets targets() const {
    Targets t;
    t.w_inj_trg_mg = w_inj_trg_;
    t.p_im_trg_kPa = calibration_->p_im_trg_kPa(N_e_, w_inj_trg_);
    t.chi_egr_trg_pct = calibration_->chi_egr_trg_pct(N_e_, w_inj_trg_);
    return t;
  }

  void publish_diagnostics(const Diagnostics& d) {
    empc_status_ = d.empc_status;
    empc_iterations_ = d.empc_iterations;
    soot_slack_ = d.soot_slack_pct;
    empc_fallback_ = d.empc_fallback;
    empc_fallback_count_ = static_cast<std::int32_t>(d.empc_fallback_count);
    airpath_ff_status_ = d.airpath_ff_status;
    airpath_fb_status_ = d.airpath_fb_status;
    airpath_iterations_ = d.airpath_iterations;
    airpath_fallback_ = d.airpath_fallback;
    airpath_fallback_count_ = static_cast<std::int32_t>(d.airpath_fallback_count);
    u_egr_ff_ = d.u_egr_ff_pct;
    u_vgt_ff_ = d.u_vgt_ff_pct;
    airpath_limited_ = d.airpath_limited;
  }

  UnitContext ctx_;
  std::unique_ptr<HierarchicalController> controller_;
  std::unique_ptr<calibrate::BaselineCalibration> calibration_;
  std::string built_signature_;
  double held_w_inj_adj_ = 0;  // the controller's fuel command before the feedthrough clamp
  bool warned_coarse_ = false;

  // parameters
  bool empc_enabled_ = true;
  double alpha_ = 0, beta_ = 0, gamma_ = 0, eta_ = 0, zeta_ = 0, R_p_im_ = 0, R_chi_egr_ = 0, R_w_inj_ = 0;
  bool soot_limit_enabled_ = false;
  double soot_max_ = 0;
  std::int32_t N_empc_ = 0, N_airpath_ = 0;
  double Ts_empc_ = 0, Ts_airpath_ = 0;
  std::string lpv_file_ = "lpv_tables.txt";
  std::string targets_file_ = "baseline_calibration.csv";
  // inputs (start values: a mid-load point of the calibration grid)
  double N_e_ = 1300, w_inj_trg_ = 100, p_im_ = 150, chi_egr_ = 10, NOx_ = 500, soot_ = 1;
  // outputs
  double u_egr_ = 0, u_vgt_ = 0, w_inj_adj_ = 0, p_im_trg_ = 0, chi_egr_trg_ = 0, p_im_adj_ = 0, chi_egr_adj_ = 0;
  std::int32_t empc_status_ = 0, empc_iterations_ = 0, empc_fallback_count_ = 0;
  double soot_slack_ = 0;
  bool empc_fallback_ = false;
  std::int32_t airpath_ff_status_ = 0, airpath_fb_status_ = 0, airpath_iterations_ = 0, airpath_fallback_count_ = 0;
  bool airpath_fallback_ = false;
  double u_egr_ff_ = 0, u_vgt_ff_ = 0;
  bool airpath_limited_ = false;
};

}  // namespace dieselmpc::hierarchicalmpc

DIESELMPC_FMU_UNIT(dieselmpc::hierarchicalmpc::HierarchicalMpcUnit)
