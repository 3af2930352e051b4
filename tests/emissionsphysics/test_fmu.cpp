// The EmissionsPhysics FMU through its FMI 2.0 C API (dlopen, as an importer would): its declared
// interface, outputs equal to the library's at the interface-unit conversions, direct feedthrough,
// errors for bad inputs, independent instances in parallel threads.
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "dieselmpc/airpath/steady_state.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"
#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "fmi2/fmi2FunctionTypes.h"
#include "plant_signals.hpp"

namespace ep = dieselmpc::emissionsphysics;
namespace ap = dieselmpc::airpath;

namespace {
const std::string kDir = EMISSIONS_PHYSICS_FMU_DIR;

struct Log {
  std::mutex m;
  std::string text;
};

void logger(fmi2ComponentEnvironment env, fmi2String, fmi2Status, fmi2String category, fmi2String msg, ...) {
  char buf[4096];
  va_list ap;
  va_start(ap, msg);
  std::vsnprintf(buf, sizeof buf, msg, ap);
  va_end(ap);
  auto* log = static_cast<Log*>(env);
  std::lock_guard<std::mutex> lock(log->m);
  log->text += std::string("[") + (category ? category : "") + "] " + buf + "\n";
}

struct Api {
  void* h = nullptr;
  fmi2InstantiateTYPE* instantiate;
  fmi2FreeInstanceTYPE* free_instance;
  fmi2SetupExperimentTYPE* setup;
  fmi2EnterInitializationModeTYPE* enter_init;
  fmi2ExitInitializationModeTYPE* exit_init;
  fmi2SetRealTYPE* set_real;
  fmi2GetRealTYPE* get_real;
  fmi2DoStepTYPE* do_step;
  fmi2TerminateTYPE* terminate;
  Api() {
    const std::string so = kDir + "/binaries/linux64/EmissionsPhysics.so";
    h = dlopen(so.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) throw std::runtime_error("dlopen " + so + ": " + dlerror());
    instantiate = sym<fmi2InstantiateTYPE>("fmi2Instantiate");
    free_instance = sym<fmi2FreeInstanceTYPE>("fmi2FreeInstance");
    setup = sym<fmi2SetupExperimentTYPE>("fmi2SetupExperiment");
    enter_init = sym<fmi2EnterInitializationModeTYPE>("fmi2EnterInitializationMode");
    exit_init = sym<fmi2ExitInitializationModeTYPE>("fmi2ExitInitializationMode");
    set_real = sym<fmi2SetRealTYPE>("fmi2SetReal");
    get_real = sym<fmi2GetRealTYPE>("fmi2GetReal");
    do_step = sym<fmi2DoStepTYPE>("fmi2DoStep");
    terminate = sym<fmi2TerminateTYPE>("fmi2Terminate");
  }
  template <class T>
  T* sym(const char* name) {
    void* p = dlsym(h, name);
    if (!p) throw std::runtime_error(std::string("missing symbol ") + name);
    return reinterpret_cast<T*>(p);
  }
};

Api& api() {
  static Api a;
  return a;
}

const dieselmpc::md::ModelDescription& md() {
  static const auto m = dieselmpc::md::parse_model_description_file(kDir + "/modelDescription.xml");
  return m;
}

const dieselmpc::md::ScalarVariable& var(const std::string& name) {
  for (const auto& v : md().variables)
    if (v.name == name) return v;
  throw std::runtime_error("EmissionsPhysics has no variable " + name);
}

class Instance {
 public:
  explicit Instance(const std::string& name = "cell") {
    cb_ = new fmi2CallbackFunctions{logger, nullptr, nullptr, nullptr, &log_};
    c_ = api().instantiate(name.c_str(), fmi2CoSimulation, md().guid.c_str(), ("file://" + kDir + "/").c_str(), cb_,
                           fmi2False, fmi2False);
    if (!c_) throw std::runtime_error("fmi2Instantiate failed: " + log_.text);
  }
  ~Instance() {
    api().free_instance(c_);
    delete cb_;
  }
  void initialize() {
    ASSERT_EQ(api().setup(c_, fmi2False, 0, 0, fmi2False, 0), fmi2OK);
    ASSERT_EQ(api().enter_init(c_), fmi2OK) << log_.text;
    ASSERT_EQ(api().exit_init(c_), fmi2OK) << log_.text;
  }
  fmi2Status set(const std::string& n, double v) {
    const fmi2ValueReference vr = var(n).value_reference;
    return api().set_real(c_, &vr, 1, &v);
  }
  double get(const std::string& n) {
    const fmi2ValueReference vr = var(n).value_reference;
    double v = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(api().get_real(c_, &vr, 1, &v), fmi2OK) << n << ": " << log_.text;
    return v;
  }
  fmi2Status step(double t, double h) { return api().do_step(c_, t, h, fmi2True); }
  void set_from_plant(const ap::Signals& s, double soi_main_deg_btdc, double p_rail_MPa) {
    for (const auto& [n, v] : std::map<std::string, double>{{"p_im", 1e-3 * s.p_im_Pa}, {"T_1", s.T_1_K},
                                                            {"x_r", s.x_r}, {"x_O_im", s.X_Oim},
                                                            {"X_Oe", s.X_Oe}, {"lambda_O", s.lambda_O},
                                                            {"W_eo", 1e3 * s.W_eo}, {"N_e", s.N_e_rpm},
                                                            {"w_inj", s.w_inj_mg}, {"soi_main", soi_main_deg_btdc},
                                                            {"p_rail", p_rail_MPa}})
      ASSERT_EQ(set(n, v), fmi2OK) << n;
  }
  Log log_;

