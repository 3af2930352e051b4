#include "dieselmpc/import/fmu.hpp"

#include "dieselmpc/import/in_process.hpp"
#include "dieselmpc/md/model_description.hpp"

#include <cctype>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <utility>

namespace fs = std::filesystem;

namespace dieselmpc::master {

const char* to_string(fmi2Status s) {
  switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
  }
  return "unknown fmi2Status";
}

namespace {

std::string file_uri(const fs::path& p) {
  std::string out = "file://";
  for (unsigned char c : fs::absolute(p).string()) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
      out += static_cast<char>(c);
    } else {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", c);
      out += buf;
    }
  }
  return out;
}

void log_trampoline(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                    fmi2String message, ...) {
  if (!env) return;
  char buf[2048];
  buf[0] = '\0';
  if (message) {
    va_list ap;
    va_start(ap, message);
    std::vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
  }
  static_cast<Instance*>(env)->on_log(instance, status, category, buf);
}

}  // namespace

namespace {
std::mutex in_process_mutex;
InProcessProvider& in_process_provider() {
  static InProcessProvider provider;
  return provider;
}
}  // namespace

InProcessProvider serve_in_process(InProcessProvider provider) {
  std::lock_guard<std::mutex> lock(in_process_mutex);
  std::swap(in_process_provider(), provider);
  return provider;
}

std::shared_ptr<Fmu> in_process_fmu(const fs::path& fmu_file, const LoadOptions& options) {
  InProcessProvider provider;
  {
    std::lock_guard<std::mutex> lock(in_process_mutex);
    provider = in_process_provider();
  }
  return provider ? provider(fmu_file, options) : nullptr;
}

std::shared_ptr<Fmu> Fmu::load(const fs::path& fmu_file, const LoadOptions& options) {
  if (!fs::exists(fmu_file)) throw ImportError(fmu_file.string() + ": FMU file not found");
  if (fs::is_directory(fmu_file)) return load_extracted(fmu_file, {}, options);
  if (!options.isolated)
    if (auto linked = in_process_fmu(fmu_file, options)) return linked;
  std::shared_ptr<Fmu> f(new Fmu());
  f->file_ = fmu_file;
  f->cache_ = std::make_unique<TempDir>("dieselmpc-fmu-", options.cache_parent);
  if (options.keep_cache) f->cache_->keep();
  f->root_ = f->cache_->path();
  extract_archive(fmu_file, f->root_, options.limits);
  f->bind_library(options);
  return f;
}

std::shared_ptr<Fmu> Fmu::load_extracted(const fs::path& root, std::string label, const LoadOptions& options) {
  std::shared_ptr<Fmu> f(new Fmu());
  f->file_ = label.empty() ? root : fs::path(label);
  f->root_ = root;
  f->bind_library(options);
  return f;
}

std::shared_ptr<Fmu> Fmu::in_process(const fs::path& root, const Fmi2Api& api, std::string label,
                                     const LoadOptions& options) {
  std::shared_ptr<Fmu> f(new Fmu());
  f->file_ = label.empty() ? root : fs::path(label);
  f->root_ = root;
  f->read_model_description(options);
  f->api_ = api;
  return f;
}

