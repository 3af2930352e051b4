#include "emissions_nn_unit.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "dieselmpc/emissionsnn/contract.hpp"
#include "dieselmpc/emissionsnn/first_order_lag.hpp"
#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::nn {

namespace {
const char* const kUnitName = "EmissionsNN";
}

// The contract (dieselmpc/emissionsnn/contract.hpp): what `dieselmpc train` keeps by default.
const std::vector<EmissionsNnUnit::Port>& EmissionsNnUnit::input_ports() {
  static const std::vector<Port> ports = [] {
    std::vector<Port> v;
    for (const auto& p : kEmissionsNnInputs) v.push_back({p.name, p.unit});
    return v;
  }();
  return ports;
}

const std::vector<EmissionsNnUnit::Port>& EmissionsNnUnit::output_ports() {
  static const std::vector<Port> ports = [] {
    std::vector<Port> v;
    for (const auto& p : kEmissionsNnOutputs) v.push_back({p.name, p.unit});
    return v;
  }();
  return ports;
}

EmissionsNnUnit::EmissionsNnUnit(const fmu::UnitContext& ctx) : ctx_(ctx) {}

fmu::ModelInfo EmissionsNnUnit::model_info() const {
  fmu::ModelInfo m;
  m.model_name = kUnitName;
  m.model_identifier = kUnitName;
  m.description =
      "Engine-out NOx and soot from a multi-layer perceptron (the paper's 10-1024-512-32-2, ReLU, float32) trained "
      "with the paper's procedure (dieselmpc train); direct feedthrough; stateless, or with memory when the weights "
      "file declares input lags (input_lag lines: inputs through first-order lags kept by the unit)";
  m.author = "dieselmpc";
  m.version = "1.0";
  m.default_experiment.start_time_s = 0.0;
  m.default_experiment.stop_time_s = 10.0;  // any interval (a static map, or lags settled in seconds); 1000 steps
  m.default_experiment.step_size_s = 0.01;
  // The declared variables plus the input lags of a network with memory (save_state) are the whole state.
  m.can_get_and_set_fmu_state = true;
  m.can_handle_variable_communication_step_size = true;
  return m;
}

void EmissionsNnUnit::declare(fmu::Declaration& d) {
  d.string("weights", weights_).parameter()
      .description("weights file (dieselmpc-nn-weights v1): file name in resources/ or an absolute path");
  static const char* const descriptions[10] = {
      "common-rail pressure (ECU base map)",
      "start of main injection, degrees BEFORE TDC (positive = advanced)",
      "main injection quantity",
      "brake torque",
      "engine speed",
      "intake manifold pressure",
      "exhaust manifold pressure",
      "fresh air mass flow (compressor)",
      "EGR valve position, 0 = closed",
      "VGT position, 100 = fully open"};
  // Declared ranges (clamped into by the adapter, one warning per excursion): where the inputs can
  // physically be on this engine, wide of the training data (whose range is the weights file's): speed,
  // fuel and VGT as the plant clamps them, pressures and rail as EmissionsPhysics, u_egr with room for the
  // EGR actuator model's overshoot (the plant's u_egr_eff reaches -8 ... 108 % on the cycles).
  static const double range[10][2] = {{0, 350},   {-20, 30},   {0, 500},   {-1000, 3000}, {500, 2000},
                                      {10, 2000}, {10, 2000},  {0, 2000},  {-20, 120},    {0, 100}};
  const auto& in = input_ports();
  std::vector<std::string> all_inputs;
  for (std::size_t k = 0; k < in.size(); ++k) {
    d.real(in[k].name, in_[k]).input().unit(in[k].unit).range(range[k][0], range[k][1]).description(descriptions[k]);
    all_inputs.push_back(in[k].name);
  }
  // A dense network: every output depends on every input, at every communication point and at
  // initialization (where the weights file decides too).
  std::vector<std::string> initial = all_inputs;
  initial.push_back("weights");
  d.real(signals::NOx, out_[0]).output().unit("ppm").depends_on(all_inputs).initial_depends_on(initial)
      .description("engine-out NOx (as the CLD analyser of the training data), floored at 0");
  d.real(signals::soot, out_[1]).output().unit("%").depends_on(all_inputs).initial_depends_on(initial)
      .description("engine-out smoke opacity (as the opacimeter of the training data), limited to 0-100 %");
  d.real("NOx_net", net_out_[0]).output().unit("ppm").depends_on(all_inputs).initial_depends_on(initial)
      .description("the network's NOx before the physical floor (negative off its training data)");
  d.real("soot_net", net_out_[1]).output().unit("%").depends_on(all_inputs).initial_depends_on(initial)
      .description("the network's opacity before the physical limits");
}

