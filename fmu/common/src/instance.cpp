#include "instance.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/fmu/guid.hpp"
#include "dieselmpc/fmu/resource_uri.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::fmu {

const char* to_string(FmuState s) {
  switch (s) {
    case FmuState::instantiated: return "instantiated";
    case FmuState::initialization_mode: return "initializationMode";
    case FmuState::step_complete: return "stepComplete";
    case FmuState::step_failed: return "stepFailed";
    case FmuState::terminated: return "terminated";
    case FmuState::error: return "error";
    case FmuState::fatal: return "fatal";
  }
  return "?";
}

namespace {

std::string describe(const VariableInfo& v) {
  return "'" + v.name + "' (vr " + std::to_string(v.value_reference) + ", causality=" +
         to_string(v.causality) + ", variability=" + to_string(v.variability) + ")";
}

// An input's value as the unit sees it: clamped into its declared [min, max].
double clamp_input(const VariableInfo& info, double x) {
  if (info.causality != Causality::input) return x;
  if (info.min && x < *info.min) return *info.min;
  if (info.max && x > *info.max) return *info.max;
  return x;
}

// Relative tolerance for comparing the importer's times with the FMU's own.
double time_tolerance(double t) { return 1e-9 * std::max(1.0, std::fabs(t)); }

}  // namespace

Instance::Instance(UnitFactory factory, std::string instance_name, std::string resource_uri,
                   const fmi2CallbackFunctions& cb, bool logging_on)
    : factory_(factory),
      name_(std::move(instance_name)),
      resource_uri_(std::move(resource_uri)),
      logger_(cb.logger, cb.componentEnvironment, name_) {
  if (logging_on) logger_.set_all(true);
  if (!resource_uri_.empty()) ctx_.resource_dir = resource_dir_from_uri(resource_uri_);
  ctx_.logger = &logger_;
  ctx_.instance_name = name_;
  build_unit();
}

Instance::~Instance() {
  for (auto* s : saved_states_) delete s;
}

void Instance::build_unit() {
  // Build completely before replacing anything: if the unit throws, the old one stays intact
  // (the bindings in decl_ point into unit_, so both are replaced together).
  auto unit = factory_(ctx_);
  if (!unit) throw std::runtime_error("the unit factory returned no unit");
  ModelInfo info = unit->model_info();
  Declaration decl;
  unit->declare(decl);
  decl.finalize();
  std::string guid = interface_guid(info, decl);
  decl_ = std::move(decl);
  info_ = std::move(info);
  unit_ = std::move(unit);
  guid_ = std::move(guid);
}

fmi2Status Instance::fail(const char* fn, const std::string& msg) {
  logger_.error(std::string(fn) + ": " + msg);
  if (state_ != FmuState::fatal) state_ = FmuState::error;
  return fmi2Error;
}

fmi2Status Instance::fatal(const char* fn, const std::string& msg) {
  logger_.fatal(std::string(fn) + ": " + msg);
  state_ = FmuState::fatal;
  return fmi2Fatal;
}

bool Instance::allowed(const char* fn, std::initializer_list<FmuState> allowed_states,
                       fmi2Status& out) {
  if (std::find(allowed_states.begin(), allowed_states.end(), state_) != allowed_states.end())
    return true;
  std::string list;
  for (auto s : allowed_states) list += std::string(list.empty() ? "" : ", ") + to_string(s);
  const FmuState was = state_;
  out = fail(fn, std::string("not allowed in state ") + to_string(was) + " (allowed in: " +
                     list + ")");
  return false;
}

fmi2Status Instance::set_debug_logging(fmi2Boolean on, size_t n, const fmi2String categories[]) {
  if (n == 0) {
    logger_.set_all(on != fmi2False);
    return fmi2OK;
  }
  if (categories == nullptr) return fail("fmi2SetDebugLogging", "categories is NULL with nCategories > 0");
  // Validate all names first so an unknown one changes nothing.
  std::vector<LogCategory> cats;
  for (size_t i = 0; i < n; ++i) {
    LogCategory c{};
    if (categories[i] == nullptr || !log_category_from_name(categories[i], c))
      return fail("fmi2SetDebugLogging",
                  std::string("unknown log category '") +
                      (categories[i] ? categories[i] : "(NULL)") +
                      "' (this FMU has: logEvents, logStatusWarning, logStatusDiscard, "
                      "logStatusError, logStatusFatal, logStatusPending, logAll)");
    cats.push_back(c);
  }
  for (auto c : cats) {
    if (c == LogCategory::all)
      logger_.set_all(on != fmi2False);
    else
      logger_.set(c, on != fmi2False);
  }
  return fmi2OK;
}

