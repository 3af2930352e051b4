#include "dieselmpc/dieselairpath/simulator.hpp"

#include <cvode/cvode.h>
#include <cvode/cvode_ls.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {
namespace {

constexpr double kSerialMagic = 0x41495250;  // "AIRP"
constexpr double kSerialVersion = 1;

std::string flag_name(int flag) {
  char* name = CVodeGetReturnFlagName(flag);  // malloc'ed by SUNDIALS
  std::string s = name ? name : "CV_UNKNOWN";
  std::free(name);
  return s;
}

bool finite_inputs(const Inputs& u) {
  return std::isfinite(u.N_e_rpm) && std::isfinite(u.w_inj_mg) && std::isfinite(u.u_egr_pct) &&
         std::isfinite(u.u_vgt_pct);
}

std::string describe(const Inputs& u) {
  std::ostringstream os;
  os.precision(10);
  os << "N_e=" << u.N_e_rpm << " rpm, w_inj=" << u.w_inj_mg << " mg, u_egr=" << u.u_egr_pct
     << " %, u_vgt=" << u.u_vgt_pct << " %";
  return os.str();
}

bool same(const Inputs& a, const Inputs& b) {
  return a.N_e_rpm == b.N_e_rpm && a.w_inj_mg == b.w_inj_mg && a.u_egr_pct == b.u_egr_pct &&
         a.u_vgt_pct == b.u_vgt_pct;
}

// CVODE integrates the five physical states (p_im, p_em, X_Oim, X_Oem, omega_t); the three actuator states
// are linear lags of the delayed, piecewise-constant commands and are solved exactly (see ActuatorPath).
constexpr int kNumOde = kOmegaT + 1;

}  // namespace

// One actuator lag state x' = (u(t) - x) / tau over a step, u(t) piecewise constant: the exact solution
// x(t) = u_k + (x_k - u_k) exp(-(t - t_k) / tau) on piece k. With the actuators outside CVODE a delayed
// command arriving inside a step makes the right-hand side of the physical states only non-smooth (u_eff is
// continuous), not discontinuous, so it needs no CVODE restart.
struct ActuatorPath {
  double tau = 1;
  std::vector<double> t0, u, x0;  // per piece: start time, command, state at the start
  void start(double tau_s, double t, double x, double cmd) {
    tau = tau_s;
    t0.assign(1, t);
    u.assign(1, cmd);
    x0.assign(1, x);
  }
  double at(double t) const {
    std::size_t k = t0.size() - 1;
    while (k > 0 && t < t0[k]) --k;
    return u[k] + (x0[k] - u[k]) * std::exp(-(t - t0[k]) / tau);
  }
  void add_piece(double t, double cmd) {  // t ascending
    const double x = at(t);
    t0.push_back(t);
    u.push_back(cmd);
    x0.push_back(x);
  }
};

struct Simulator::Impl {
  Parameters p;
  SimulatorOptions opt;
  ModelOptions mopt;
  SUNContext ctx = nullptr;
  N_Vector y = nullptr, abstol = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  void* cvode = nullptr;
  bool cvode_started = false;
  // CVODE's history is that of the trajectory up to t (the last segment ended at t without a failure, and
  // nothing was snapshotted or restored since): the next segment may continue it instead of restarting.
  // Mutable: snapshot() clears it, so that the snapshot is a restart point of the uninterrupted run too.
  mutable bool history_continues = false;
  SolverStatistics stats_at_restart;  // CVODE's own counters start from zero at every (re)init

