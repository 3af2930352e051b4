// Runs a System with a fixed communication step: Gauss–Seidel (default, in the System's order) or
// Jacobi. Typical use, also in-process from other pipeline steps:
//
//   System sys = load_ssd("engine.ssd", {"plant.N_e0=1500"});
//   ExecutionOptions o;  o.stop = 600;  o.step = 0.01;
//   Execution exe(sys, o);
//   exe.set_input("N_e", TimeSeries(t, n, Interpolation::Linear));
//   exe.add_observer(std::make_shared<CsvRecorder>("out.csv"));
//   RunSummary s = exe.run();
//
// Or step by step: exe.initialize(); while (exe.step()) { exe.value(i) ... } exe.finish();
// Each Execution owns its FMU instances; several may run in parallel threads on one System.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/exogenous.hpp"
#include "dieselmpc/algorithm/observer.hpp"
#include "dieselmpc/algorithm/stepping.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/system/system.hpp"

namespace dieselmpc::master {

// Makes the slave that plays a component (the seam of import/slave.hpp). Default: an Instance of the
// component's Fmu (dlopen'ed, isolated or in-process, as the System loaded it).
using SlaveFactory = std::function<std::unique_ptr<Slave>(const Component& component, bool fmu_debug_logging,
                                                          const Instance::LogSink& log_sink)>;

struct ExecutionOptions {
  Algorithm algorithm = Algorithm::GaussSeidel;
  // Unset: from the .ssd DefaultExperiment (step: its dieselmpc annotation, else the smallest
  // DefaultExperiment stepSize of the FMUs), else an error.
  std::optional<double> start, stop, step;
  std::optional<double> tolerance;  // passed to fmi2SetupExperiment when set
  // On fmi2Discard/fmi2Error from doStep, restore every FMU's state and redo the step as two
  // halves, recursively, at most `max_halvings` deep. Needs canGetAndSetFMUstate on every FMU.
  bool retry_smaller_step = false;
  int max_halvings = 6;
  bool fmu_debug_logging = false;
  // Accumulate each component's wall time (RunSummary::do_step_seconds) and thread CPU time
  // (do_step_cpu_seconds) in its part of each step (Gauss-Seidel: its inputs set, fmi2DoStep, its outputs
  // read; Jacobi: fmi2DoStep): where a run's time goes. Off by default: n + 1 reads of each clock per step.
  bool time_components = false;
  // The thread CPU clock is a system call: about 1.3-1.5 us of CPU per read on this machine (KVM), against
  // 30-80 ns for the wall clock, so timing costs about 7 us per communication step of the four-unit closed
  // loop (12 us with two reads per FMU-step, before session 7).
  // (Reading it on every n-th step only was tried: the read perturbs the step it brackets (cold caches
  // after the kernel entry), and the scaled sums came out 1.5x the thread's total.)
  Instance::LogSink log_sink;  // every message the FMUs log; default: kept only for error reports
  SlaveFactory make_slave;     // empty: an Instance per component
};

class SimulationError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// doStep answered Discard/Error/Fatal (after any retries).
class StepError : public SimulationError {
public:
  StepError(const std::string& msg, std::string component, double time, double step, fmi2Status status,
            std::vector<std::string> log)
      : SimulationError(msg), component_(std::move(component)), time_(time), step_(step), status_(status),
        log_(std::move(log)) {}
  const std::string& component() const { return component_; }
  double time() const { return time_; }
  double step() const { return step_; }
  fmi2Status status() const { return status_; }
  const std::vector<std::string>& log() const { return log_; }

private:
  std::string component_;
  double time_, step_;
  fmi2Status status_;
  std::vector<std::string> log_;
};

struct Signal {
  std::string name;  // "comp.var" or a system port name
  std::string unit;
  enum class Kind { SystemInput, SystemOutput, Variable } kind = Kind::Variable;
  bool connected = false;  // an output feeding a connection, a system input or a system output
  std::size_t component = kSystemSide;
  const ScalarVariable* variable = nullptr;
};

// The data exchange between the slaves (signals, connections, exogenous inputs, observers); the stepping
// itself is a Stepper (algorithm/stepping.hpp) driving this Execution as its Coupling.
class Execution : private Coupling {
public:
  explicit Execution(const System& system, ExecutionOptions options = {});
  ~Execution() override;
  Execution(const Execution&) = delete;
  Execution& operator=(const Execution&) = delete;