fmi2Status Instance::setup_experiment(fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stop_defined, fmi2Real stop) {
  constexpr const char* fn = "fmi2SetupExperiment";
  fmi2Status st;
  if (!allowed(fn, {FmuState::instantiated}, st)) return st;
  if (!std::isfinite(start)) return fail(fn, "startTime is not finite (" + text::general(start, 17) + ")");
  if (tol_defined && !(std::isfinite(tol) && tol > 0.0))
    return fail(fn, "tolerance must be finite and > 0, got " + text::general(tol, 17));
  if (stop_defined && !(std::isfinite(stop) && stop >= start))
    return fail(fn, "stopTime " + text::general(stop, 17) + " must be finite and >= startTime " + text::general(start, 17));
  experiment_.tolerance_defined = tol_defined != fmi2False;
  experiment_.tolerance = tol;
  experiment_.start_time_s = start;
  experiment_.stop_time_defined = stop_defined != fmi2False;
  experiment_.stop_time_s = stop;
  time_s_ = start;
  logger_.event(std::string(fn) + ": startTime=" + text::general(start, 17) +
                (experiment_.stop_time_defined ? " stopTime=" + text::general(stop, 17) : std::string()) +
                (experiment_.tolerance_defined ? " tolerance=" + text::general(tol, 17) : std::string()));
  return fmi2OK;
}

fmi2Status Instance::enter_initialization_mode() {
  constexpr const char* fn = "fmi2EnterInitializationMode";
  fmi2Status st;
  if (!allowed(fn, {FmuState::instantiated}, st)) return st;
  time_s_ = experiment_.start_time_s;
  unit_->enter_initialization_mode(experiment_);
  state_ = FmuState::initialization_mode;
  initial_outputs_dirty_ = true;
  logger_.event(fn);
  return fmi2OK;
}

fmi2Status Instance::exit_initialization_mode() {
  constexpr const char* fn = "fmi2ExitInitializationMode";
  fmi2Status st;
  if (!allowed(fn, {FmuState::initialization_mode}, st)) return st;
  unit_->exit_initialization_mode();
  initial_outputs_dirty_ = false;
  feedthrough_dirty_ = false;
  for (const auto& bv : decl_.variables()) {
    if (bv.info.type == VarType::real && bv.info.causality == Causality::output &&
        !std::isfinite(*std::get<double*>(bv.ref)))
      return fail(fn, "output " + describe(bv.info) + " is " +
                          text::general(*std::get<double*>(bv.ref), 17) + " after initialization");
  }
  state_ = FmuState::step_complete;
  last_successful_time_s_ = time_s_;
  logger_.event(fn);
  return fmi2OK;
}

fmi2Status Instance::terminate() {
  constexpr const char* fn = "fmi2Terminate";
  fmi2Status st;
  if (!allowed(fn, {FmuState::step_complete, FmuState::step_failed}, st)) return st;
  unit_->terminate();
  state_ = FmuState::terminated;
  logger_.event(fn);
  return fmi2OK;
}

fmi2Status Instance::reset() {
  constexpr const char* fn = "fmi2Reset";
  fmi2Status st;
  if (!allowed(fn,
               {FmuState::instantiated, FmuState::initialization_mode, FmuState::step_complete,
                FmuState::step_failed, FmuState::terminated, FmuState::error},
               st))
    return st;
  const std::string old_guid = guid_;
  // A fresh unit: nothing the old one computed or cached can survive a reset.
  build_unit();
  if (guid_ != old_guid)
    return fatal(fn, "the unit declared a different interface after reset (GUID " + guid_ +
                         " instead of " + old_guid + ")");
  experiment_ = Experiment{};
  time_s_ = 0.0;
  last_successful_time_s_ = 0.0;
  terminate_requested_ = false;
  initial_outputs_dirty_ = true;
  feedthrough_dirty_ = false;
  input_excursion_.clear();
  state_ = FmuState::instantiated;
  logger_.event(fn);
  return fmi2OK;
}

