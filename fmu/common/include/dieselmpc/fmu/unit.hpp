// The C++ unit interface. A unit is a plain C++ class; the one adapter in fmu/common turns
// it into an FMI 2.0 Co-Simulation FMU. See docs/fmu-layer.md for the contract.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "dieselmpc/fmu/logger.hpp"
#include "dieselmpc/fmu/state_io.hpp"
#include "dieselmpc/fmu/variable.hpp"

namespace dieselmpc::fmu {

struct DefaultExperiment {
  std::optional<double> start_time_s, stop_time_s, tolerance, step_size_s;
};

// Per-unit model information (the <fmiModelDescription> and <CoSimulation> attributes).
struct ModelInfo {
  std::string model_name;        // e.g. "DieselAirpath"; also the .fmu file name
  std::string model_identifier;  // C identifier; the shared library's file name
  std::string description;
  std::string author;
  std::string version;           // the unit's own version string
  DefaultExperiment default_experiment;
  // Honest capability flags. The adapter implements Get/Set/Free/Serialize FMU state for
  // every unit; a unit sets this false when its save_state/load_state do not capture
  // everything its future outputs depend on.
  bool can_get_and_set_fmu_state = true;
  bool can_handle_variable_communication_step_size = true;
};

// What the importer passed to fmi2SetupExperiment.
struct Experiment {
  bool tolerance_defined = false;
  double tolerance = 0.0;
  double start_time_s = 0.0;
  bool stop_time_defined = false;
  double stop_time_s = 0.0;
};

enum class StepStatus { ok, warning, discard, error };

struct StepResult {
  StepStatus status = StepStatus::ok;
  std::string message;  // logged with the status' category; required for non-ok
  // For discard: the time up to which the step was computed (default: the step start).
  std::optional<double> last_successful_time_s;
  // For discard: the unit cannot continue at all (fmi2GetBooleanStatus(fmi2Terminated)).
  bool terminate_simulation = false;

  static StepResult ok() { return {}; }
  static StepResult warning(std::string m) { return {StepStatus::warning, std::move(m), {}, false}; }
  static StepResult discard(std::string m) { return {StepStatus::discard, std::move(m), {}, false}; }
  static StepResult error(std::string m) { return {StepStatus::error, std::move(m), {}, false}; }
};

struct UnitContext {
  std::filesystem::path resource_dir;  // decoded local path of the FMU's resources/ (may be empty)
  const Logger* logger = nullptr;      // never null when the adapter constructs a unit
  std::string instance_name;
};

// Lifecycle, as the adapter drives it (t in s):
//   construct(ctx) -> declare(d) -> [importer sets start values] ->
//   enter_initialization_mode(exp) -> [importer sets exact params/inputs;
//   compute_initial_outputs() before it reads values] -> exit_initialization_mode() ->
//   { [inputs set] [update_feedthrough_outputs() before a read] do_step(t, h) [outputs read] }*
//   -> terminate()
// fmi2Reset destroys the unit and constructs a fresh one (nothing can survive a reset).
// Any hook may throw (std::exception): the adapter answers fmi2Error with the message.
class Unit {
 public:
  virtual ~Unit() = default;

  virtual ModelInfo model_info() const = 0;
  // Declare every variable, bound to members. Called once per constructed unit, also by the
  // modelDescription generator at build time: do no I/O here.
  virtual void declare(Declaration& d) = 0;

  // Parameters set before fmi2EnterInitializationMode are in the members. Load resource
  // files here (the parameter values may name them).
  virtual void enter_initialization_mode(const Experiment& exp) {}
  // In initialization mode, before the importer reads values after it set some: compute the
  // InitialUnknowns (outputs, calculated parameters) from the current parameters and inputs.
  virtual void compute_initial_outputs() {}
  // Leave initialization: outputs must be valid when this returns.
  virtual void exit_initialization_mode() { compute_initial_outputs(); }
  // Advance from t_s to t_s + h_s with the inputs currently in the members; update outputs.
  virtual StepResult do_step(double t_s, double h_s) = 0;
  // Between steps, before the importer reads values after it set inputs or tunable
  // parameters: recompute the outputs that depend on them directly (declared depends_on),
  // from the current state; never advance the state. Default: outputs keep the values of
  // the last step (right for units without direct feedthrough).
  virtual void update_feedthrough_outputs() {}
  // A tunable parameter was set between steps (called once per fmi2Set* call).
  virtual void tunable_parameters_changed() {}
  virtual void terminate() {}

  // Hidden state only: the adapter saves and restores every declared variable itself and
  // writes them into the members before load_state() runs. load_state() may be called on a
  // unit that was never initialized (restore in a fresh instance, another process): it must
  // rebuild whatever it needs (reload resources, re-create solver memory).
  virtual void save_state(StateWriter& w) const {}
  virtual void load_state(StateReader& r) {}
};

}  // namespace dieselmpc::fmu