 private:
  fmi2CallbackFunctions* cb_;
  fmi2Component c_;
};
}  // namespace

TEST(EmissionsPhysicsFmu, DeclaresThePlantFacingInterface) {
  struct Expect {
    const char* name;
    const char* causality;
    const char* unit;
  };
  for (const Expect& e : {Expect{"p_im", "input", "kPa"}, {"T_1", "input", "K"}, {"x_r", "input", "1"},
                          {"x_O_im", "input", "1"}, {"X_Oe", "input", "1"}, {"lambda_O", "input", "1"},
                          {"W_eo", "input", "g/s"}, {"N_e", "input", "rpm"}, {"w_inj", "input", "mg/stroke"},
                          {"soi_main", "input", "deg"}, {"p_rail", "input", "MPa"}, {"NOx", "output", "ppm"},
                          {"soot", "output", "%"}, {"T_pk", "output", "K"}, {"theta50", "output", "deg"}}) {
    const auto& v = var(e.name);
    EXPECT_EQ(v.causality, e.causality) << e.name;
    EXPECT_EQ(v.unit, e.unit) << e.name;
  }
  EXPECT_EQ(var("soot_mg_m3").causality, "output");
  ASSERT_TRUE(md().co_simulation.has_value());
  EXPECT_EQ(md().co_simulation->model_identifier, "EmissionsPhysics");
  const auto findings = dieselmpc::md::check_semantics(md());
  EXPECT_FALSE(dieselmpc::md::has_errors(findings)) << dieselmpc::md::format_findings(findings);
}

TEST(EmissionsPhysicsFmu, StartValuesReadTheReferencePoint) {
  Instance fmu;
  fmu.initialize();
  EXPECT_NEAR(fmu.get("NOx"), 1000, 1.0);
  EXPECT_NEAR(fmu.get("soot"), 2.7, 0.05);
  EXPECT_NEAR(fmu.get("soot_mg_m3"), 8.0, 0.05);
  EXPECT_NEAR(fmu.get("theta50"), 4.0, 1e-12);  // soi_main 6 deg BTDC = -6 deg aTDC
}