const BoundVariable* Instance::lookup(const char* fn, fmi2ValueReference vr, VarType t,
                                      fmi2Status& out) {
  const auto& vars = decl_.variables();
  if (vr >= vars.size()) {
    out = fail(fn, "value reference " + std::to_string(vr) + " does not exist (this FMU has 0.." +
                       std::to_string(vars.size() - 1) + ")");
    return nullptr;
  }
  const auto& bv = vars[vr];
  if (bv.info.type != t) {
    out = fail(fn, "value reference " + std::to_string(vr) + " is '" + bv.info.name +
                       "', a " + to_string(bv.info.type) + " variable, not " + to_string(t));
    return nullptr;
  }
  return &bv;
}

void Instance::before_get() {
  if (state_ == FmuState::initialization_mode && initial_outputs_dirty_) {
    unit_->compute_initial_outputs();
    initial_outputs_dirty_ = false;
  } else if (state_ == FmuState::step_complete && feedthrough_dirty_) {
    unit_->update_feedthrough_outputs();
    feedthrough_dirty_ = false;
  }
}

namespace {
constexpr std::initializer_list<FmuState> kGetStates = {
    FmuState::initialization_mode, FmuState::step_complete, FmuState::step_failed,
    FmuState::terminated, FmuState::error};
}

#define DIESELMPC_GET_BODY(FN, VARTYPE, CPP, CONVERT)                                    \
  fmi2Status st = fmi2OK;                                                                \
  if (!allowed(FN, kGetStates, st)) return st;                                           \
  if (n == 0) return fmi2OK;                                                             \
  if (vr == nullptr || v == nullptr) return fail(FN, "vr or value array is NULL");       \
  before_get();                                                                          \
  for (size_t i = 0; i < n; ++i) {                                                       \
    const BoundVariable* bv = lookup(FN, vr[i], VARTYPE, st);                            \
    if (bv == nullptr) return st;                                                        \
    const CPP& x = *std::get<CPP*>(bv->ref);                                             \
    v[i] = CONVERT;                                                                      \
  }                                                                                      \
  return fmi2OK;

fmi2Status Instance::get_real(const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
  DIESELMPC_GET_BODY("fmi2GetReal", VarType::real, double, x)
}
fmi2Status Instance::get_integer(const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
  DIESELMPC_GET_BODY("fmi2GetInteger", VarType::integer, std::int32_t, x)
}
fmi2Status Instance::get_boolean(const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
  DIESELMPC_GET_BODY("fmi2GetBoolean", VarType::boolean, bool, (x ? fmi2True : fmi2False))
}
fmi2Status Instance::get_string(const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
  // The pointers stay valid until the variable is set again or the instance is freed.
  DIESELMPC_GET_BODY("fmi2GetString", VarType::string, std::string, x.c_str())
}
#undef DIESELMPC_GET_BODY

bool Instance::settable_now(const VariableInfo& v) const {
  if (v.variability == Variability::constant) return false;
  const bool is_input = v.causality == Causality::input;
  switch (state_) {
    case FmuState::instantiated:
      return is_input || v.initial == Initial::exact || v.initial == Initial::approx;
    case FmuState::initialization_mode:
      return is_input || v.initial == Initial::exact;
    case FmuState::step_complete:
      return is_input ||
             (v.causality == Causality::parameter && v.variability == Variability::tunable);
    default:
      return false;
  }
}

