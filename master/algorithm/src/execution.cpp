#include "dieselmpc/algorithm/execution.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "dieselmpc/common/cpu_time.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::master {

struct Execution::Transfer {
  const ScalarVariable* to = nullptr;
  std::size_t source = 0;  // signal index
  double factor = 1.0, offset = 0.0;
  const Connection* connection = nullptr;
};

struct Execution::Feed {
  std::size_t component = 0;
  const ScalarVariable* to = nullptr;
  std::function<double(double)> f;
  std::string name;
};

namespace {
}  // namespace

Execution::Execution(const System& system, ExecutionOptions options) : sys_(system), opt_(std::move(options)) {
  const auto& comps = sys_.components();
  for (const auto& p : sys_.inputs()) signals_.push_back({p.name, p.unit, Signal::Kind::SystemInput, true});
  port_feeds_.resize(sys_.inputs().size());
  std::map<std::pair<std::size_t, const ScalarVariable*>, std::size_t> output_signal;
  comp_real_signals_.resize(comps.size());
  comp_other_signals_.resize(comps.size());
  comp_real_vrs_.resize(comps.size());
  for (std::size_t c = 0; c < comps.size(); ++c) {
    const auto& md = comps[c].fmu->model_description();
    for (const auto& v : md.variables) {
      if (v.causality != "output" || v.type == VarType::String) continue;
      output_signal[{c, &v}] = signals_.size();
      signals_.push_back({comps[c].name + "." + v.name, md.effective_unit(v), Signal::Kind::Variable, false, c, &v});
    }
  }
  transfers_.resize(comps.size());
  for (const auto& k : sys_.connections()) {
    std::size_t src = k.from_component == kSystemSide ? k.from_input : output_signal.at({k.from_component, k.from});
    signals_[src].connected = true;
    if (k.to_component != kSystemSide) transfers_[k.to_component].push_back({k.to, src, k.factor, k.offset, &k});
    any_delayed_ = any_delayed_ || k.delayed;
  }
  const std::size_t first_out = signals_.size();
  for (const auto& p : sys_.outputs()) signals_.push_back({p.name, p.unit, Signal::Kind::SystemOutput, true});
  for (const auto& k : sys_.connections())
    if (k.to_component == kSystemSide)  // system input -> system output is refused when loading
      port_outputs_.push_back({first_out + k.to_output, output_signal.at({k.from_component, k.from}), k.factor, k.offset});
  for (std::size_t i = 0; i < signals_.size(); ++i) {
    const auto& s = signals_[i];
    if (s.kind != Signal::Kind::Variable) continue;
    (s.variable->type == VarType::Real ? comp_real_signals_ : comp_other_signals_)[s.component].push_back(i);
    if (s.variable->type == VarType::Real) comp_real_vrs_[s.component].push_back(s.variable->value_reference);
  }
  values_.assign(signals_.size(), 0.0);
}

Execution::~Execution() = default;

void Execution::set_parameter(const std::string& dotted, const std::string& value) {
  if (initialized_) throw SimulationError("set_parameter('" + dotted + "') after initialize()");
  extra_params_.push_back(sys_.make_parameter(dotted, value, "set_parameter"));
}

void Execution::set_input(const std::string& name, std::function<double(double)> f) {
  if (initialized_) throw SimulationError("set_input('" + name + "') after initialize()");
  for (std::size_t i = 0; i < sys_.inputs().size(); ++i)
    if (sys_.inputs()[i].name == name) {
      port_feeds_[i] = std::move(f);
      return;
    }
  if (name.find('.') == std::string::npos) {
    std::string known;
    for (const auto& p : sys_.inputs()) known += (known.empty() ? "" : ", ") + p.name;
    throw SimulationError("'" + name + "' is not an input connector of system " + sys_.spec().file.string() +
                          " (inputs: " + (known.empty() ? "none" : known) + "; or use component.variable)");
  }
  auto [c, v] = sys_.resolve(name);
  if (v->causality != "input") throw SimulationError("'" + name + "' has causality=\"" + v->causality + "\", not input");
  for (const auto& t : transfers_[c])
    if (t.to == v) throw SimulationError("'" + name + "' is already fed by " + t.connection->text);
  for (auto& d : direct_feeds_)
    if (d.component == c && d.to == v) {
      d.f = std::move(f);
      return;
    }
  direct_feeds_.push_back({c, v, std::move(f), name});
}

