// One FMU instance: the FMI 2.0 Co-Simulation state machine around a Unit.
// Internal to the adapter (not part of the unit interface).
#pragma once

#include <cstdint>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "dieselmpc/fmu/export_unit.hpp"
#include "fmi2/fmi2FunctionTypes.h"

namespace dieselmpc::fmu {

// FMI 2.0 CS states (section 4.2.4). stepInProgress/stepCanceled never occur: no async steps.
enum class FmuState : std::uint32_t {
  instantiated = 1,
  initialization_mode = 2,
  step_complete = 3,
  step_failed = 4,
  terminated = 5,
  error = 6,
  fatal = 7,
};
const char* to_string(FmuState s);

// A saved FMU state is its serialized form: one code path for in-process rollback and for
// restoring in another process.
struct SavedState {
  std::vector<std::uint8_t> bytes;
};

class Instance {
 public:
  // Throws on failure (the caller logs and returns NULL).
  // `factory` makes the unit (again at fmi2Reset).
  Instance(UnitFactory factory, std::string instance_name, std::string resource_uri,
           const fmi2CallbackFunctions& cb, bool logging_on);
  ~Instance();

  Logger& logger() { return logger_; }
  FmuState state() const { return state_; }
  const std::string& guid() const { return guid_; }

  // Each returns the fmi2Status and logs its reason. They assume c != NULL.
  fmi2Status set_debug_logging(fmi2Boolean on, size_t n, const fmi2String categories[]);
  fmi2Status setup_experiment(fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                              fmi2Boolean stop_defined, fmi2Real stop);
  fmi2Status enter_initialization_mode();
  fmi2Status exit_initialization_mode();
  fmi2Status terminate();
  fmi2Status reset();

  fmi2Status get_real(const fmi2ValueReference vr[], size_t n, fmi2Real v[]);
  fmi2Status get_integer(const fmi2ValueReference vr[], size_t n, fmi2Integer v[]);
  fmi2Status get_boolean(const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]);
  fmi2Status get_string(const fmi2ValueReference vr[], size_t n, fmi2String v[]);
  fmi2Status set_real(const fmi2ValueReference vr[], size_t n, const fmi2Real v[]);
  fmi2Status set_integer(const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]);
  fmi2Status set_boolean(const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]);
  fmi2Status set_string(const fmi2ValueReference vr[], size_t n, const fmi2String v[]);

  fmi2Status get_fmu_state(fmi2FMUstate* s);
  fmi2Status set_fmu_state(fmi2FMUstate s);
  fmi2Status free_fmu_state(fmi2FMUstate* s);
  fmi2Status serialized_size(fmi2FMUstate s, size_t* size);
  fmi2Status serialize(fmi2FMUstate s, fmi2Byte out[], size_t size);
  fmi2Status deserialize(const fmi2Byte in[], size_t size, fmi2FMUstate* s);

  fmi2Status do_step(fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior);
  fmi2Status get_status(fmi2StatusKind k, fmi2Status* v);
  fmi2Status get_real_status(fmi2StatusKind k, fmi2Real* v);
  fmi2Status get_integer_status(fmi2StatusKind k, fmi2Integer* v);
  fmi2Status get_boolean_status(fmi2StatusKind k, fmi2Boolean* v);
  fmi2Status get_string_status(fmi2StatusKind k, fmi2String* v);

  // Logs `msg` for function `fn`, moves to the error state, returns fmi2Error.
  fmi2Status fail(const char* fn, const std::string& msg);
  // Same, for fmi2Fatal (internal corruption, out of memory).
  fmi2Status fatal(const char* fn, const std::string& msg);
  // Checks the current state is one of `allowed`; otherwise fail() with a clear message.
  bool allowed(const char* fn, std::initializer_list<FmuState> allowed_states, fmi2Status& out);

 private:
  void build_unit();
  const BoundVariable* lookup(const char* fn, fmi2ValueReference vr, VarType t, fmi2Status& out);
  // Whether FMI 2.0 allows setting this variable in the current state.
  bool settable_now(const VariableInfo& v) const;
  template <typename T, typename Check>
  fmi2Status set_values(const char* fn, VarType t, const fmi2ValueReference vr[], size_t n,
                        const T v[], Check check);
  void before_get();
  std::vector<std::uint8_t> save() const;
  void restore(const std::vector<std::uint8_t>& bytes);
  void validate(const std::vector<std::uint8_t>& bytes) const;  // throws StateFormatError
  SavedState* owned(fmi2FMUstate s);

  UnitFactory factory_;
  std::string name_;
  std::string resource_uri_;
  UnitContext ctx_;
  Logger logger_;
  std::unique_ptr<Unit> unit_;
  ModelInfo info_;
  Declaration decl_;
  std::string guid_;

  FmuState state_ = FmuState::instantiated;
  Experiment experiment_;
  double time_s_ = 0.0;
  double last_successful_time_s_ = 0.0;
  bool terminate_requested_ = false;
  bool initial_outputs_dirty_ = true;
  bool feedthrough_dirty_ = false;  // inputs/tunables set since the outputs were computed
  // Per variable index: -1 / +1 while an input sits below / above its declared range (clamped into
  // it), 0 inside; one warning per excursion. Not part of the FMU state (a restored excursion warns again).
  std::vector<signed char> input_excursion_;

  std::set<SavedState*> saved_states_;  // owned; freed with the instance
};

}  // namespace dieselmpc::fmu