template <typename T, typename Check>
fmi2Status Instance::set_values(const char* fn, VarType t, const fmi2ValueReference vr[],
                                size_t n, const T v[], Check check) {
  fmi2Status st = fmi2OK;
  if (!allowed(fn, {FmuState::instantiated, FmuState::initialization_mode, FmuState::step_complete},
               st))
    return st;
  if (n == 0) return fmi2OK;
  if (vr == nullptr || v == nullptr) return fail(fn, "vr or value array is NULL");
  // Validate everything first: a rejected call changes nothing.
  std::vector<const BoundVariable*> targets(n);
  fmi2Status result = fmi2OK;
  bool tunable_changed = false;
  for (size_t i = 0; i < n; ++i) {
    const BoundVariable* bv = lookup(fn, vr[i], t, st);
    if (bv == nullptr) return st;
    if (!settable_now(bv->info))
      return fail(fn, "variable " + describe(bv->info) + " cannot be set in state " +
                          to_string(state_));
    std::string problem;
    const fmi2Status s = check(bv->info, v[i], problem);
    if (s == fmi2Error) return fail(fn, problem);
    if (s == fmi2Warning) {
      logger_.warning(std::string(fn) + ": " + problem);
      result = fmi2Warning;
    }
    targets[i] = bv;
    if (state_ == FmuState::step_complete && bv->info.causality == Causality::parameter)
      tunable_changed = true;
  }
  // Inputs outside their declared [min, max] are clamped into it, the same way for every unit: the unit
  // sees only values it declared it handles, and the importer gets one warning per excursion, in the
  // variable's declared unit.
  if constexpr (!std::is_same_v<T, fmi2String>) {
    if (t != VarType::boolean) {
      if (input_excursion_.size() != decl_.variables().size()) input_excursion_.assign(decl_.variables().size(), 0);
      for (size_t i = 0; i < n; ++i) {
        const VariableInfo& info = targets[i]->info;
        if (info.causality != Causality::input) continue;
        const double x = static_cast<double>(v[i]);
        const signed char side = info.min && x < *info.min ? -1 : info.max && x > *info.max ? 1 : 0;
        signed char& excursion = input_excursion_[static_cast<std::size_t>(targets[i] - decl_.variables().data())];
        if (side != 0 && side != excursion) {
          const std::string unit = info.unit.empty() || info.unit == "1" ? "" : " " + info.unit;
          logger_.warning(std::string(fn) + ": input '" + info.name + "' = " + text::general(x, 17) + unit +
                          " is outside its declared range [" + (info.min ? text::general(*info.min, 17) : std::string("-inf")) +
                          ", " + (info.max ? text::general(*info.max, 17) : std::string("inf")) + "]" + unit + ": clamped to " +
                          text::general(side < 0 ? *info.min : *info.max, 17) + unit +
                          " (one warning per excursion)");
          result = fmi2Warning;
        }
        excursion = side;
      }
    }
  }
  // fmi2Integer and fmi2Boolean are both int: dispatch on the variable type, not on T.
  for (size_t i = 0; i < n; ++i) {
    if constexpr (std::is_same_v<T, fmi2String>) {
      *std::get<std::string*>(targets[i]->ref) = v[i];
    } else if constexpr (std::is_same_v<T, fmi2Real>) {
      *std::get<double*>(targets[i]->ref) = clamp_input(targets[i]->info, v[i]);
    } else if (t == VarType::boolean) {
      *std::get<bool*>(targets[i]->ref) = v[i] != fmi2False;
    } else {
      *std::get<std::int32_t*>(targets[i]->ref) =
          static_cast<std::int32_t>(clamp_input(targets[i]->info, static_cast<double>(v[i])));
    }
  }
  if (state_ == FmuState::initialization_mode) initial_outputs_dirty_ = true;
  if (state_ == FmuState::step_complete) feedthrough_dirty_ = true;
  if (tunable_changed) unit_->tunable_parameters_changed();
  return result;
}

namespace {
// Parameters outside [min, max] are refused; inputs are clamped into it by set_values (a master's
// interpolation may overshoot slightly, a tool may start a connector at 0).
template <typename T>
fmi2Status check_range(const VariableInfo& info, T x, std::string& problem) {
  if (info.causality == Causality::input) return fmi2OK;
  const double d = static_cast<double>(x);
  const bool below = info.min && d < *info.min;
  const bool above = info.max && d > *info.max;
  if (!below && !above) return fmi2OK;
  std::ostringstream os;
  os.precision(17);
  os << "value " << d << " of " << describe(info) << " is outside [" 
     << (info.min ? text::general(*info.min, 17) : std::string("-inf")) << ", "
     << (info.max ? text::general(*info.max, 17) : std::string("inf")) << "]";
  problem = os.str();
  return fmi2Error;
}
}  // namespace

fmi2Status Instance::set_real(const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
  return set_values("fmi2SetReal", VarType::real, vr, n, v,
                    [](const VariableInfo& info, fmi2Real x, std::string& problem) {
                      if (!std::isfinite(x)) {
                        problem = "value of " + describe(info) + " is " +
                                  (std::isnan(x) ? "NaN" : (x > 0 ? "+Inf" : "-Inf"));
                        return fmi2Error;
                      }
                      return check_range(info, x, problem);
                    });
}