  bool initialized = false;
  double t = 0;
  State x{};
  std::vector<CommandSample> history;
  Inputs seg_u{};  // N_e and w_inj the right-hand side sees in the current segment
  ActuatorPath egr1, egr2, vgt;  // the actuator states over the current segment (actuator_dynamics)
  std::vector<double> egr_cuts, vgt_cuts;  // delayed command arrivals inside the current step
  std::string cvode_message, rhs_message;
  SolverStatistics stats;
  // The last successful right-hand side (time, physical states, signals): the Jacobian's point, where CVODE
  // has just evaluated it (checked bit for bit, otherwise evaluated again).
  bool rhs_point_valid = false;
  double rhs_point_t = 0;
  std::array<double, kNumOde> rhs_point_y{};
  Signals rhs_point_signals{};
  long jacobian_rhs_evals_since_restart = 0;  // our own Jacobian's model evaluations (CVODE does not count them)
  // signals() at the current time and state, until step(), initialize() or restore() changes them (the FMU asks
  // twice per communication step: its ECU at the start, its outputs at the end; issue 16).
  mutable bool signals_valid = false;
  mutable Signals signals_now{};

  Impl(const Parameters& params, const SimulatorOptions& o) : p(params), opt(o) {
    mopt.actuator_dynamics = opt.actuator_dynamics;
    mopt.temperature = opt.temperature;
    if (!(opt.rtol > 0) || !std::isfinite(opt.rtol))
      throw InvalidInputError("airpath simulator: rtol must be positive and finite");
    for (double a : opt.atol)
      if (!(a > 0) || !std::isfinite(a)) throw InvalidInputError("airpath simulator: atol entries must be positive");
    auto check = [this](bool ok, const char* what) {
      if (ok) return;
      release();  // the destructor does not run for a half-constructed object
      throw AirpathError(std::string("airpath simulator: SUNDIALS set-up failed in ") + what);
    };
    check(SUNContext_Create(nullptr, &ctx) == 0, "SUNContext_Create");
    y = N_VNew_Serial(kNumOde, ctx);
    abstol = N_VNew_Serial(kNumOde, ctx);
    check(y && abstol, "N_VNew_Serial");
    for (int i = 0; i < kNumOde; ++i) {
      NV_Ith_S(y, i) = 1.0;
      NV_Ith_S(abstol, i) = opt.atol[i];
    }
    A = SUNDenseMatrix(kNumOde, kNumOde, ctx);
    check(A, "SUNDenseMatrix");
    LS = SUNLinSol_Dense(y, A, ctx);
    check(LS, "SUNLinSol_Dense");
    cvode = CVodeCreate(CV_BDF, ctx);
    check(cvode, "CVodeCreate");
  }
  ~Impl() { release(); }
  void release() {
    if (cvode) CVodeFree(&cvode);
    if (LS) SUNLinSolFree(LS);
    LS = nullptr;
    if (A) SUNMatDestroy(A);
    A = nullptr;
    if (abstol) N_VDestroy(abstol);
    abstol = nullptr;
    if (y) N_VDestroy(y);
    y = nullptr;
    if (ctx) SUNContext_Free(&ctx);
  }

  // The actuator states at time t of the current segment (frozen ones stay at the command).
  void actuators_at(double time, State& xs) const {
    if (!opt.actuator_dynamics) {
      xs[kUegr1] = x[kUegr1];
      xs[kUegr2] = x[kUegr2];
      xs[kUvgt] = x[kUvgt];
      return;
    }
    xs[kUegr1] = egr1.at(time);
    xs[kUegr2] = egr2.at(time);
    xs[kUvgt] = vgt.at(time);
  }

  void note_undefined(const State& xs) {
    std::ostringstream os;
    os.precision(10);
    os << "model undefined at p_im=" << xs[kPim] << " Pa, p_em=" << xs[kPem] << " Pa, X_Oim=" << xs[kXOim]
       << ", X_Oem=" << xs[kXOem] << ", omega_t=" << xs[kOmegaT] << " rad/s";
    rhs_message = os.str();
  }