void EmissionsNnUnit::load_weights() {
  const std::filesystem::path p(weights_);
  if (weights_.empty()) throw WeightsError("EmissionsNN: parameter 'weights' is empty (name a weights file)");
  const std::filesystem::path file = p.is_absolute() ? p : ctx_.resource_dir / p;
  weights_path_ = file.string();
  const std::string what = "EmissionsNN: weights file " + weights_path_ + ": ";
  // WeightsError from the reader already names the file (and the header line where it applies).
  MlpInference net = MlpInference::from_file(file);

  const auto& in = input_ports();
  const auto& out = output_ports();
  // The network's memory: lagged inputs of the declared ones (the file's validation checked each lag's source
  // is one of its measured inputs); what is left must be the declared inputs.
  std::vector<Lag> lags;
  for (std::size_t i = 0; i < net.inputs().size(); ++i) {
    const Signal& s = net.inputs()[i];
    if (!s.is_lag()) continue;
    const auto src = std::find_if(in.begin(), in.end(), [&](const Port& p) { return s.lag_source == p.name; });
    if (src == in.end())
      throw WeightsError(what + "input '" + s.name + "' lags '" + s.lag_source + "', which this FMU does not declare");
    lags.push_back({i, static_cast<std::size_t>(src - in.begin()), s.lag_tau_s, 0.0});
  }
  const std::size_t measured = net.input_count() - lags.size();
  if (measured != in.size() || net.output_count() != out.size())
    throw WeightsError(what + "the network has " + std::to_string(measured) + " inputs" +
                       (lags.empty() ? std::string() : " (and " + std::to_string(lags.size()) + " lags of them)") + " and " +
                       std::to_string(net.output_count()) + " outputs; this FMU declares " +
                       std::to_string(in.size()) + " inputs and " + std::to_string(out.size()) + " outputs");
  auto check = [&](const Port& port, std::optional<std::size_t> idx, const std::vector<Signal>& sig,
                   const char* kind) -> std::size_t {
    if (!idx) {
      std::string names;
      for (const auto& s : sig) names += (names.empty() ? "" : ", ") + s.name;
      throw WeightsError(what + "no " + kind + " named '" + port.name + "' (the file's " + kind + "s: " + names + ")");
    }
    if (sig[*idx].is_lag())
      throw WeightsError(what + kind + " '" + port.name + "' is a lag of '" + sig[*idx].lag_source +
                         "' in the file, not the measured input this FMU declares");
    if (sig[*idx].unit != port.unit)
      throw WeightsError(what + kind + " '" + port.name + "' is in " + sig[*idx].unit + ", the FMU's variable in " +
                         port.unit);
    return *idx;
  };
  for (std::size_t k = 0; k < in.size(); ++k) in_map_[k] = check(in[k], net.input_index(in[k].name), net.inputs(), "input");
  for (std::size_t k = 0; k < out.size(); ++k)
    out_map_[k] = check(out[k], net.output_index(out[k].name), net.outputs(), "output");
  x_.assign(net.input_count(), 0.0);
  y_.assign(out.size(), 0.0);
  lags_ = std::move(lags);
  settle_memory();
  net_.emplace(std::move(net));
  loaded_weights_ = weights_;
  std::fill(std::begin(outside_), std::end(outside_), false);
  if (ctx_.logger) {
    ctx_.logger->event("loaded " + weights_path_ + " (" + std::to_string(net_->weights().parameter_count()) +
                       " parameters, kernel " + std::string(to_string(net_->isa())) + ", " +
                       (lags_.empty() ? std::string("static") : "memory of " + std::to_string(lags_.size()) + " input lags") + ")");
    if (!net_->weights().has_input_ranges())
      ctx_.logger->warning("EmissionsNN: weights file " + weights_path_ +
                           " stores no training input range (input_range lines; files written by `dieselmpc train` "
                           "before the range was stored): inputs outside the training data are not reported");
  }
}

