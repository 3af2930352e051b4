// An imported FMI 2.0 Co-Simulation FMU (Fmu: unpacked archive + model description + bound
// library, shared by its instances) and one instance of it (Instance: typed get/set by name,
// the calling sequence, FMU state, the log it wrote).
#pragma once

#include <atomic>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/import/archive.hpp"
#include "dieselmpc/import/binding.hpp"
#include "dieselmpc/import/isolation.hpp"
#include "dieselmpc/import/model_description.hpp"
#include "dieselmpc/import/slave.hpp"

namespace dieselmpc::master {

struct LoadOptions {
  ExtractLimits limits;
  std::filesystem::path cache_parent;  // where the per-FMU cache folder goes ($TMPDIR by default)
  bool keep_cache = false;             // leave the extracted files behind (debugging)
  // FMI 2.0 rule violations (md::check_semantics) refuse the FMU when strict; otherwise only those
  // that make variables ambiguous (duplicate names, unknown causality/variability) or the FMU
  // anonymous (no modelName, no guid) do, and the
  // rest are kept as warnings() — vendor FMUs often break minor rules and still run.
  bool strict = false;
  // Isolated mode: the FMU's library runs in a child process of its own (master/import/include/dieselmpc/import/isolation.hpp),
  // so that its crash, hang or exit becomes an error of the call that was running instead of the
  // master's end. Each FMI call may take at most call_timeout_seconds (0 = no limit).
  bool isolated = false;
  double call_timeout_seconds = 600;
};

class Fmu {
public:
  // Extracts `fmu_file` into a fresh cache folder, parses and checks modelDescription.xml
  // (FMI 2.0, CoSimulation, modelIdentifier), dlopens binaries/linux64/<modelIdentifier>.so and
  // binds all 34 functions. Throws ImportError naming the file and what is wrong.
  static std::shared_ptr<Fmu> load(const std::filesystem::path& fmu_file, const LoadOptions& options = {});
  // Same, from an already extracted folder (no copy, nothing removed afterwards).
  static std::shared_ptr<Fmu> load_extracted(const std::filesystem::path& root, std::string label = {},
                                             const LoadOptions& options = {});
  // In-process: the FMI functions are those linked into this process (import/in_process.hpp: fmu/common's
  // adapter over one fmu::Unit), not a library's; the model description (checked as load does) and the
  // resources come from `root`, an extracted FMU of the same unit. No dlopen.
  static std::shared_ptr<Fmu> in_process(const std::filesystem::path& root, const Fmi2Api& api, std::string label = {},
                                         const LoadOptions& options = {});
  const std::vector<std::string>& warnings() const { return warnings_; }

  const std::filesystem::path& file() const { return file_; }
  const std::filesystem::path& root() const { return root_; }
  const ModelDescription& model_description() const { return md_; }
  const CoSimulationCaps& caps() const { return *md_.co_simulation; }
  const Fmi2Api& api() const { return api_; }
  bool isolated() const { return isolated_lib_ != nullptr; }
  bool linked_in_process() const { return !lib_ && !isolated_lib_; }
  std::string resource_uri() const;  // file:// URI of <root>/resources, percent-encoded
  // The variable, or ImportError naming the FMU and listing close names.
  const ScalarVariable& variable(const std::string& name) const;

private:
  Fmu() = default;
  friend class Instance;
  void bind_library(const LoadOptions& options);
  void read_model_description(const LoadOptions& options);
  std::filesystem::path file_, root_;
  std::vector<std::string> warnings_;
  mutable std::atomic<int> live_instances_{0};  // for canBeInstantiatedOnlyOncePerProcess
  std::unique_ptr<TempDir> cache_;
  ModelDescription md_;
  std::unique_ptr<SharedLibrary> lib_;
  std::unique_ptr<IsolatedLibrary> isolated_lib_;  // instead of lib_ in isolated mode
  Fmi2Api api_;
};

const char* to_string(fmi2Status s);

// A call into the FMU that answered Error or Fatal (or a value that cannot be converted).
class FmuError : public std::runtime_error {
public:
  FmuError(const std::string& msg, fmi2Status status) : std::runtime_error(msg), status_(status) {}
  fmi2Status status() const { return status_; }

private:
  fmi2Status status_;
};

class Instance : public Slave {
public:
  using LogSink = std::function<void(const std::string& instance, fmi2Status, const std::string& category,
                                     const std::string& message)>;