  static int rhs_fn(realtype time, N_Vector yv, N_Vector ydot, void* user) {
    auto* self = static_cast<Impl*>(user);
    try {
      State xs, dx;
      for (int i = 0; i < kNumOde; ++i) xs[i] = NV_Ith_S(yv, i);
      self->actuators_at(time, xs);
      self->rhs_point_valid = false;
      if (!evaluate(self->p, self->mopt, xs, self->seg_u, &dx, &self->rhs_point_signals)) {
        self->note_undefined(xs);
        return 1;  // recoverable: CVODE retries with a smaller step
      }
      for (int i = 0; i < kNumOde; ++i) {
        NV_Ith_S(ydot, i) = dx[i];
        self->rhs_point_y[i] = xs[i];
      }
      self->rhs_point_t = time;
      self->rhs_point_valid = true;
      return 0;
    } catch (const std::exception& e) {
      self->rhs_message = e.what();
      return -1;
    } catch (...) {
      self->rhs_message = "unknown exception in the right-hand side";
      return -1;
    }
  }

  // JacobianMethod::kExactOxygenColumns. The columns of p_im, p_em and omega_t are difference quotients with
  // the increment rule of CVODE's own dense Jacobian (CVODE user guide, "Dense difference-quotient Jacobian"):
  // sigma_j = max(sqrt(U) |y_j|, sigma_0 / w_j), sigma_0 = 1000 |h| U N ||f||_WRMS (U the unit round-off, w the
  // error weights), column (f(y + sigma_j e_j) - f(y)) / sigma_j; the oxygen columns are exact.
  static int jacobian_fn(realtype time, N_Vector yv, N_Vector fy, SUNMatrix J, void* user, N_Vector ewt,
                         N_Vector, N_Vector) {
    auto* self = static_cast<Impl*>(user);
    try {
      State xs;
      for (int i = 0; i < kNumOde; ++i) xs[i] = NV_Ith_S(yv, i);
      self->actuators_at(time, xs);
      bool same_point = self->rhs_point_valid && self->rhs_point_t == time;
      for (int i = 0; i < kNumOde && same_point; ++i) same_point = self->rhs_point_y[i] == xs[i];
      Signals s_local;
      const Signals* s = &self->rhs_point_signals;
      if (!same_point) {
        ++self->jacobian_rhs_evals_since_restart;
        if (!evaluate(self->p, self->mopt, xs, self->seg_u, nullptr, &s_local)) {
          self->note_undefined(xs);
          return 1;
        }
        s = &s_local;
      }
      const OxygenJacobianColumns oxygen = oxygen_jacobian_columns(self->p, *s);
      for (int i = 0; i < kNumOde; ++i) {
        SM_ELEMENT_D(J, i, kXOim) = oxygen.d_dX_Oim[i];
        SM_ELEMENT_D(J, i, kXOem) = oxygen.d_dX_Oem[i];
      }
      if (CVodeGetErrWeights(self->cvode, ewt) != CV_SUCCESS) return -1;
      realtype h = 0;
      if (CVodeGetCurrentStep(self->cvode, &h) != CV_SUCCESS) return -1;
      const double unit_roundoff = std::numeric_limits<double>::epsilon();
      const double f_norm = N_VWrmsNorm(fy, ewt);
      const double min_increment = f_norm != 0 ? 1000.0 * std::abs(h) * unit_roundoff * kNumOde * f_norm : 1.0;
      for (int j : {static_cast<int>(kPim), static_cast<int>(kPem), static_cast<int>(kOmegaT)}) {
        const double increment = std::max(std::sqrt(unit_roundoff) * std::abs(xs[j]), min_increment / NV_Ith_S(ewt, j));
        State xj = xs;
        xj[j] += increment;
        State fj;
        ++self->jacobian_rhs_evals_since_restart;
        if (!evaluate(self->p, self->mopt, xj, self->seg_u, &fj, nullptr)) {
          self->note_undefined(xj);
          return 1;  // recoverable: CVODE cuts the step
        }
        const double inv = 1.0 / increment;
        for (int i = 0; i < kNumOde; ++i) SM_ELEMENT_D(J, i, j) = inv * (fj[i] - NV_Ith_S(fy, i));
      }
      return 0;
    } catch (const std::exception& e) {
      self->rhs_message = e.what();
      return -1;
    } catch (...) {
      self->rhs_message = "unknown exception in the Jacobian";
      return -1;
    }
  }