TEST(EmissionsPhysicsFmu, OutputsEqualTheLibraryAtInterfaceUnits) {
  const ap::Signals s =
      ap::solve_steady_state(ep::testing::plant_parameters(), ap::Inputs{1800, 200, 50, 70}).signals;
  Instance fmu;
  fmu.initialize();
  double t = 0;
  for (const auto& [soi_btdc, p_rail_MPa] : {std::pair{6.0, 150.0}, {15.0, 80.0}, {0.0, 250.0}, {-3.0, 120.0}}) {
    fmu.set_from_plant(s, soi_btdc, p_rail_MPa);
    const ep::Outputs o = ep::evaluate(ep::Parameters{}, ep::testing::from_plant(s, -soi_btdc, 10 * p_rail_MPa));
    // Direct feedthrough: readable right after the inputs are set ...
    EXPECT_NEAR(fmu.get("NOx"), o.NOx_ppm, 1e-9 * o.NOx_ppm) << soi_btdc;
    // ... and after the step.
    ASSERT_EQ(fmu.step(t, 0.1), fmi2OK) << fmu.log_.text;
    t += 0.1;
    EXPECT_NEAR(fmu.get("NOx"), o.NOx_ppm, 1e-9 * o.NOx_ppm);
    EXPECT_NEAR(fmu.get("soot"), o.opacity_pct, 1e-9 * o.opacity_pct);
    EXPECT_NEAR(fmu.get("soot_mg_m3"), o.soot_mg_m3, 1e-9 * o.soot_mg_m3);
    EXPECT_NEAR(fmu.get("T_pk"), o.T_pk_K, 1e-9 * o.T_pk_K);
    EXPECT_NEAR(fmu.get("p_tdc"), 1e-3 * o.p_tdc_Pa, 1e-9 * o.p_tdc_Pa);
    EXPECT_NEAR(fmu.get("tau_res"), 1e3 * o.tau_res_s, 1e-12);
    EXPECT_NEAR(fmu.get("theta50"), -soi_btdc + 10, 1e-12);
    EXPECT_NEAR(fmu.get("eta_ox"), o.eta_ox, 1e-12);
  }
  // The table row itself, through the FMU: 659 ppm, 12.5 %.
  fmu.set_from_plant(s, 6, 150);
  ASSERT_EQ(fmu.step(t, 0.1), fmi2OK);
  EXPECT_NEAR(fmu.get("NOx"), 659, 1.0);
  EXPECT_NEAR(fmu.get("soot"), 12.5, 0.1);
}

TEST(EmissionsPhysicsFmu, BadInputIsAnErrorNamingIt) {
  {  // NaN: refused by the adapter at fmi2SetReal, naming the variable.
    Instance fmu;
    fmu.initialize();
    EXPECT_EQ(fmu.set("lambda_O", std::numeric_limits<double>::quiet_NaN()), fmi2Error);
    EXPECT_NE(fmu.log_.text.find("'lambda_O'"), std::string::npos) << fmu.log_.text;
  }
  {  // Out of the model's range: fmi2DoStep fails with the model's message (variable, value, time).
    Instance fmu;
    fmu.initialize();
    ASSERT_EQ(fmu.step(0, 0.1), fmi2OK);
    EXPECT_LE(fmu.set("lambda_O", -1.0), fmi2Warning);  // below the declared min: the adapter warns
    EXPECT_EQ(fmu.step(0.1, 0.1), fmi2Error);
    EXPECT_NE(fmu.log_.text.find("'lambda_O' = -1"), std::string::npos) << fmu.log_.text;
    EXPECT_NE(fmu.log_.text.find("t = 0.2 s"), std::string::npos) << fmu.log_.text;
  }
}

TEST(EmissionsPhysicsFmu, OutOfRangeSoiIsAnError) {
  Instance fmu;
  fmu.initialize();
  fmu.set("soi_main", 45.0);  // 45 deg BTDC: outside the model's [-20, 30] deg BTDC
  EXPECT_NE(fmu.step(0, 0.1), fmi2OK);
  EXPECT_NE(fmu.log_.text.find("theta_soi"), std::string::npos) << fmu.log_.text;
}

TEST(EmissionsPhysicsFmu, IndependentInstancesInParallelThreads) {
  std::vector<double> result(4);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([i, &result] {
      Instance fmu("cell" + std::to_string(i));
      fmu.initialize();
      fmu.set("soi_main", 6.0 + 2 * i);
      double t = 0;
      for (int k = 0; k < 200; ++k, t += 0.01) fmu.step(t, 0.01);
      result[static_cast<std::size_t>(i)] = fmu.get("NOx");
    });
  }
  for (auto& th : threads) th.join();
  for (int i = 0; i < 4; ++i) {
    ep::Inputs in;  // the FMU's start values
    in = {155820, 313.79, 0.02661, 0.2314, 0.12405, 2.2349, 0.27689, 1500, 110, -(6.0 + 2 * i), 1500};
    EXPECT_NEAR(result[static_cast<std::size_t>(i)], ep::evaluate(ep::Parameters{}, in).NOx_ppm, 1e-9 * 2000) << i;
  }
}