fmi2Status Instance::set_integer(const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
  return set_values("fmi2SetInteger", VarType::integer, vr, n, v,
                    [](const VariableInfo& info, fmi2Integer x, std::string& problem) {
                      return check_range(info, x, problem);
                    });
}

fmi2Status Instance::set_boolean(const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
  return set_values("fmi2SetBoolean", VarType::boolean, vr, n, v,
                    [](const VariableInfo&, fmi2Boolean, std::string&) { return fmi2OK; });
}

fmi2Status Instance::set_string(const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
  return set_values("fmi2SetString", VarType::string, vr, n, v,
                    [](const VariableInfo& info, fmi2String x, std::string& problem) {
                      if (x == nullptr) {
                        problem = "value of " + describe(info) + " is a NULL string";
                        return fmi2Error;
                      }
                      return fmi2OK;
                    });
}

// ---- FMU state (the byte encoding is instance_state.cpp) ----------------------------

SavedState* Instance::owned(fmi2FMUstate s) {
  auto* p = static_cast<SavedState*>(s);
  return saved_states_.count(p) ? p : nullptr;
}

namespace {
constexpr std::initializer_list<FmuState> kStateApiStates = {
    FmuState::instantiated, FmuState::initialization_mode, FmuState::step_complete,
    FmuState::step_failed, FmuState::terminated, FmuState::error};
}

fmi2Status Instance::get_fmu_state(fmi2FMUstate* s) {
  constexpr const char* fn = "fmi2GetFMUstate";
  fmi2Status st;
  if (!info_.can_get_and_set_fmu_state)
    return fail(fn, "not supported by this FMU (canGetAndSetFMUstate=false)");
  // A state saved in the error state would be no use for recovery.
  if (!allowed(fn, {FmuState::instantiated, FmuState::initialization_mode, FmuState::step_complete,
                    FmuState::step_failed, FmuState::terminated},
               st))
    return st;
  if (s == nullptr) return fail(fn, "FMUstate pointer is NULL");
  SavedState* target = nullptr;
  if (*s != nullptr) {
    target = owned(*s);
    if (target == nullptr)
      return fail(fn, "*FMUstate is neither NULL nor a state of this instance");
  }
  auto bytes = save();
  if (target == nullptr) {
    auto fresh = std::make_unique<SavedState>();
    target = fresh.get();
    saved_states_.insert(fresh.release());
  }
  target->bytes = std::move(bytes);
  *s = target;
  logger_.event(std::string(fn) + ": saved at t=" + text::general(time_s_, 17) + " (" +
                std::to_string(target->bytes.size()) + " bytes)");
  return fmi2OK;
}

fmi2Status Instance::set_fmu_state(fmi2FMUstate s) {
  constexpr const char* fn = "fmi2SetFMUstate";
  fmi2Status st;
  if (!info_.can_get_and_set_fmu_state)
    return fail(fn, "not supported by this FMU (canGetAndSetFMUstate=false)");
  if (!allowed(fn, kStateApiStates, st)) return st;
  SavedState* saved = owned(s);
  if (saved == nullptr) return fail(fn, "FMUstate is NULL or not a state of this instance");
  try {
    restore(saved->bytes);
  } catch (const std::exception& e) {
    return fail(fn, e.what());
  }
  logger_.event(std::string(fn) + ": restored t=" + text::general(time_s_, 17) + " state " + to_string(state_));
  return fmi2OK;
}

fmi2Status Instance::free_fmu_state(fmi2FMUstate* s) {
  constexpr const char* fn = "fmi2FreeFMUstate";
  fmi2Status st;
  if (!allowed(fn, kStateApiStates, st)) return st;
  if (s == nullptr) return fail(fn, "FMUstate pointer is NULL");
  if (*s == nullptr) return fmi2OK;
  SavedState* saved = owned(*s);
  if (saved == nullptr) return fail(fn, "*FMUstate is not a state of this instance");
  saved_states_.erase(saved);
  delete saved;
  *s = nullptr;
  return fmi2OK;
}