  static void err_fn(int error_code, const char* module, const char* function, char* msg, void* user) {
    if (error_code >= 0) return;  // warnings are not failures
    auto* self = static_cast<Impl*>(user);
    self->cvode_message = std::string(module ? module : "CVODE") + "/" + (function ? function : "?") + ": " +
                          (msg ? msg : "");
  }

  const Inputs& command_at(double time) const {
    // The first entry is in force since forever; later ones from their own time on.
    auto it = std::upper_bound(history.begin() + 1, history.end(), time,
                               [](double tt, const CommandSample& c) { return tt < c.t_s; });
    return std::prev(it)->u;
  }

  Inputs model_inputs_at(double time) const {
    Inputs u = history.back().u;
    if (opt.actuator_dynamics) {
      u.u_egr_pct = command_at(time - p.tau_degr).u_egr_pct;
      u.u_vgt_pct = command_at(time - p.tau_dvgt).u_vgt_pct;
    }
    return u;
  }

  void sync_frozen_actuators() {
    if (opt.actuator_dynamics) return;
    const Inputs u = saturate(p, history.back().u);
    x[kUegr1] = x[kUegr2] = u.u_egr_pct;
    x[kUvgt] = u.u_vgt_pct;
  }

  void collect(const SolverStatistics& before) {
    long v = 0;
    if (CVodeGetNumSteps(cvode, &v) == CV_SUCCESS) stats.steps = before.steps + v;
    if (CVodeGetNumRhsEvals(cvode, &v) == CV_SUCCESS) stats.rhs_evals = before.rhs_evals + v;
    if (CVodeGetNumLinRhsEvals(cvode, &v) == CV_SUCCESS)
      stats.rhs_evals_jacobian = before.rhs_evals_jacobian + v + jacobian_rhs_evals_since_restart;
    if (CVodeGetNumJacEvals(cvode, &v) == CV_SUCCESS) stats.jacobian_evals = before.jacobian_evals + v;
    if (CVodeGetNumLinSolvSetups(cvode, &v) == CV_SUCCESS) stats.linear_setups = before.linear_setups + v;
    if (CVodeGetNumErrTestFails(cvode, &v) == CV_SUCCESS) stats.error_test_failures = before.error_test_failures + v;
    if (CVodeGetNumNonlinSolvConvFails(cvode, &v) == CV_SUCCESS)
      stats.nonlinear_conv_failures = before.nonlinear_conv_failures + v;
  }

  [[noreturn]] void fail(int flag, const char* where, double a, double b) {
    std::ostringstream os;
    os.precision(10);
    const std::string name = flag_name(flag);
    os << "airpath CVODE " << where << " failed with " << name << " (flag " << flag << ") in the segment t = " << a
       << " .. " << b << " s";
    if (!cvode_message.empty()) os << ": " << cvode_message;
    if (!rhs_message.empty()) os << " [last right-hand-side failure: " << rhs_message << "]";
    os << " (inputs " << describe(history.back().u) << ")";
    double t_fail = a;
    if (cvode) CVodeGetCurrentTime(cvode, &t_fail);
    throw SolverError(os.str(), flag, name, t_fail);
  }

  // The delayed command of one actuator on [a, b] as pieces, from the arrivals in `cuts` (ascending).
  void build_path(ActuatorPath& path, double tau_lag, double tau_delay, bool egr, int state, double a, double b,
                  const std::vector<double>& cuts) {
    auto cmd = [&](double time) {
      const Inputs u = saturate(p, command_at(time - tau_delay));
      return egr ? u.u_egr_pct : u.u_vgt_pct;
    };
    std::size_t k = 0;
    while (k < cuts.size() && cuts[k] <= a) ++k;
    const double first_end = k < cuts.size() ? cuts[k] : b;
    path.start(tau_lag, a, x[state], cmd(0.5 * (a + first_end)));
    for (; k < cuts.size(); ++k) {
      const double next = k + 1 < cuts.size() ? cuts[k + 1] : b;
      path.add_piece(cuts[k], cmd(0.5 * (cuts[k] + next)));
    }
  }

