// What an Execution tells the observers (recorders, KPIs, progress) while it runs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace dieselmpc::master {

class Execution;

struct RunSummary {
  std::uint64_t steps = 0;    // communication steps completed
  std::uint64_t retries = 0;  // steps redone with a smaller step after a Discard/Error
  double start_time = 0, stop_time = 0, step_size = 0;
  double end_time = 0;        // where the run ended (stop_time unless it failed)
  double wall_seconds = 0;
  // CPU time of the thread that ran the execution (CLOCK_THREAD_CPUTIME_ID), from initialization to the
  // end: unlike wall time it does not count other processes' time on a shared machine.
  double cpu_seconds = 0;
  double real_time_factor = 0;  // simulated seconds per wall-clock second
  // Per component (System order), the wall time and the thread CPU time spent in its part of the steps
  // (ExecutionOptions::time_components says which part); empty unless time_components.
  std::vector<double> do_step_seconds, do_step_cpu_seconds;
  bool failed = false;
  std::string failure;
  // A component asked to end the simulation (fmi2Discard with fmi2GetBooleanStatus(fmi2Terminated)
  // true, FMI 2.0 section 4.2.3): a normal end at end_time, not a failure; the message says who and when.
  std::string terminated_by;
};

class Observer {
public:
  virtual ~Observer() = default;
  virtual void started(const Execution&) {}  // after initialization: values at the start time
  virtual void stepped(const Execution&) {}  // after every communication step
  virtual void finished(const Execution&, const RunSummary&) {}
  virtual void failed(const Execution&, const std::string& /*message*/) {}
};

}  // namespace dieselmpc::master