void Fmu::read_model_description(const LoadOptions& options) {
  fs::path mdp = root_ / "modelDescription.xml";
  if (!fs::exists(mdp)) throw ImportError(file_.string() + ": no modelDescription.xml at the root of the archive");
  try {
    md_ = parse_model_description(mdp);
  } catch (const ImportError& e) {
    std::string m = e.what();
    if (m.rfind(mdp.string(), 0) == 0) m = file_.string() + "!/modelDescription.xml" + m.substr(mdp.string().size());
    throw ImportError(m);
  }
  md_.source = file_.string() + "!/modelDescription.xml";
  {
    std::string fatal;
    for (const auto& p : dieselmpc::md::check_semantics(md_)) {
      // Refused even when lenient: what makes variables ambiguous, and a missing identity.
      const bool ambiguous = p.rule == "name-unique" || p.rule == "causality" || p.rule == "variability" ||
                             p.rule == "guid" || p.rule == "model-name";
      std::string text = dieselmpc::md::format_finding(md_.source, p);
      if (p.severity == dieselmpc::md::Finding::Severity::error && (options.strict || ambiguous)) fatal += "\n  " + text;
      else warnings_.push_back(text);
    }
    if (!fatal.empty()) throw ImportError(file_.string() + ": the model description breaks FMI 2.0 rules:" + fatal);
  }
  if (!md_.co_simulation)
    throw ImportError(md_.source + ": no <CoSimulation> element: not a Co-Simulation FMU (Model Exchange only?)");
  const auto& id = md_.co_simulation->model_identifier;
  if (!dieselmpc::md::is_c_identifier(id))
    throw ImportError(md_.source + ":" + std::to_string(md_.co_simulation->line) + ": modelIdentifier=\"" + id +
                      "\" is not a C identifier");
  if (md_.co_simulation->needs_execution_tool)
    throw ImportError(md_.source + ": needsExecutionTool=\"true\": the FMU needs a tool this master cannot provide");
}

void Fmu::bind_library(const LoadOptions& options) {
  read_model_description(options);
  const auto& id = md_.co_simulation->model_identifier;
  fs::path so = root_ / "binaries" / "linux64" / (id + ".so");
  if (!fs::exists(so))
    throw ImportError(file_.string() + ": binaries/linux64/" + id + ".so not found (no Linux x86-64 binary)");
  if (options.isolated) {
    isolated_lib_ = std::make_unique<IsolatedLibrary>(so, file_.string(), options.call_timeout_seconds);
    api_ = isolated_lib_->api();
    return;
  }
  lib_ = std::make_unique<SharedLibrary>(so);
  try {
    api_ = lib_->bind();
  } catch (const ImportError& e) {
    throw ImportError(file_.string() + ": " + e.what());
  }
}

std::string Fmu::resource_uri() const { return file_uri(root_ / "resources"); }

const ScalarVariable& Fmu::variable(const std::string& name) const {
  if (const auto* v = md_.find(name)) return *v;
  std::string close;
  int shown = 0;
  for (const auto& v : md_.variables) {
    bool similar = v.name.find(name) != std::string::npos || name.find(v.name) != std::string::npos;
    if (!similar && !v.name.empty() && !name.empty() && std::tolower(v.name[0]) == std::tolower(name[0]) &&
        v.name.size() + 2 >= name.size() && name.size() + 2 >= v.name.size())
      similar = true;
    if (similar && shown < 8) { close += (shown++ ? ", " : "") + v.name; }
  }
  throw ImportError(file_.string() + ": no variable named '" + name + "'" +
                    (close.empty() ? "" : " (similar: " + close + ")"));
}

// ---------------------------------------------------------------------------------------------

Instance::Instance(std::shared_ptr<const Fmu> fmu, std::string instance_name, bool logging_on, LogSink sink)
    : fmu_(std::move(fmu)), name_(std::move(instance_name)), sink_(std::move(sink)) {
  if (fmu_->caps().can_be_instantiated_only_once_per_process && fmu_->live_instances_.fetch_add(1) > 0) {
    fmu_->live_instances_.fetch_sub(1);
    throw FmuError(fmu_->file().string() + ": canBeInstantiatedOnlyOncePerProcess=\"true\" and an instance is alive "
                   "(load the FMU again for a second, separate copy)", fmi2Error);
  }
  counted_ = fmu_->caps().can_be_instantiated_only_once_per_process;
  callbacks_.reset(new fmi2CallbackFunctions{log_trampoline, std::calloc, std::free, nullptr, this});
  const auto& md = fmu_->model_description();
  std::string uri = fmu_->resource_uri();
  c_ = fmu_->api().instantiate(name_.c_str(), fmi2CoSimulation, md.guid.c_str(), uri.c_str(), callbacks_.get(),
                               fmi2False, logging_on ? fmi2True : fmi2False);
  if (!c_) {
    if (counted_) fmu_->live_instances_.fetch_sub(1);
    std::string log;
    for (const auto& l : recent_log()) log += "\n  " + l;
    throw FmuError(fmu_->file().string() + ": fmi2Instantiate of '" + name_ + "' returned NULL (GUID \"" + md.guid +
                       "\" rejected, or the FMU failed to start)" + (log.empty() ? " and logged nothing" : "; its log:" + log),
                   fmi2Error);
  }
  if (logging_on) fmu_->api().setDebugLogging(c_, fmi2True, 0, nullptr);
}