  // The restart policy: may the segment starting now with the right-hand side's inputs `next` continue
  // CVODE's history? (Its N_e / w_inj are those of the last segment, seg_u, moved by a small step.)
  bool may_continue(const Inputs& next) const {
    return opt.keep_history && history_continues &&  // history_continues implies CVODE has started
           std::abs(next.N_e_rpm - seg_u.N_e_rpm) <= opt.smooth_N_e_change_rpm &&
           std::abs(next.w_inj_mg - seg_u.w_inj_mg) <= opt.smooth_w_inj_change_mg;
  }

  // One CVODE segment from a to b: a fresh start (CVodeReInit) or, by the restart policy, a continuation
  // of the history across the new command's small jump in N_e / w_inj.
  void integrate_segment(double a, double b) {
    const Inputs next_u = model_inputs_at(0.5 * (a + b));
    const bool continuing = may_continue(next_u);
    history_continues = false;  // until this segment has succeeded
    seg_u = next_u;
    rhs_point_valid = false;  // the last right-hand side's signals were for the previous segment's inputs
    sync_frozen_actuators();
    if (opt.actuator_dynamics) {
      build_path(egr1, p.tau_egr1, p.tau_degr, true, kUegr1, a, b, egr_cuts);
      build_path(egr2, p.tau_egr2, p.tau_degr, true, kUegr2, a, b, egr_cuts);
      build_path(vgt, p.tau_vgt, p.tau_dvgt, false, kUvgt, a, b, vgt_cuts);
    }
    for (int i = 0; i < kNumOde; ++i) NV_Ith_S(y, i) = x[i];
    cvode_message.clear();
    rhs_message.clear();
    int flag;
    if (continuing) {
      ++stats.continued;  // CVODE stands at a with y = x[0..4] (the last segment's end, its tstop)
    } else if (!cvode_started) {
      flag = CVodeInit(cvode, rhs_fn, a, y);
      if (flag != CV_SUCCESS) fail(flag, "CVodeInit", a, b);
      cvode_started = true;
      if ((flag = CVodeSetUserData(cvode, this)) != CV_SUCCESS) fail(flag, "CVodeSetUserData", a, b);
      if ((flag = CVodeSetErrHandlerFn(cvode, err_fn, this)) != CV_SUCCESS) fail(flag, "CVodeSetErrHandlerFn", a, b);
      if ((flag = CVodeSVtolerances(cvode, opt.rtol, abstol)) != CV_SUCCESS) fail(flag, "CVodeSVtolerances", a, b);
      if ((flag = CVodeSetLinearSolver(cvode, LS, A)) != CV_SUCCESS) fail(flag, "CVodeSetLinearSolver", a, b);
      if (opt.jacobian == JacobianMethod::kExactOxygenColumns && (flag = CVodeSetJacFn(cvode, jacobian_fn)) != CV_SUCCESS)
        fail(flag, "CVodeSetJacFn", a, b);
      if ((flag = CVodeSetMaxNumSteps(cvode, opt.max_steps_per_segment)) != CV_SUCCESS)
        fail(flag, "CVodeSetMaxNumSteps", a, b);
    } else {
      flag = CVodeReInit(cvode, a, y);
      if (flag != CV_SUCCESS) fail(flag, "CVodeReInit", a, b);
    }
    if (!continuing) {
      ++stats.reinits;
      stats_at_restart = stats;
      jacobian_rhs_evals_since_restart = 0;
    }
    if ((flag = CVodeSetStopTime(cvode, b)) != CV_SUCCESS) fail(flag, "CVodeSetStopTime", a, b);
    const SolverStatistics& before = stats_at_restart;
    realtype tret = a;
    while (true) {
      flag = CVode(cvode, b, y, &tret, CV_NORMAL);
      collect(before);
      if (flag < 0) fail(flag, "CVode", a, b);
      if (flag == CV_TSTOP_RETURN || tret >= b) break;
    }
    State xb = x;
    for (int i = 0; i < kNumOde; ++i) xb[i] = NV_Ith_S(y, i);
    actuators_at(b, xb);
    for (double v : xb)
      if (!std::isfinite(v)) fail(CV_ILL_INPUT, "CVode (non-finite state)", a, b);
    x = xb;
    t = b;
    history_continues = true;
  }