void Execution::set_input(const std::string& name, TimeSeries series) {
  auto s = std::make_shared<TimeSeries>(std::move(series));
  set_input(name, std::function<double(double)>([s](double t) { return s->at(t); }));
}

void Execution::set_input(const std::string& name, double constant) {
  set_input(name, std::function<double(double)>([constant](double) { return constant; }));
}

std::vector<std::string> Execution::set_inputs(const std::vector<std::pair<std::string, TimeSeries>>& series) {
  std::vector<std::string> unmatched;
  for (const auto& [name, ts] : series) {
    bool is_port = false;
    for (const auto& p : sys_.inputs()) is_port = is_port || p.name == name;
    if (!is_port && name.find('.') == std::string::npos) {
      unmatched.push_back(name);
      continue;
    }
    set_input(name, ts);
  }
  return unmatched;
}

void Execution::add_observer(std::shared_ptr<Observer> observer) { observers_.push_back(std::move(observer)); }

std::size_t Execution::add_signal(const std::string& name) {
  if (auto i = find_signal(name)) return *i;
  if (initialized_) throw SimulationError("add_signal('" + name + "') after initialize()");
  auto [c, v] = sys_.resolve(name);
  if (v->type == VarType::String) throw SimulationError("'" + name + "' is a String; only numbers can be recorded");
  std::size_t i = signals_.size();
  signals_.push_back({name, sys_.components()[c].fmu->model_description().effective_unit(*v), Signal::Kind::Variable,
                      false, c, v});
  if (v->type == VarType::Real) {
    comp_real_signals_[c].push_back(i);
    comp_real_vrs_[c].push_back(v->value_reference);
  } else {
    comp_other_signals_[c].push_back(i);
  }
  values_.push_back(0.0);
  return i;
}

std::optional<std::size_t> Execution::find_signal(const std::string& name) const {
  for (std::size_t i = 0; i < signals_.size(); ++i)
    if (signals_[i].name == name) return i;
  return std::nullopt;
}

Slave& Execution::slave(const std::string& component) {
  auto c = sys_.find_component(component);
  if (!c || *c >= inst_.size()) throw SimulationError("no instance of component '" + component + "' (initialized?)");
  return *inst_[*c];
}

double Execution::wall_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start_).count();
}