  // fmi2Instantiate(CoSimulation); throws FmuError with the FMU's log when it returns NULL
  // (e.g. on a GUID mismatch). `visible` = false, `logging_on` enables the FMU's debug logging.
  Instance(std::shared_ptr<const Fmu> fmu, std::string instance_name, bool logging_on = false,
           LogSink sink = {});
  ~Instance() override;  // terminates (if initialized) and frees; never throws
  Instance(const Instance&) = delete;
  Instance& operator=(const Instance&) = delete;

  const std::string& name() const override { return name_; }
  const Fmu& fmu() const { return *fmu_; }
  const ModelDescription& model_description() const override { return fmu_->model_description(); }
  std::string origin() const override { return fmu_->file().filename().string(); }

  void setup_experiment(double start, std::optional<double> stop = std::nullopt,
                        std::optional<double> tolerance = std::nullopt) override;
  void enter_initialization_mode() override;
  void exit_initialization_mode() override;
  // Returns the status (OK, Warning, Discard, Error, Fatal); never throws for a status.
  fmi2Status do_step(double t, double h) override { return do_step(t, h, true); }
  fmi2Status do_step(double t, double h, bool no_set_prior_state);
  void terminate() override;
  void reset();

  // By value reference (fast path used by the algorithm); throw FmuError on Error/Fatal.
  void get_real(const fmi2ValueReference* vr, std::size_t n, double* out) override;
  void set_real(const fmi2ValueReference* vr, std::size_t n, const double* in) override;
  void get_integer(const fmi2ValueReference* vr, std::size_t n, int* out);
  void set_integer(const fmi2ValueReference* vr, std::size_t n, const int* in);
  void get_boolean(const fmi2ValueReference* vr, std::size_t n, int* out);
  void set_boolean(const fmi2ValueReference* vr, std::size_t n, const int* in);

  // By name, type-checked against the model description.
  double get_real(const std::string& name);
  int get_integer(const std::string& name);  // Integer or Enumeration
  bool get_boolean(const std::string& name);
  std::string get_string(const std::string& name);
  void set_real(const std::string& name, double v);
  void set_integer(const std::string& name, int v);
  void set_boolean(const std::string& name, bool v);
  void set_string(const std::string& name, const std::string& v);
  // Any numeric type read as a double (Boolean: 0/1) / written from a double (Integer: must be whole).
  double get_as_double(const ScalarVariable& v) override;
  void set_from_double(const ScalarVariable& v, double x) override;
  // Sets a value given as text (parameter files, --param): parsed according to the variable's type.
  void set_from_text(const std::string& name, const std::string& text) override;

  // FMU state (only when canGetAndSetFMUstate); throw FmuError otherwise.
  bool can_save_state() const { return fmu_->caps().can_get_and_set_fmu_state; }
  fmi2FMUstate save_state(fmi2FMUstate reuse = nullptr) override;
  void restore_state(fmi2FMUstate s) override;
  void free_state(fmi2FMUstate& s) override;
  // Serialization (only when canSerializeFMUstate).
  std::vector<char> serialize_state(fmi2FMUstate s);
  fmi2FMUstate deserialize_state(const std::vector<char>& bytes);

  std::optional<double> last_successful_time() override;  // fmi2GetRealStatus(fmi2LastSuccessfulTime)
  bool terminate_requested() override;  // fmi2GetBooleanStatus(fmi2Terminated) (false when it is not answered)
  // The last messages the FMU logged (at most 64), oldest first, as "[status] category: text".
  std::vector<std::string> recent_log() const override;
  bool fatal() const { return fatal_; }

  // For the C callback only.
  void on_log(fmi2String instance, fmi2Status status, fmi2String category, const char* message);

private:
  void check(fmi2Status s, const char* function, const std::string& detail = {});
  const ScalarVariable& var(const std::string& name, VarType t1, std::optional<VarType> t2 = std::nullopt) const;

  std::shared_ptr<const Fmu> fmu_;
  std::string name_;
  std::unique_ptr<fmi2CallbackFunctions> callbacks_;  // const members: built once, stays put until FreeInstance
  fmi2Component c_ = nullptr;
  LogSink sink_;
  mutable std::mutex log_mutex_;  // FMUs may log from their own threads
  std::deque<std::string> log_;
  bool initialized_ = false, terminated_ = false, fatal_ = false, counted_ = false;
  bool in_initialization_mode_ = false;  // between fmi2EnterInitializationMode and a successful Exit
};

}  // namespace dieselmpc::master
