#include "dieselmpc/algorithm/stepping.hpp"

#include <chrono>

#include "dieselmpc/common/cpu_time.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::master {

Stepper::Stepper(std::vector<std::unique_ptr<Slave>>& slaves, std::vector<std::size_t> order, SteppingOptions options)
    : slaves_(slaves), order_(std::move(order)), opt_(options), states_(slaves.size(), nullptr) {
  if (opt_.time_components) {
    do_step_s_.assign(slaves_.size(), 0.0);
    do_step_cpu_s_.assign(slaves_.size(), 0.0);
  }
}

Stepper::~Stepper() { free_states(); }

void Stepper::free_states() {
  for (std::size_t i = 0; i < states_.size() && i < slaves_.size(); ++i)
    if (states_[i] && slaves_[i]) slaves_[i]->free_state(states_[i]);
}

// The clocks are read once per boundary between two slaves' work and the interval charged to the slave that
// ran in it, so n slaves cost n + 1 reads per step instead of 2n. The thread CPU clock is a system call
// (about 1.3 us of CPU on this project's VM), 8 reads per WHTC step were ~0.4 s of a 5 s run.
void Stepper::ClockMarks::start() {
  wall = std::chrono::steady_clock::now();
  cpu = thread_cpu_seconds();
}

void Stepper::ClockMarks::charge(Stepper& s, std::size_t c) {
  const double cpu_now = thread_cpu_seconds();
  const auto wall_now = std::chrono::steady_clock::now();
  s.do_step_cpu_s_[c] += cpu_now - cpu;
  s.do_step_s_[c] += std::chrono::duration<double>(wall_now - wall).count();
  cpu = cpu_now;
  wall = wall_now;
}

fmi2Status Stepper::advance(Coupling& k, double t, double h, std::size_t& failed) {
  k.refresh_ports(t);
  ClockMarks clock;
  if (opt_.algorithm == Algorithm::GaussSeidel) {
    if (opt_.any_delayed) k.remember_step_start();  // the values at t_k, for delayed connections
    if (opt_.time_components) clock.start();
    for (std::size_t c : order_) {
      k.feed(c, t, false);
      fmi2Status s = slaves_[c]->do_step(t, h);
      if (s != fmi2OK && s != fmi2Warning) { failed = c; return s; }
      k.collect(c);
      if (opt_.time_components) clock.charge(*this, c);  // its inputs set, its doStep, its outputs read
    }
  } else {
    k.remember_step_start();
    for (std::size_t c : order_) k.feed(c, t, true);
    if (opt_.time_components) clock.start();
    for (std::size_t c : order_) {
      fmi2Status s = slaves_[c]->do_step(t, h);
      if (s != fmi2OK && s != fmi2Warning) { failed = c; return s; }
      if (opt_.time_components) clock.charge(*this, c);
    }
    for (std::size_t c : order_) k.collect(c);
  }
  return fmi2OK;
}

void Stepper::save_all(Coupling& k) {
  for (std::size_t i = 0; i < slaves_.size(); ++i) states_[i] = slaves_[i]->save_state(states_[i]);
  k.save_values();
}

void Stepper::restore_all(Coupling& k) {
  for (std::size_t i = 0; i < slaves_.size(); ++i) slaves_[i]->restore_state(states_[i]);
  k.restore_values();
}

bool Stepper::step(Coupling& k, double t, double h, StepFailure* failure) { return step_with_retry(k, t, h, 0, failure); }

bool Stepper::step_with_retry(Coupling& k, double t, double h, int depth, StepFailure* failure) {
  if (opt_.retry_smaller_step) save_all(k);
  std::size_t failed = 0;
  fmi2Status s = advance(k, t, h, failed);
  if (s == fmi2OK) return true;
  if (s == fmi2Discard && slaves_[failed]->terminate_requested()) {  // the slave ends the simulation: a normal end
    const double end = slaves_[failed]->last_successful_time().value_or(t);
    terminated_by_ = "component '" + slaves_[failed]->name() + "' ended the simulation at t = " + text::general(end, 12) +
                     " (fmi2Discard with fmi2Terminated, FMI 2.0 section 4.2.3)";
    terminated_at_ = end;
    return true;
  }
  if (!opt_.retry_smaller_step || depth >= opt_.max_halvings || s == fmi2Fatal || s == fmi2Pending) {
    if (failure) *failure = {failed, t, h, s};
    return false;
  }
  restore_all(k);
  ++retries_;
  if (!step_with_retry(k, t, h / 2, depth + 1, failure)) return false;
  return step_with_retry(k, t + h / 2, h / 2, depth + 1, failure);
}

}  // namespace dieselmpc::master