Instance::~Instance() {
  if (counted_ && c_) fmu_->live_instances_.fetch_sub(1);
  if (!c_ || fatal_) return;  // after fmi2Fatal no call is allowed, not even FreeInstance
  // fmi2Terminate only from the step states: a run that failed inside initialization mode goes
  // straight to fmi2FreeInstance (FMI 2.0 section 4.2.4; terminating there is illegal).
  if (initialized_ && !terminated_ && !in_initialization_mode_) fmu_->api().terminate(c_);
  fmu_->api().freeInstance(c_);
}

void Instance::on_log(fmi2String instance, fmi2Status status, fmi2String category, const char* message) {
  std::string cat = category ? category : "";
  std::string line = std::string("[") + to_string(status) + "] " + (cat.empty() ? "" : cat + ": ") + message;
  {
    std::lock_guard<std::mutex> lock(log_mutex_);
    log_.push_back(line);
    if (log_.size() > 64) log_.pop_front();
  }
  if (sink_) sink_(instance ? instance : name_, status, cat, message);
}

std::vector<std::string> Instance::recent_log() const {
  std::lock_guard<std::mutex> lock(log_mutex_);
  return {log_.begin(), log_.end()};
}

void Instance::check(fmi2Status s, const char* function, const std::string& detail) {
  if (s == fmi2OK || s == fmi2Warning) return;
  if (s == fmi2Fatal) fatal_ = true;
  std::string log;
  for (const auto& l : recent_log()) log += "\n  " + l;
  throw FmuError("component '" + name_ + "' (" + fmu_->file().filename().string() + "): " + function +
                     (detail.empty() ? "" : " " + detail) + " returned " + to_string(s) +
                     (log.empty() ? "" : "; FMU log:" + log),
                 s);
}

void Instance::setup_experiment(double start, std::optional<double> stop, std::optional<double> tol) {
  check(fmu_->api().setupExperiment(c_, tol ? fmi2True : fmi2False, tol.value_or(0.0), start,
                                    stop ? fmi2True : fmi2False, stop.value_or(0.0)),
        "fmi2SetupExperiment");
}
void Instance::enter_initialization_mode() {
  initialized_ = in_initialization_mode_ = true;  // set first: an Error here still leaves the FMU in this mode
  check(fmu_->api().enterInitializationMode(c_), "fmi2EnterInitializationMode");
}
void Instance::exit_initialization_mode() {
  check(fmu_->api().exitInitializationMode(c_), "fmi2ExitInitializationMode");
  in_initialization_mode_ = false;
}
fmi2Status Instance::do_step(double t, double h, bool no_set_prior) {
  if (fatal_) return fmi2Fatal;
  fmi2Status s = fmu_->api().doStep(c_, t, h, no_set_prior ? fmi2True : fmi2False);
  if (s == fmi2Fatal) fatal_ = true;
  return s;
}
void Instance::terminate() {
  if (!initialized_ || terminated_ || fatal_ || in_initialization_mode_) return;
  terminated_ = true;
  check(fmu_->api().terminate(c_), "fmi2Terminate");
}
void Instance::reset() {
  check(fmu_->api().reset(c_), "fmi2Reset");
  initialized_ = terminated_ = in_initialization_mode_ = false;
}