  void prune() {
    const double horizon = t - std::max(p.tau_degr, p.tau_dvgt);
    while (history.size() >= 2 && history[1].t_s <= horizon) history.erase(history.begin());
  }
};

Simulator::Simulator(const Parameters& p, const SimulatorOptions& opt) : impl_(std::make_unique<Impl>(p, opt)) {}
Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;

void Simulator::initialize(double t0_s, const State& x0, const Inputs& u0) {
  if (!std::isfinite(t0_s)) throw InvalidInputError("airpath simulator: non-finite start time");
  if (!finite_inputs(u0)) throw InvalidInputError("airpath simulator: non-finite initial input (" + describe(u0) + ")");
  for (int i = 0; i < kNumStates; ++i)
    if (!std::isfinite(x0[i]))
      throw InvalidInputError("airpath simulator: non-finite initial state component " + std::to_string(i));
  Impl& m = *impl_;
  m.signals_valid = false;
  m.t = t0_s;
  m.x = x0;
  m.history.assign(1, CommandSample{t0_s, u0});
  m.sync_frozen_actuators();
  m.history_continues = false;
  m.initialized = true;
}

double Simulator::initialize_at_steady_state(double t0_s, const Inputs& u0) {
  SteadyStateOptions so;
  so.temperature = impl_->opt.temperature;
  const SteadyStateResult ss = solve_steady_state(impl_->p, u0, so);
  initialize(t0_s, ss.x, u0);
  return ss.residual_max;
}

void Simulator::step(double t_end_s, const Inputs& u) {
  Impl& m = *impl_;
  if (!m.initialized) throw InvalidInputError("airpath simulator: step() before initialize()");
  m.signals_valid = false;
  if (!finite_inputs(u)) {
    std::ostringstream os;
    os.precision(10);
    os << "airpath simulator: non-finite input at t = " << m.t << " s (" << describe(u) << ")";
    throw InvalidInputError(os.str());
  }
  if (!std::isfinite(t_end_s) || t_end_s < m.t) {
    std::ostringstream os;
    os.precision(17);
    os << "airpath simulator: step end " << t_end_s << " s is not after the current time " << m.t << " s";
    throw InvalidInputError(os.str());
  }
  if (!same(u, m.history.back().u)) {
    if (m.history.back().t_s == m.t && m.history.size() > 1)
      m.history.back().u = u;  // a command replaced before any time passed
    else
      m.history.push_back(CommandSample{m.t, u});
  }
  if (t_end_s == m.t) return;

  // Delayed actuator commands arriving inside (t, t_end): pieces of the exact actuator solution, not CVODE
  // segment boundaries (the physical states see them only through the continuous effective positions).
  m.egr_cuts.clear();
  m.vgt_cuts.clear();
  if (m.opt.actuator_dynamics) {
    const double eps = 1e-12 * std::max(1.0, std::abs(t_end_s));
    for (std::size_t i = 1; i < m.history.size(); ++i) {
      const CommandSample& c = m.history[i];
      const Inputs& prev = m.history[i - 1].u;
      const double te = c.t_s + m.p.tau_degr, tv = c.t_s + m.p.tau_dvgt;
      if (c.u.u_egr_pct != prev.u_egr_pct && te > m.t + eps && te < t_end_s - eps) m.egr_cuts.push_back(te);
      if (c.u.u_vgt_pct != prev.u_vgt_pct && tv > m.t + eps && tv < t_end_s - eps) m.vgt_cuts.push_back(tv);
    }
  }
  m.integrate_segment(m.t, t_end_s);
  m.prune();
}

double Simulator::time() const { return impl_->t; }
const State& Simulator::state() const { return impl_->x; }
const Inputs& Simulator::command() const { return impl_->history.back().u; }
Inputs Simulator::delayed_command() const { return impl_->model_inputs_at(impl_->t); }

