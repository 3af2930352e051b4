#pragma once
// Time integration of the airpath model with SUNDIALS CVODE (BDF, Newton, dense direct solver; Jacobian:
// JacobianMethod), actuator transport delays as time-shifted look-ups of the command history, and a complete,
// pointer-free snapshot of the simulation state (ODE states + command history + time).
//
// Commands are piecewise constant: step(t_end, u) applies u from the current time to t_end, as one CVODE
// segment (the new command makes N_e / w_inj jump), continued or restarted by the restart policy below. CVODE integrates the five
// physical states; the actuator states are linear lags of the delayed commands and are solved exactly, so a
// delayed actuator command arriving inside a step (tau_degr / tau_dvgt after it was given) is a kink in the
// effective positions, not a jump, and needs no restart. A restarted segment starts from nothing but the
// snapshot content. CVODE keeps its history across a communication point only when the command changes smoothly
// (SimulatorOptions::keep_history); taking a snapshot makes the next step a restart, in the uninterrupted
// run and after restore() alike, which is why restore() still reproduces a trajectory bit for bit.
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "dieselmpc/dieselairpath/model.hpp"

namespace dieselmpc::airpath {

// The Jacobian CVODE's Newton iteration uses (issue 16).
enum class JacobianMethod {
  // CVODE's own difference quotients on all five physical states: five right-hand sides per Jacobian.
  kDifferenceQuotient,
  // The oxygen columns exact (oxygen_jacobian_columns, from the signals of the right-hand side CVODE has just
  // evaluated at the same point) and difference quotients with CVODE's increment rule for p_im, p_em and
  // omega_t: three right-hand sides per Jacobian.
  kExactOxygenColumns,
};

struct SimulatorOptions {
  double rtol = 1e-8;                // CVODE relative tolerance
  // Absolute tolerances per state (p_im, p_em [Pa], X_Oim, X_Oem [1], omega_t [rad/s]). The actuator
  // entries are unused: the actuator states are solved exactly, not by CVODE.
  State atol{1.0, 1.0, 1e-8, 1e-8, 1e-3, 1e-6, 1e-6, 1e-6};
  bool actuator_dynamics = true;     // false: actuators follow the commands at once, without delay
  TemperatureModel temperature = TemperatureModel::kFixedPoint;
  long max_steps_per_segment = 20000;  // CVODE mxstep: a bound that turns a stall into an error, not a hang
  // Restart policy (issue 16). keep_history: CVODE carries its history (order, step size, Nordsieck array,
  // Jacobian) across a communication point whose new command moves N_e and w_inj by at most the two bounds;
  // a larger change, the first step, and the first step after snapshot(), restore() or a failure restart it
  // (CVodeReInit). Off by default, by measurement: on the closed loop's WHTC commands (BM_ClosedLoopReplay,
  // rtol 1e-8) continuing across the small per-step jumps took 816 k steps and 106 k error-test failures
  // against 644 k / 53 k with a restart at every communication point (1.83 s against 1.51 s CPU): the error
  // test finds each jump by failing, a fresh order-1 start is cheaper (docs/dieselairpath.md).
  bool keep_history = false;
  JacobianMethod jacobian = JacobianMethod::kExactOxygenColumns;
  double smooth_N_e_change_rpm = 50;
  double smooth_w_inj_change_mg = 5;
};

// Options for one tolerance figure: rtol, and the default absolute tolerances scaled by rtol / 1e-8 (the
// 1 Pa pressure tolerance dominates rtol * p, so tightening rtol alone would change almost nothing).
inline SimulatorOptions options_for_tolerance(double rtol) {
  SimulatorOptions o;
  const double scale = rtol / o.rtol;
  o.rtol = rtol;
  for (double& a : o.atol) a *= scale;
  return o;
}

// A command given at time t_s (effective for the delayed actuators at t_s + delay).
struct CommandSample {
  double t_s;
  Inputs u;
  bool operator==(const CommandSample&) const = default;
};

// Complete simulation state. Plain values only; copyable, comparable, serialisable.
struct Snapshot {
  double t_s = 0;
  State x{};
  std::vector<CommandSample> history;  // ascending t_s; history.back() is the command in force now
  bool operator==(const Snapshot&) const = default;
};

// Cumulative CVODE counters over all segments.
struct SolverStatistics {
  long steps = 0, rhs_evals = 0, rhs_evals_jacobian = 0, jacobian_evals = 0, linear_setups = 0;
  long error_test_failures = 0, nonlinear_conv_failures = 0, reinits = 0;
  long continued = 0;  // communication points CVODE went across with its history (no restart)
};

class Simulator {
 public:
  Simulator(const Parameters& p, const SimulatorOptions& opt = {});
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;
  Simulator(Simulator&&) noexcept;
  Simulator& operator=(Simulator&&) noexcept;

  // Start at time t0 in state x0 (all 8 states) with command u0 in force since forever.
  void initialize(double t0_s, const State& x0, const Inputs& u0);
  // Start at the steady state of u0 (solve_steady_state); returns the steady-state residual achieved.
  double initialize_at_steady_state(double t0_s, const Inputs& u0);

  // Integrate from time() to t_end_s with command u. Throws InvalidInputError for non-finite inputs or
  // t_end_s < time(), SolverError when CVODE fails (with CVODE's flag name and message and the time).
  // After an exception the simulator keeps the last consistent state (the start of the failing segment).
  void step(double t_end_s, const Inputs& u);

  double time() const;
  const State& state() const;
  const Inputs& command() const;          // the command in force
  Inputs delayed_command() const;         // what the actuators see now (after transport delays)
  Signals signals() const;                // all derived signals at time() (throws if undefined there)

  Snapshot snapshot() const;
  void restore(const Snapshot& s);
  // Flat serialisation of a snapshot, for FMU state serialisation.
  static std::vector<double> serialize(const Snapshot& s);
  static Snapshot deserialize(std::span<const double> data);  // throws InvalidInputError if malformed

  const SolverStatistics& statistics() const;
  const Parameters& parameters() const;
  const SimulatorOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dieselmpc::airpath