void Instance::get_real(const fmi2ValueReference* vr, std::size_t n, double* out) {
  check(fmu_->api().getReal(c_, vr, n, out), "fmi2GetReal");
}
void Instance::set_real(const fmi2ValueReference* vr, std::size_t n, const double* in) {
  check(fmu_->api().setReal(c_, vr, n, in), "fmi2SetReal");
}
void Instance::get_integer(const fmi2ValueReference* vr, std::size_t n, int* out) {
  check(fmu_->api().getInteger(c_, vr, n, out), "fmi2GetInteger");
}
void Instance::set_integer(const fmi2ValueReference* vr, std::size_t n, const int* in) {
  check(fmu_->api().setInteger(c_, vr, n, in), "fmi2SetInteger");
}
void Instance::get_boolean(const fmi2ValueReference* vr, std::size_t n, int* out) {
  check(fmu_->api().getBoolean(c_, vr, n, out), "fmi2GetBoolean");
}
void Instance::set_boolean(const fmi2ValueReference* vr, std::size_t n, const int* in) {
  check(fmu_->api().setBoolean(c_, vr, n, in), "fmi2SetBoolean");
}

const ScalarVariable& Instance::var(const std::string& name, VarType t1, std::optional<VarType> t2) const {
  const auto& v = fmu_->variable(name);
  if (v.type != t1 && (!t2 || v.type != *t2))
    throw FmuError("component '" + name_ + "': variable '" + name + "' is " + to_string(v.type) + ", not " +
                       to_string(t1),
                   fmi2Error);
  return v;
}

double Instance::get_real(const std::string& name) {
  double x = 0;
  get_real(&var(name, VarType::Real).value_reference, 1, &x);
  return x;
}
int Instance::get_integer(const std::string& name) {
  int x = 0;
  get_integer(&var(name, VarType::Integer, VarType::Enumeration).value_reference, 1, &x);
  return x;
}
bool Instance::get_boolean(const std::string& name) {
  int x = 0;
  get_boolean(&var(name, VarType::Boolean).value_reference, 1, &x);
  return x != 0;
}
std::string Instance::get_string(const std::string& name) {
  fmi2String s = nullptr;
  const auto& v = var(name, VarType::String);
  check(fmu_->api().getString(c_, &v.value_reference, 1, &s), "fmi2GetString", "'" + name + "'");
  return s ? s : "";
}
void Instance::set_real(const std::string& name, double x) {
  set_real(&var(name, VarType::Real).value_reference, 1, &x);
}
void Instance::set_integer(const std::string& name, int x) {
  set_integer(&var(name, VarType::Integer, VarType::Enumeration).value_reference, 1, &x);
}
void Instance::set_boolean(const std::string& name, bool b) {
  int x = b ? fmi2True : fmi2False;
  set_boolean(&var(name, VarType::Boolean).value_reference, 1, &x);
}
void Instance::set_string(const std::string& name, const std::string& s) {
  const auto& v = var(name, VarType::String);
  fmi2String p = s.c_str();
  check(fmu_->api().setString(c_, &v.value_reference, 1, &p), "fmi2SetString", "'" + name + "'");
}

double Instance::get_as_double(const ScalarVariable& v) {
  switch (v.type) {
    case VarType::Real: { double x; get_real(&v.value_reference, 1, &x); return x; }
    case VarType::Integer:
    case VarType::Enumeration: { int x; get_integer(&v.value_reference, 1, &x); return x; }
    case VarType::Boolean: { int x; get_boolean(&v.value_reference, 1, &x); return x ? 1.0 : 0.0; }
    case VarType::String: break;
  }
  throw FmuError("component '" + name_ + "': variable '" + v.name + "' is a String, not a number", fmi2Error);
}