fmi2Status Instance::serialized_size(fmi2FMUstate s, size_t* size) {
  constexpr const char* fn = "fmi2SerializedFMUstateSize";
  fmi2Status st;
  if (!info_.can_get_and_set_fmu_state)
    return fail(fn, "not supported by this FMU (canSerializeFMUstate=false)");
  if (!allowed(fn, kStateApiStates, st)) return st;
  SavedState* saved = owned(s);
  if (saved == nullptr) return fail(fn, "FMUstate is NULL or not a state of this instance");
  if (size == nullptr) return fail(fn, "size pointer is NULL");
  *size = saved->bytes.size();
  return fmi2OK;
}

fmi2Status Instance::serialize(fmi2FMUstate s, fmi2Byte out[], size_t size) {
  constexpr const char* fn = "fmi2SerializeFMUstate";
  fmi2Status st;
  if (!info_.can_get_and_set_fmu_state)
    return fail(fn, "not supported by this FMU (canSerializeFMUstate=false)");
  if (!allowed(fn, kStateApiStates, st)) return st;
  SavedState* saved = owned(s);
  if (saved == nullptr) return fail(fn, "FMUstate is NULL or not a state of this instance");
  if (out == nullptr) return fail(fn, "serializedState buffer is NULL");
  if (size != saved->bytes.size())
    return fail(fn, "buffer size " + std::to_string(size) + " differs from the state size " +
                        std::to_string(saved->bytes.size()) +
                        " reported by fmi2SerializedFMUstateSize");
  std::memcpy(out, saved->bytes.data(), size);
  return fmi2OK;
}

fmi2Status Instance::deserialize(const fmi2Byte in[], size_t size, fmi2FMUstate* s) {
  constexpr const char* fn = "fmi2DeSerializeFMUstate";
  fmi2Status st;
  if (!info_.can_get_and_set_fmu_state)
    return fail(fn, "not supported by this FMU (canSerializeFMUstate=false)");
  if (!allowed(fn, kStateApiStates, st)) return st;
  if (s == nullptr) return fail(fn, "FMUstate pointer is NULL");
  if (in == nullptr && size > 0) return fail(fn, "serializedState is NULL");
  SavedState* target = nullptr;
  if (*s != nullptr) {
    target = owned(*s);
    if (target == nullptr) return fail(fn, "*FMUstate is neither NULL nor a state of this instance");
  }
  const auto* b = reinterpret_cast<const std::uint8_t*>(in);
  std::vector<std::uint8_t> bytes(b, b + size);
  try {
    validate(bytes);
  } catch (const std::exception& e) {
    return fail(fn, e.what());
  }
  if (target == nullptr) {
    auto fresh = std::make_unique<SavedState>();
    target = fresh.get();
    saved_states_.insert(fresh.release());
  }
  target->bytes = std::move(bytes);
  *s = target;
  return fmi2OK;
}

// ---- stepping --------------------------------------------------------------------------

fmi2Status Instance::do_step(fmi2Real t, fmi2Real h, fmi2Boolean) {
  constexpr const char* fn = "fmi2DoStep";
  fmi2Status st;
  if (!allowed(fn, {FmuState::step_complete}, st)) return st;
  if (!std::isfinite(t) || !std::isfinite(h))
    return fail(fn, "currentCommunicationPoint " + text::general(t, 17) + " or communicationStepSize " +
                        text::general(h, 17) + " is not finite");
  if (!(h > 0.0)) return fail(fn, "communicationStepSize must be > 0, got " + text::general(h, 17));
  if (std::fabs(t - time_s_) > std::min(time_tolerance(time_s_), 0.01 * h))
    return fail(fn, "currentCommunicationPoint " + text::general(t, 17) + " differs from the FMU's time " +
                        text::general(time_s_, 17) + " (a step was skipped or repeated)");
  if (experiment_.stop_time_defined &&
      t + h > experiment_.stop_time_s + time_tolerance(experiment_.stop_time_s))
    return fail(fn, "the step to t=" + text::general(t + h, 17) + " goes beyond stopTime " +
                        text::general(experiment_.stop_time_s, 17));
  // Within tolerance, the importer's time is authoritative: no drift from summing steps.
  const StepResult r = unit_->do_step(t, h);
  switch (r.status) {
    case StepStatus::ok:
    case StepStatus::warning:
      for (const auto& bv : decl_.variables()) {
        if (bv.info.type == VarType::real && bv.info.causality == Causality::output &&
            !std::isfinite(*std::get<double*>(bv.ref)))
          return fail(fn, "output " + describe(bv.info) + " is " +
                              text::general(*std::get<double*>(bv.ref), 17) + " after the step from t=" +
                              text::general(t, 17) + " (h=" + text::general(h, 17) + ")" +
                              (r.message.empty() ? std::string() : ": " + r.message));
      }
      time_s_ = t + h;
      last_successful_time_s_ = time_s_;
      feedthrough_dirty_ = false;
      if (r.status == StepStatus::warning) {
        logger_.warning(std::string(fn) + " t=" + text::general(t, 17) + ": " + r.message);
        return fmi2Warning;
      }
      return fmi2OK;
    case StepStatus::discard: {
      double last = r.last_successful_time_s.value_or(t);
      if (!std::isfinite(last)) last = t;
      last = std::clamp(last, t, t + h);
      last_successful_time_s_ = last;
      time_s_ = last;
      terminate_requested_ = r.terminate_simulation;
      state_ = FmuState::step_failed;
      logger_.discard(std::string(fn) + " t=" + text::general(t, 17) + " h=" + text::general(h, 17) + ": " + r.message +
                      " (last successful time " + text::general(last, 17) + ")");
      return fmi2Discard;
    }
    case StepStatus::error:
      return fail(fn, "t=" + text::general(t, 17) + " h=" + text::general(h, 17) + ": " + r.message);
  }
  return fail(fn, "unit returned an invalid step status");
}