void Execution::resolve_experiment() {
  const auto& spec = sys_.spec();
  start_ = opt_.start.value_or(spec.start_time.value_or(0.0));
  if (!opt_.stop && !spec.stop_time)
    throw SimulationError(spec.file.string() + ": no stop time (give one on the command line, or a DefaultExperiment stopTime)");
  stop_ = opt_.stop.value_or(spec.stop_time.value_or(0.0));
  // SSP has no step size: the dieselmpc annotation, else the smallest stepSize the FMUs propose.
  std::optional<double> fmu_step;
  for (const auto& c : sys_.components()) {
    const auto& de = c.fmu->model_description().default_experiment;
    if (de && de->step_size && *de->step_size > 0) fmu_step = std::min(fmu_step.value_or(*de->step_size), *de->step_size);
  }
  // None of them: 500 steps over the run (FMPy's default output interval), said by step_note().
  const double fallback_step = (stop_ - start_) / kDefaultStepsPerRun;
  h_ = opt_.step.value_or(spec.step_size.value_or(fmu_step.value_or(fallback_step)));
  if (!opt_.step && !spec.step_size && !fmu_step)
    step_note_ = spec.file.filename().string() + ": no communication step given (no --step, no DefaultExperiment "
                 "annotation org.dieselmpc.experiment stepSize, no FMU DefaultExperiment stepSize): using (stop - "
                 "start) / " + std::to_string(kDefaultStepsPerRun) + " = " + text::general(h_, 12) + " s";
  if (!std::isfinite(start_) || !std::isfinite(stop_) || !(stop_ > start_))
    throw SimulationError("stop time " + text::general(stop_, 12) + " must be after start time " + text::general(start_, 12));
  if (!(h_ > 0.0) || !std::isfinite(h_)) throw SimulationError("communication step " + text::general(h_, 12) + " must be positive");
  double n = (stop_ - start_) / h_;
  if (n > 1e15) throw SimulationError("the interval " + text::general(start_, 12) + ".." + text::general(stop_, 12) + " needs more than 1e15 steps of " + text::general(h_, 12));
  double rn = std::round(n);
  if (std::fabs(n - rn) <= 1e-9 * std::max(1.0, n)) {
    n_steps_total_ = static_cast<std::uint64_t>(rn);
  } else {
    n_steps_total_ = static_cast<std::uint64_t>(std::ceil(n));
    for (const auto& c : sys_.components())
      if (!c.fmu->caps().can_handle_variable_communication_step_size)
        throw SimulationError("the interval " + text::general(start_, 12) + ".." + text::general(stop_, 12) + " is not a multiple of the step " +
                              text::general(h_, 12) + " and component '" + c.name +
                              "' cannot vary its step (canHandleVariableCommunicationStepSize=false)");
  }
  if (n_steps_total_ == 0) n_steps_total_ = 1;
  for (const auto& c : sys_.components())
    can_vary_step_ = can_vary_step_ && c.fmu->caps().can_handle_variable_communication_step_size;
  if (opt_.retry_smaller_step) {
    for (const auto& c : sys_.components()) {
      if (!c.fmu->caps().can_get_and_set_fmu_state)
        throw SimulationError("retry with a smaller step needs FMU state, but component '" + c.name +
                              "' does not declare canGetAndSetFMUstate");
      if (!c.fmu->caps().can_handle_variable_communication_step_size)
        throw SimulationError("retry with a smaller step needs variable steps, but component '" + c.name +
                              "' declares canHandleVariableCommunicationStepSize=false");
    }
  }
}

void Execution::refresh_ports(double t) {
  for (std::size_t i = 0; i < port_feeds_.size(); ++i)
    if (port_feeds_[i]) values_[i] = port_feeds_[i](t);
  for (const auto& o : port_outputs_) values_[o.signal] = o.factor * values_[o.source] + o.offset;
}

void Execution::set_inputs_of(std::size_t c, double t, const std::vector<double>& source,
                              const std::vector<double>& delayed_source) {
  // All Real inputs of a component in one fmi2SetReal (order fixed in prepare_inputs()).
  Slave& in = *inst_[c];
  double* buf = real_in_buf_[c].data();
  std::size_t k = 0;
  for (const auto& tr : transfers_[c]) {
    double x = tr.factor * (tr.connection->delayed ? delayed_source : source)[tr.source] + tr.offset;
    if (!std::isfinite(x))
      throw SimulationError("t = " + text::general(t, 12) + ": " + (std::isnan(x) ? "NaN" : x > 0 ? "+Inf" : "-Inf") +
                            " on connection " + tr.connection->text + " (source " + signals_[tr.source].name + ")");
    if (tr.to->type == VarType::Real) buf[k++] = x;
    else in.set_from_double(*tr.to, x);
  }
  for (std::size_t f : feeds_of_[c]) {
    const auto& d = direct_feeds_[f];
    double x = d.f(t);
    if (!std::isfinite(x))
      throw SimulationError("t = " + text::general(t, 12) + ": exogenous input '" + d.name + "' is " +
                            (std::isnan(x) ? "NaN" : x > 0 ? "+Inf" : "-Inf"));
    if (d.to->type == VarType::Real) buf[k++] = x;
    else in.set_from_double(*d.to, x);
  }
  if (k > 0) in.set_real(real_in_vrs_[c].data(), k, buf);
}