void Instance::set_from_double(const ScalarVariable& v, double x) {
  switch (v.type) {
    case VarType::Real: set_real(&v.value_reference, 1, &x); return;
    case VarType::Integer:
    case VarType::Enumeration: {
      if (!std::isfinite(x) || x != std::nearbyint(x) || std::fabs(x) > 2147483647.0)
        throw FmuError("component '" + name_ + "': " + std::to_string(x) + " is not a valid Integer for '" + v.name + "'",
                       fmi2Error);
      int i = static_cast<int>(x);
      set_integer(&v.value_reference, 1, &i);
      return;
    }
    case VarType::Boolean: {
      int b = x != 0.0 ? fmi2True : fmi2False;
      set_boolean(&v.value_reference, 1, &b);
      return;
    }
    case VarType::String: break;
  }
  throw FmuError("component '" + name_ + "': variable '" + v.name + "' is a String, not a number", fmi2Error);
}

void Instance::set_from_text(const std::string& name, const std::string& text) {
  const auto& v = fmu_->variable(name);
  auto bad = [&](const char* what) {
    throw FmuError("component '" + name_ + "': '" + text + "' is not " + what + " (variable '" + name + "' is " +
                       to_string(v.type) + ")",
                   fmi2Error);
  };
  switch (v.type) {
    case VarType::String: set_string(name, text); return;
    case VarType::Boolean:
      if (text == "true" || text == "1") set_boolean(name, true);
      else if (text == "false" || text == "0") set_boolean(name, false);
      else bad("a boolean (true/false)");
      return;
    default: {
      char* end = nullptr;
      double x = std::strtod(text.c_str(), &end);
      if (text.empty() || *end != '\0') bad("a number");
      set_from_double(v, x);
    }
  }
}

fmi2FMUstate Instance::save_state(fmi2FMUstate reuse) {
  if (!can_save_state())
    throw FmuError("component '" + name_ + "': the FMU does not declare canGetAndSetFMUstate", fmi2Error);
  fmi2FMUstate s = reuse;
  check(fmu_->api().getFMUstate(c_, &s), "fmi2GetFMUstate");
  return s;
}
void Instance::restore_state(fmi2FMUstate s) { check(fmu_->api().setFMUstate(c_, s), "fmi2SetFMUstate"); }
void Instance::free_state(fmi2FMUstate& s) {
  if (!s || fatal_) return;
  fmu_->api().freeFMUstate(c_, &s);
  s = nullptr;
}

std::vector<char> Instance::serialize_state(fmi2FMUstate s) {
  if (!fmu_->caps().can_serialize_fmu_state)
    throw FmuError("component '" + name_ + "': the FMU does not declare canSerializeFMUstate", fmi2Error);
  std::size_t size = 0;
  check(fmu_->api().serializedFMUstateSize(c_, s, &size), "fmi2SerializedFMUstateSize");
  std::vector<char> bytes(size);
  check(fmu_->api().serializeFMUstate(c_, s, bytes.data(), size), "fmi2SerializeFMUstate");
  return bytes;
}

fmi2FMUstate Instance::deserialize_state(const std::vector<char>& bytes) {
  if (!fmu_->caps().can_serialize_fmu_state)
    throw FmuError("component '" + name_ + "': the FMU does not declare canSerializeFMUstate", fmi2Error);
  fmi2FMUstate s = nullptr;
  check(fmu_->api().deSerializeFMUstate(c_, bytes.data(), bytes.size(), &s), "fmi2DeSerializeFMUstate");
  return s;
}

std::optional<double> Instance::last_successful_time() {
  double t = 0;
  if (fatal_) return std::nullopt;
  if (fmu_->api().getRealStatus(c_, fmi2LastSuccessfulTime, &t) != fmi2OK) return std::nullopt;
  return t;
}

bool Instance::terminate_requested() {
  fmi2Boolean b = fmi2False;
  if (!fmu_->api().getBooleanStatus || fmu_->api().getBooleanStatus(c_, fmi2Terminated, &b) != fmi2OK) return false;
  return b != fmi2False;
}

}  // namespace dieselmpc::master
