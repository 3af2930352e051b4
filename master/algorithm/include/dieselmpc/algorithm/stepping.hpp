// How one communication step moves the slaves (libcosim's `algorithm`), apart from the Execution that owns
// the data exchange (signals, connections, exogenous inputs, observers): Gauss–Seidel in the System's order
// or Jacobi, each slave's fmi2DoStep timed on request, and on Discard/Error the retry with two half steps from
// every slave's saved state. Execution implements Coupling; a test or another master can drive Stepper with its
// own.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/import/slave.hpp"

namespace dieselmpc::master {

enum class Algorithm { GaussSeidel, Jacobi };

// What the stepping asks of the data exchange.
class Coupling {
public:
  virtual ~Coupling() = default;
  virtual void refresh_ports(double t) = 0;  // system inputs at t; system outputs from the values
  virtual void remember_step_start() = 0;    // keep the values at t_k (delayed connections, Jacobi's inputs)
  // Sets the slave's inputs at t from the values (from_step_start: from those kept at t_k).
  virtual void feed(std::size_t slave, double t, bool from_step_start) = 0;
  virtual void collect(std::size_t slave) = 0;  // reads the slave's outputs into the values
  virtual void save_values() = 0;               // for a retry: the values before the step
  virtual void restore_values() = 0;
};

struct SteppingOptions {
  Algorithm algorithm = Algorithm::GaussSeidel;
  bool any_delayed = false;  // some connection is delayed by one step (Gauss–Seidel keeps the t_k values)
  bool retry_smaller_step = false;
  int max_halvings = 6;
  bool time_components = false;
};

// How a step that could not be completed ended: which slave, when, and with what.
struct StepFailure {
  std::size_t slave = 0;
  double t = 0, h = 0;
  fmi2Status status = fmi2OK;
};

class Stepper {
public:
  Stepper(std::vector<std::unique_ptr<Slave>>& slaves, std::vector<std::size_t> order, SteppingOptions options);
  ~Stepper();  // frees the saved slave states
  Stepper(const Stepper&) = delete;
  Stepper& operator=(const Stepper&) = delete;

  // Advances every slave over [t, t + h], retrying with halved steps when allowed. Returns false with
  // *failure set when a slave answered Discard/Error/Fatal and no retry was left; true otherwise (also when a
  // slave ended the simulation: terminated_by() then says who and when).
  bool step(Coupling& coupling, double t, double h, StepFailure* failure);
  void free_states();

  std::uint64_t retries() const { return retries_; }
  const std::string& terminated_by() const { return terminated_by_; }
  double terminated_at() const { return terminated_at_; }
  // Per slave: wall and thread CPU time in its part of each step (empty unless options.time_components):
  // Gauss-Seidel: its inputs set, its fmi2DoStep and its outputs read; Jacobi: its fmi2DoStep.
  const std::vector<double>& do_step_seconds() const { return do_step_s_; }
  const std::vector<double>& do_step_cpu_seconds() const { return do_step_cpu_s_; }

private:
  fmi2Status advance(Coupling& coupling, double t, double h, std::size_t& failed);
  // The last clock reads of a timed step (time_components).
  struct ClockMarks {
    std::chrono::steady_clock::time_point wall;
    double cpu = 0;
    void start();
    void charge(Stepper& stepper, std::size_t slave);  // the time since the last read, to this slave
  };
  bool step_with_retry(Coupling& coupling, double t, double h, int depth, StepFailure* failure);
  void save_all(Coupling& coupling);
  void restore_all(Coupling& coupling);

  std::vector<std::unique_ptr<Slave>>& slaves_;
  std::vector<std::size_t> order_;
  SteppingOptions opt_;
  std::vector<fmi2FMUstate> states_;
  std::vector<double> do_step_s_, do_step_cpu_s_;
  std::uint64_t retries_ = 0;
  std::string terminated_by_;
  double terminated_at_ = 0;
};

}  // namespace dieselmpc::master