void Execution::prepare_inputs() {
  const std::size_t n = sys_.components().size();
  feeds_of_.assign(n, {});
  real_in_vrs_.assign(n, {});
  real_in_buf_.assign(n, {});
  for (std::size_t f = 0; f < direct_feeds_.size(); ++f) feeds_of_[direct_feeds_[f].component].push_back(f);
  for (std::size_t c = 0; c < n; ++c) {
    for (const auto& tr : transfers_[c])
      if (tr.to->type == VarType::Real) real_in_vrs_[c].push_back(tr.to->value_reference);
    for (std::size_t f : feeds_of_[c])
      if (direct_feeds_[f].to->type == VarType::Real) real_in_vrs_[c].push_back(direct_feeds_[f].to->value_reference);
    real_in_buf_[c].resize(real_in_vrs_[c].size());
  }
}

void Execution::refresh(std::size_t c) {
  auto& idx = comp_real_signals_[c];
  if (!idx.empty()) {
    scratch_.resize(idx.size());
    inst_[c]->get_real(comp_real_vrs_[c].data(), idx.size(), scratch_.data());
    for (std::size_t k = 0; k < idx.size(); ++k) values_[idx[k]] = scratch_[k];
  }
  for (std::size_t i : comp_other_signals_[c]) values_[i] = inst_[c]->get_as_double(*signals_[i].variable);
}

void Execution::initialize() {
  if (initialized_) throw SimulationError("initialize() called twice");
  try {
    initialize_();
  } catch (const FmuError& e) {
    throw SimulationError(std::string("initialization: ") + e.what());
  }
}

void Execution::initialize_() {
  resolve_experiment();
  prepare_inputs();
  wall_start_ = std::chrono::steady_clock::now();
  cpu_start_ = thread_cpu_seconds();
  const auto& comps = sys_.components();
  for (std::size_t i = 0; i < sys_.inputs().size(); ++i) {
    bool used = false;
    for (const auto& k : sys_.connections()) used = used || (k.from_component == kSystemSide && k.from_input == i);
    if (used && !port_feeds_[i])
      throw SimulationError("system input '" + sys_.inputs()[i].name + "' has no value: give it a column in the input "
                            "CSV (--input) or set it in code (Execution::set_input)");
  }
  for (const auto& c : comps) {
    if (opt_.make_slave) inst_.push_back(opt_.make_slave(c, opt_.fmu_debug_logging, opt_.log_sink));
    else inst_.push_back(std::make_unique<Instance>(c.fmu, c.name, opt_.fmu_debug_logging, opt_.log_sink));
    if (!inst_.back()) throw SimulationError("no slave for component '" + c.name + "' (ExecutionOptions::make_slave)");
  }
  auto apply = [&](const Parameter& p) {
    try {
      inst_[p.component]->set_from_text(p.variable->name, p.value);
    } catch (const std::exception& e) {
      throw SimulationError(p.origin + ": setting " + comps[p.component].name + "." + p.variable->name + " = " + p.value +
                            " failed: " + e.what());
    }
  };
  for (const auto& p : sys_.parameters()) apply(p);
  for (const auto& p : extra_params_) apply(p);
  for (auto& in : inst_) in->setup_experiment(start_, stop_, opt_.tolerance);
  for (auto& in : inst_) in->enter_initialization_mode();
  // Propagate inputs through the system until nothing changes: without algebraic loops this
  // settles in at most (number of components + 1) passes.
  refresh_ports(start_);
  for (std::size_t c = 0; c < comps.size(); ++c) refresh(c);
  for (std::size_t pass = 0; pass <= comps.size() + 1; ++pass) {
    std::vector<double> before = values_;
    for (std::size_t c : sys_.gauss_seidel_order()) {
      set_inputs_of(c, start_, values_, values_);
      refresh(c);
    }
    refresh_ports(start_);
    if (values_ == before) break;
  }
  for (auto& in : inst_) in->exit_initialization_mode();
  for (std::size_t c = 0; c < comps.size(); ++c) refresh(c);
  refresh_ports(start_);
  time_ = start_;
  SteppingOptions so;
  so.algorithm = opt_.algorithm;
  so.any_delayed = any_delayed_;
  so.retry_smaller_step = opt_.retry_smaller_step;
  so.max_halvings = opt_.max_halvings;
  so.time_components = opt_.time_components;
  stepper_ = std::make_unique<Stepper>(inst_, sys_.gauss_seidel_order(), so);
  initialized_ = true;
  for (auto& o : observers_) o->started(*this);
}