Signals Simulator::signals() const {
  const Impl& m = *impl_;
  if (!m.initialized) throw InvalidInputError("airpath simulator: signals() before initialize()");
  if (m.signals_valid) return m.signals_now;
  Signals s;
  if (!evaluate(m.p, m.mopt, m.x, m.model_inputs_at(m.t), nullptr, &s)) {
    std::ostringstream os;
    os.precision(10);
    os << "airpath simulator: the model is undefined at t = " << m.t << " s (p_im=" << m.x[kPim]
       << " Pa, p_em=" << m.x[kPem] << " Pa, omega_t=" << m.x[kOmegaT] << " rad/s)";
    throw AirpathError(os.str());
  }
  m.signals_now = s;
  m.signals_valid = true;
  return s;
}

Snapshot Simulator::snapshot() const {
  if (!impl_->initialized) throw InvalidInputError("airpath simulator: snapshot() before initialize()");
  impl_->history_continues = false;  // the snapshot is a restart point, as it will be after restore()
  return Snapshot{impl_->t, impl_->x, impl_->history};
}

void Simulator::restore(const Snapshot& s) {
  if (s.history.empty()) throw InvalidInputError("airpath simulator: restore() from a snapshot without commands");
  Impl& m = *impl_;
  m.signals_valid = false;
  m.t = s.t_s;
  m.x = s.x;
  m.history = s.history;
  m.history_continues = false;
  m.initialized = true;
}

std::vector<double> Simulator::serialize(const Snapshot& s) {
  std::vector<double> d;
  d.reserve(3 + kNumStates + 1 + 5 * s.history.size());
  d.push_back(kSerialMagic);
  d.push_back(kSerialVersion);
  d.push_back(s.t_s);
  d.insert(d.end(), s.x.begin(), s.x.end());
  d.push_back(static_cast<double>(s.history.size()));
  for (const CommandSample& c : s.history) {
    d.push_back(c.t_s);
    d.push_back(c.u.N_e_rpm);
    d.push_back(c.u.w_inj_mg);
    d.push_back(c.u.u_egr_pct);
    d.push_back(c.u.u_vgt_pct);
  }
  return d;
}

Snapshot Simulator::deserialize(std::span<const double> d) {
  auto bad = [](const std::string& why) -> InvalidInputError {
    return InvalidInputError("airpath simulator: malformed serialized state: " + why);
  };
  constexpr std::size_t kHead = 3 + kNumStates + 1;
  if (d.size() < kHead) throw bad("too short (" + std::to_string(d.size()) + " values)");
  if (d[0] != kSerialMagic) throw bad("wrong magic number");
  if (d[1] != kSerialVersion) throw bad("unsupported version");
  for (double v : d)
    if (!std::isfinite(v)) throw bad("non-finite value");
  Snapshot s;
  s.t_s = d[2];
  std::copy(d.begin() + 3, d.begin() + 3 + kNumStates, s.x.begin());
  const double n = d[3 + kNumStates];
  if (!(n >= 1) || n != std::floor(n) || d.size() != kHead + 5 * static_cast<std::size_t>(n))
    throw bad("inconsistent command-history length");
  for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
    const double* c = d.data() + kHead + 5 * i;
    s.history.push_back(CommandSample{c[0], Inputs{c[1], c[2], c[3], c[4]}});
    // The first entry is in force since forever, so the second may share its time; later ones ascend strictly.
    if (i == 1 && !(s.history[1].t_s >= s.history[0].t_s)) throw bad("command history not ascending in time");
    if (i > 1 && !(s.history[i].t_s > s.history[i - 1].t_s)) throw bad("command history not ascending in time");
  }
  return s;
}

const SolverStatistics& Simulator::statistics() const { return impl_->stats; }
const Parameters& Simulator::parameters() const { return impl_->p; }
const SimulatorOptions& Simulator::options() const { return impl_->opt; }

}  // namespace dieselmpc::airpath