// A warning when an input leaves the training data's [min, max] (the network extrapolates there), once
// per excursion: again only after the input came back inside.
void EmissionsNnUnit::check_training_range() {
  const auto& sig = net_->inputs();
  for (std::size_t k = 0; k < 10; ++k) {
    const Signal& s = sig[in_map_[k]];
    if (!s.has_range) continue;
    const bool out = in_[k] < s.range_min || in_[k] > s.range_max;
    if (out && !outside_[k] && ctx_.logger) {
      char msg[320];
      std::snprintf(msg, sizeof msg,
                    "EmissionsNN: input '%s' = %.6g %s at t = %.9g s is outside the training data's range %.6g ... %.6g "
                    "%s: the network extrapolates (warned once per excursion)",
                    s.name.c_str(), in_[k], s.unit.c_str(), time_s_, s.range_min, s.range_max, s.unit.c_str());
      ctx_.logger->warning(msg);
    }
    outside_[k] = out;
  }
}

void EmissionsNnUnit::settle_memory() {
  for (Lag& l : lags_) l.value = in_[l.source];
}

void EmissionsNnUnit::save_state(fmu::StateWriter& w) const {
  for (bool b : outside_) w.write_bool(b);
  // Each lag with what it is (source, time constant), so a state is never restored into another network's memory.
  w.write_u64(lags_.size());
  for (const Lag& l : lags_) {
    w.write_u64(l.source);
    w.write_f64(l.tau_s);
    w.write_f64(l.value);
  }
}

void EmissionsNnUnit::enter_initialization_mode(const fmu::Experiment& exp) {
  time_s_ = exp.start_time_s;
  load_weights();
}

void EmissionsNnUnit::load_state(fmu::StateReader& r) {
  // The restored `weights` may name another file than the one this instance loaded (or none yet).
  if (!net_ || loaded_weights_ != weights_) load_weights();
  for (bool& b : outside_) b = r.read_bool();
  const std::uint64_t n = r.read_u64();
  if (n != lags_.size())
    throw WeightsError("EmissionsNN: the restored state holds " + std::to_string(n) + " input lags, the network of " +
                       weights_path_ + " has " + std::to_string(lags_.size()));
  for (Lag& l : lags_) {
    const std::uint64_t source = r.read_u64();
    const double tau_s = r.read_f64();
    if (source != l.source || tau_s != l.tau_s)
      throw WeightsError("EmissionsNN: the restored state's input lags are not those of the network of " + weights_path_ +
                         " (another input or time constant)");
    l.value = r.read_f64();
  }
}

void EmissionsNnUnit::evaluate(const char* where) {
  if (!net_) throw InferenceError("EmissionsNN: no weights loaded (" + std::string(where) + ")");
  for (std::size_t k = 0; k < 10; ++k) x_[in_map_[k]] = in_[k];
  for (const Lag& l : lags_) x_[l.net_index] = l.value;
  check_training_range();
  try {
    net_->predict(x_, y_);
  } catch (const InferenceError& e) {
    char ctx[96];
    std::snprintf(ctx, sizeof ctx, " at t = %.9g s (%s)", time_s_, where);
    throw InferenceError(e.what() + std::string(ctx));
  }
  for (std::size_t k = 0; k < 2; ++k) net_out_[k] = y_[out_map_[k]];
  // A concentration cannot be negative, nor an opacity above 100 %: a linear output layer extrapolates past
  // both off the training data (e.g. large boost deficits in closed loop), and a controller or KPI fed a
  // negative NOx would be rewarded for it. The raw values stay visible as NOx_net / soot_net.
  out_[0] = std::max(net_out_[0], 0.0);
  out_[1] = std::clamp(net_out_[1], 0.0, 100.0);
}

void EmissionsNnUnit::compute_initial_outputs() {
  settle_memory();  // the run starts in steady state at the initial inputs
  evaluate("initialization");
}

void EmissionsNnUnit::update_feedthrough_outputs() { evaluate("inputs set between steps"); }

fmu::StepResult EmissionsNnUnit::do_step(double t_s, double h_s) {
  // Quasi-static: the outputs at t + h are the network at the inputs held over the step (and, with memory, at
  // the lags of those held inputs at t + h).
  time_s_ = t_s + h_s;
  for (Lag& l : lags_) l.value = first_order_lag_step(l.value, in_[l.source], in_[l.source], h_s, l.tau_s);
  try {
    evaluate("end of doStep");
  } catch (const InferenceError& e) {
    return fmu::StepResult::error(e.what());
  }
  return fmu::StepResult::ok();
}

}  // namespace dieselmpc::nn

DIESELMPC_FMU_UNIT(dieselmpc::nn::EmissionsNnUnit)