void Execution::fail_step(std::size_t c, double t, double h, fmi2Status s) {
  Slave& in = *inst_[c];
  auto log = in.recent_log();
  std::string msg = "component '" + in.name() + "' (" + in.origin() + "): fmi2DoStep at t = " +
                    text::general(t, 12) + " with step " + text::general(h, 12) + " returned " + to_string(s);
  if (opt_.retry_smaller_step) msg += " (after " + std::to_string(stepper_->retries()) + " retries with smaller steps)";
  if (s != fmi2Fatal)
    if (auto lt = in.last_successful_time()) msg += "; last successful time " + text::general(*lt, 12);
  msg += log.empty() ? "; the FMU logged nothing" : "; FMU log:";
  for (const auto& l : log) msg += "\n  " + l;
  for (auto& o : observers_) o->failed(*this, msg);
  throw StepError(msg, in.name(), t, h, s, log);
}

bool Execution::step() {
  if (!initialized_) throw SimulationError("step() before initialize()");
  if (finished_ || steps_ >= n_steps_total_) return false;
  const double t = start_ + static_cast<double>(steps_) * h_;
  double h = h_;
  if (steps_ + 1 == n_steps_total_) {
    double last = stop_ - t;
    if (std::fabs(last - h_) > 1e-9 * h_) h = last;  // shortened final step (checked in resolve_experiment)
  }
  try {
    StepFailure f;
    if (!stepper_->step(*this, t, h, &f)) fail_step(f.slave, f.t, f.h, f.status);
  } catch (const StepError&) {
    throw;
  } catch (const FmuError& e) {  // a get/set failing inside the step: say when
    throw SimulationError("t = " + text::general(t, 12) + ": " + e.what());
  }
  if (!stepper_->terminated_by().empty()) {  // ended by a slave: the values of the last complete communication point stay
    time_ = stepper_->terminated_at();
    n_steps_total_ = steps_;
    return false;
  }
  ++steps_;
  time_ = steps_ == n_steps_total_ ? stop_ : start_ + static_cast<double>(steps_) * h_;
  refresh_ports(time_);
  for (auto& o : observers_) o->stepped(*this);
  return steps_ < n_steps_total_;
}

RunSummary Execution::finish() {
  RunSummary r;
  r.steps = steps_;
  r.retries = stepper_ ? stepper_->retries() : 0;
  r.start_time = start_;
  r.stop_time = stop_;
  r.step_size = h_;
  r.end_time = time_;
  if (stepper_) r.terminated_by = stepper_->terminated_by();
  if (!finished_) {
    finished_ = true;
    if (stepper_) stepper_->free_states();
    for (auto& in : inst_) in->terminate();
  }
  r.wall_seconds = wall_seconds();
  r.cpu_seconds = thread_cpu_seconds() - cpu_start_;
  if (stepper_) {
    r.do_step_seconds = stepper_->do_step_seconds();
    r.do_step_cpu_seconds = stepper_->do_step_cpu_seconds();
  }
  r.real_time_factor = r.wall_seconds > 0 ? (time_ - start_) / r.wall_seconds : 0.0;
  for (auto& o : observers_) o->finished(*this, r);
  return r;
}

RunSummary Execution::run() {
  try {
    initialize();
    while (step()) {
    }
  } catch (const StepError&) {
    throw;  // observers already told
  } catch (const std::exception& e) {
    for (auto& o : observers_) o->failed(*this, e.what());
    throw;
  }
  return finish();
}

}  // namespace dieselmpc::master