namespace {
constexpr std::initializer_list<FmuState> kStatusStates = {
    FmuState::step_complete, FmuState::step_failed, FmuState::terminated};
}

fmi2Status Instance::get_status(fmi2StatusKind k, fmi2Status* v) {
  constexpr const char* fn = "fmi2GetStatus";
  fmi2Status st;
  if (!allowed(fn, kStatusStates, st)) return st;
  if (v == nullptr) return fail(fn, "value pointer is NULL");
  // FMI 2.0: a status that is not available is answered with fmi2Discard.
  logger_.discard(std::string(fn) +
                  ": not available (fmi2DoStep never returns fmi2Pending; canRunAsynchronuously=false)");
  return fmi2Discard;
}

fmi2Status Instance::get_real_status(fmi2StatusKind k, fmi2Real* v) {
  constexpr const char* fn = "fmi2GetRealStatus";
  fmi2Status st;
  if (!allowed(fn, kStatusStates, st)) return st;
  if (v == nullptr) return fail(fn, "value pointer is NULL");
  if (k == fmi2LastSuccessfulTime) {
    *v = last_successful_time_s_;
    return fmi2OK;
  }
  logger_.discard(std::string(fn) + ": only fmi2LastSuccessfulTime is available");
  return fmi2Discard;
}

fmi2Status Instance::get_integer_status(fmi2StatusKind, fmi2Integer* v) {
  constexpr const char* fn = "fmi2GetIntegerStatus";
  fmi2Status st;
  if (!allowed(fn, kStatusStates, st)) return st;
  if (v == nullptr) return fail(fn, "value pointer is NULL");
  logger_.discard(std::string(fn) + ": FMI 2.0 defines no Integer status");
  return fmi2Discard;
}

fmi2Status Instance::get_boolean_status(fmi2StatusKind k, fmi2Boolean* v) {
  constexpr const char* fn = "fmi2GetBooleanStatus";
  fmi2Status st;
  if (!allowed(fn, kStatusStates, st)) return st;
  if (v == nullptr) return fail(fn, "value pointer is NULL");
  if (k == fmi2Terminated) {
    *v = terminate_requested_ ? fmi2True : fmi2False;
    return fmi2OK;
  }
  logger_.discard(std::string(fn) + ": only fmi2Terminated is available");
  return fmi2Discard;
}

fmi2Status Instance::get_string_status(fmi2StatusKind, fmi2String* v) {
  constexpr const char* fn = "fmi2GetStringStatus";
  fmi2Status st;
  if (!allowed(fn, kStatusStates, st)) return st;
  if (v == nullptr) return fail(fn, "value pointer is NULL");
  logger_.discard(std::string(fn) + ": no pending step (canRunAsynchronuously=false)");
  return fmi2Discard;
}

}  // namespace dieselmpc::fmu
