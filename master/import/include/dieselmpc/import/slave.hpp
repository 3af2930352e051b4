// What the master steps (libcosim's `slave`): one co-simulation participant with FMI 2.0 Co-Simulation
// semantics, addressed by value reference. Execution (master/algorithm) knows nothing else about it.
// Implementations:
//   Instance (import/fmu.hpp)  an FMU: its library dlopen'ed from the archive, run in a child process
//                              (isolated), or linked into this process (Fmu::in_process, import/in_process.hpp:
//                              fmu/common's adapter over an fmu::Unit, no dlopen)
//   any other                  through ExecutionOptions::make_slave (tests: a mock with scripted answers)
// Errors of a call (fmi2Error/fmi2Fatal) throw FmuError; do_step returns its status instead.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "fmi2/fmi2Functions.h"
#include "dieselmpc/import/model_description.hpp"

namespace dieselmpc::master {

class Slave {
public:
  virtual ~Slave() = default;

  virtual const std::string& name() const = 0;
  virtual const ModelDescription& model_description() const = 0;
  // Where it comes from, for messages (e.g. "DieselAirpath.fmu").
  virtual std::string origin() const = 0;

  virtual void setup_experiment(double start, std::optional<double> stop, std::optional<double> tolerance) = 0;
  virtual void enter_initialization_mode() = 0;
  virtual void exit_initialization_mode() = 0;
  // OK, Warning, Discard, Error or Fatal; never throws for a status.
  virtual fmi2Status do_step(double t, double h) = 0;
  virtual void terminate() = 0;

  virtual void get_real(const fmi2ValueReference* vr, std::size_t n, double* out) = 0;
  virtual void set_real(const fmi2ValueReference* vr, std::size_t n, const double* in) = 0;
  // Any numeric type read as a double (Boolean: 0/1) / written from a double (Integer: must be whole).
  virtual double get_as_double(const ScalarVariable& v) = 0;
  virtual void set_from_double(const ScalarVariable& v, double x) = 0;
  // A value given as text (parameter files, --param), parsed by the variable's type.
  virtual void set_from_text(const std::string& name, const std::string& text) = 0;

  // Saving and restoring the whole state (retry with a smaller step).
  virtual fmi2FMUstate save_state(fmi2FMUstate reuse) = 0;
  virtual void restore_state(fmi2FMUstate s) = 0;
  virtual void free_state(fmi2FMUstate& s) = 0;

  virtual std::optional<double> last_successful_time() = 0;
  virtual bool terminate_requested() = 0;  // asked to end the simulation (fmi2Terminated)
  // The last messages it logged, oldest first, as "[status] category: text".
  virtual std::vector<std::string> recent_log() const = 0;
};

}  // namespace dieselmpc::master