  // --- before initialize() ---
  void set_parameter(const std::string& dotted, const std::string& value);
  // `name`: a system input connector, or "comp.var" for an unconnected component input.
  void set_input(const std::string& name, TimeSeries series);
  void set_input(const std::string& name, std::function<double(double)> f);
  void set_input(const std::string& name, double constant);
  // Feeds every series whose name is an input; returns the names that matched nothing.
  std::vector<std::string> set_inputs(const std::vector<std::pair<std::string, TimeSeries>>& series);
  void add_observer(std::shared_ptr<Observer> observer);
  // Adds any variable ("comp.var") to the signals observers can read; returns its index.
  std::size_t add_signal(const std::string& name);

  // --- running ---
  void initialize();  // instantiate, parameters, setup, initialization mode with input propagation
  bool step();        // one communication step; false once the stop time is reached
  RunSummary finish();  // terminate; tells observers
  RunSummary run();     // initialize + step until stop + finish (observers told of failures)

  // --- state (valid after initialize) ---
  double time() const { return time_; }
  double start_time() const { return start_; }
  double stop_time() const { return stop_; }
  double step_size() const { return h_; }
  // When no option, system annotation or FMU DefaultExperiment gave a step: what was chosen ("" otherwise).
  static constexpr int kDefaultStepsPerRun = 500;
  const std::string& step_note() const { return step_note_; }
  std::uint64_t steps_done() const { return steps_; }
  const std::vector<Signal>& signals() const { return signals_; }
  std::optional<std::size_t> find_signal(const std::string& name) const;
  double value(std::size_t signal) const { return values_[signal]; }
  const std::vector<double>& values() const { return values_; }
  const System& system() const { return sys_; }
  Slave& slave(const std::string& component);  // the one playing `component` (after initialize)
  double wall_seconds() const;

private:
  struct Transfer;
  struct Feed;
  void resolve_experiment();
  void initialize_();
  void prepare_inputs();
  void set_inputs_of(std::size_t comp, double t, const std::vector<double>& source,
                     const std::vector<double>& delayed_source);
  void refresh(std::size_t comp);
  [[noreturn]] void fail_step(std::size_t comp, double t, double h, fmi2Status s);
  // Coupling (what the Stepper asks for)
  void refresh_ports(double t) override;
  void remember_step_start() override { saved_values_ = values_; }
  void feed(std::size_t comp, double t, bool from_step_start) override {
    set_inputs_of(comp, t, from_step_start ? saved_values_ : values_, saved_values_);
  }
  void collect(std::size_t comp) override { refresh(comp); }
  void save_values() override { saved_state_values_ = values_; }
  void restore_values() override { values_ = saved_state_values_; }

  const System& sys_;
  ExecutionOptions opt_;
  std::vector<Parameter> extra_params_;
  std::vector<std::unique_ptr<Slave>> inst_;
  std::vector<std::shared_ptr<Observer>> observers_;
  std::vector<Signal> signals_;
  std::vector<double> values_, saved_values_, saved_state_values_;
  std::vector<std::vector<Transfer>> transfers_;    // per target component
  std::vector<std::function<double(double)>> port_feeds_;  // per system input
  struct PortOutput { std::size_t signal, source; double factor, offset; };
  std::vector<PortOutput> port_outputs_;
  std::vector<Feed> direct_feeds_;                 // exogenous values into unconnected component inputs
  std::vector<std::vector<std::size_t>> comp_real_signals_, comp_other_signals_;
  std::vector<std::vector<fmi2ValueReference>> comp_real_vrs_, real_in_vrs_;
  std::vector<std::vector<double>> real_in_buf_;
  std::vector<std::vector<std::size_t>> feeds_of_;  // direct feeds per component
  std::vector<double> scratch_;
  std::unique_ptr<Stepper> stepper_;  // after inst_: destroyed first (it frees the slaves' saved states)
  double start_ = 0, stop_ = 0, h_ = 0, time_ = 0;
  std::uint64_t n_steps_total_ = 0, steps_ = 0;
  std::string step_note_;  // how the step was chosen when nothing gave one
  bool initialized_ = false, finished_ = false, can_vary_step_ = true, any_delayed_ = false;
  std::chrono::steady_clock::time_point wall_start_;
  double cpu_start_ = 0;  // thread_cpu_seconds() at initialization
};

}  // namespace dieselmpc::master
