// The built DieselAirpath FMU through its FMI 2.0 C API (dlopen of binaries/linux64/DieselAirpath.so), the way
// an importer uses it: initialization at the steady state, interface units, input policy, FMU state, threads.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common.hpp"
#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/test_support/fmu_loader.hpp"
#include "fmi2/fmi2Functions.h"

namespace dieselmpc::airpath {
namespace {

const std::string kFmuDir = DMPC_TEST_FMU_DIR "/DieselAirpath";

// The tests' one loader (tests/support): every FMI function under its own name, and the model description.
struct Library : test_support::UnpackedFmu {
  std::string guid;
  std::map<std::string, fmi2ValueReference> vr;

  Library() : UnpackedFmu(kFmuDir) {
    guid = md().guid;
    for (const auto& v : md().variables) vr[v.name] = v.value_reference;
  }
#define DMPC_FN(name) name##TYPE* const name = lib.name;
  DMPC_FN(fmi2Instantiate) DMPC_FN(fmi2FreeInstance) DMPC_FN(fmi2SetupExperiment)
  DMPC_FN(fmi2EnterInitializationMode) DMPC_FN(fmi2ExitInitializationMode) DMPC_FN(fmi2Terminate)
  DMPC_FN(fmi2GetReal) DMPC_FN(fmi2GetBoolean) DMPC_FN(fmi2SetReal) DMPC_FN(fmi2SetBoolean) DMPC_FN(fmi2SetString) DMPC_FN(fmi2DoStep)
  DMPC_FN(fmi2GetFMUstate) DMPC_FN(fmi2SetFMUstate) DMPC_FN(fmi2FreeFMUstate)
  DMPC_FN(fmi2SerializedFMUstateSize) DMPC_FN(fmi2SerializeFMUstate) DMPC_FN(fmi2DeSerializeFMUstate)
#undef DMPC_FN
};

Library& lib() {
  static Library l;
  return l;
}

struct Log {
  std::mutex mu;
  std::vector<std::string> lines;
  int count(const std::string& needle) {
    std::lock_guard<std::mutex> g(mu);
    int n = 0;
    for (const auto& l : lines) n += l.find(needle) != std::string::npos;
    return n;
  }
};

void logger(fmi2ComponentEnvironment env, fmi2String, fmi2Status, fmi2String category, fmi2String message, ...) {
  char buf[4096];
  va_list ap;
  va_start(ap, message);
  std::vsnprintf(buf, sizeof buf, message, ap);
  va_end(ap);
  auto* log = static_cast<Log*>(env);
  std::lock_guard<std::mutex> g(log->mu);
  log->lines.push_back(std::string(category) + ": " + buf);
}

class Instance {
 public:
  explicit Instance(Log& log, const char* name = "airpath")
      : callbacks_{logger, std::calloc, std::free, nullptr, &log} {
    const std::string uri = "file://" + kFmuDir + "/resources";
    c_ = lib().fmi2Instantiate(name, fmi2CoSimulation, lib().guid.c_str(), uri.c_str(), &callbacks_, fmi2False, fmi2True);
    if (!c_) throw std::runtime_error("fmi2Instantiate failed");
  }
  ~Instance() { lib().fmi2FreeInstance(c_); }
  fmi2Component get() const { return c_; }
  fmi2Status set(const std::string& name, double v) {
    const fmi2ValueReference r = lib().vr.at(name);
    return lib().fmi2SetReal(c_, &r, 1, &v);
  }
  fmi2Status set_string(const std::string& name, const std::string& v) {
    const fmi2ValueReference r = lib().vr.at(name);
    const fmi2String sv = v.c_str();
    return lib().fmi2SetString(c_, &r, 1, &sv);
  }
  fmi2Status set_bool(const std::string& name, bool v) {
    const fmi2ValueReference r = lib().vr.at(name);
    const fmi2Boolean b = v ? fmi2True : fmi2False;
    return lib().fmi2SetBoolean(c_, &r, 1, &b);
  }
  double value(const std::string& name) {
    const fmi2ValueReference r = lib().vr.at(name);
    double v = NAN;
    EXPECT_EQ(lib().fmi2GetReal(c_, &r, 1, &v), fmi2OK) << name;
    return v;
  }
  void initialize(const Inputs& u) {
    ASSERT_EQ(lib().fmi2SetupExperiment(c_, fmi2False, 0, 0, fmi2False, 0), fmi2OK);
    ASSERT_EQ(lib().fmi2EnterInitializationMode(c_), fmi2OK);
    set_inputs(u);
    ASSERT_EQ(lib().fmi2ExitInitializationMode(c_), fmi2OK);
  }
  void set_inputs(const Inputs& u) {
    ASSERT_EQ(set("N_e", u.N_e_rpm), fmi2OK);
    ASSERT_EQ(set("w_inj", u.w_inj_mg), fmi2OK);
    ASSERT_EQ(set("u_egr", u.u_egr_pct), fmi2OK);
    ASSERT_EQ(set("u_vgt", u.u_vgt_pct), fmi2OK);
  }
  fmi2Status step(double t, double h) { return lib().fmi2DoStep(c_, t, h, fmi2True); }

 private:
  fmi2CallbackFunctions callbacks_;
  fmi2Component c_ = nullptr;
};

TEST(AirpathFmu, StartsAtTheSteadyStateInInterfaceUnits) {
  Log log;
  Instance fmu(log);
  fmu.initialize(Inputs{1500, 110, 80, 75});
  // Checkpoint row 1 of airpath-mvem.md section 6, in the units of DESIGN.md.
  EXPECT_NEAR(fmu.value("p_im"), 149.592, 0.15);
  EXPECT_NEAR(fmu.value("p_em"), 153.648, 0.15);
  EXPECT_NEAR(fmu.value("maf"), 244.47, 1.2);
  EXPECT_NEAR(fmu.value("chi_egr"), 5.379, 0.03);
  EXPECT_NEAR(fmu.value("lambda_O"), 2.0906, 0.01);
  EXPECT_NEAR(fmu.value("M_e"), 793.31, 4);
  EXPECT_NEAR(fmu.value("T_em"), 729.93, 3.6);
  EXPECT_NEAR(fmu.value("n_t"), 6260.05 * 30 / M_PI, 6);
  EXPECT_NEAR(fmu.value("x_O_im"), 0.225074, 2.3e-4);
  EXPECT_GT(fmu.value("p_rail"), 60);
  EXPECT_NEAR(fmu.value("q_main") + fmu.value("q_pilot"), 110 / 0.832, 1e-9);
  const double p0 = fmu.value("p_im");
  double t = 0;
  for (int k = 0; k < 100; ++k, t += 0.01) ASSERT_EQ(fmu.step(t, 0.01), fmi2OK);
  EXPECT_NEAR(fmu.value("p_im"), p0, 1e-6 * p0);  // no warm-up: it is at rest
}

TEST(AirpathFmu, SameTrajectoryAsTheLibrary) {
  Log log;
  Instance fmu(log);
  fmu.initialize(Inputs{1500, 110, 80, 75});
  Simulator sim(test::params(), options_for_tolerance(fmu.value("rtol")));  // the FMU's default tolerance
  sim.initialize_at_steady_state(0, Inputs{1500, 110, 80, 75});
  fmu.set_inputs(Inputs{1500, 110, 80, 65});
  double t = 0;
  for (int k = 0; k < 50; ++k, t += 0.01) {
    ASSERT_EQ(fmu.step(t, 0.01), fmi2OK);
    sim.step(t + 0.01, Inputs{1500, 110, 80, 65});
    ASSERT_EQ(fmu.value("p_em"), sim.state()[kPem] * 1e-3) << "t = " << t;
    ASSERT_EQ(fmu.value("maf"), sim.signals().W_c * 1e3) << "t = " << t;
  }
}

// The tip-in of emissions-physics.md (1200 rpm, EGR 30 %, VGT 50 %, 100 -> 200 mg, airpath open loop): without
// the smoke limiter lambda_O collapses to ~1.05; with it the ECU holds the fuel back until the boost follows.
double tip_in_min_lambda(bool limiter, double* first_injected, double* active_s) {
  Log log;
  Instance fmu(log);
  EXPECT_EQ(fmu.set_bool("smoke_limiter", limiter), fmi2OK);
  fmu.initialize(Inputs{1200, 100, 30, 50});
  fmu.set_inputs(Inputs{1200, 200, 30, 50});
  double t = 0, lambda_min = 1e9;
  *active_s = 0;
  for (int k = 0; k < 400; ++k, t += 0.01) {
    EXPECT_EQ(fmu.step(t, 0.01), fmi2OK);
    if (k == 0) *first_injected = fmu.value("w_inj_used");
    EXPECT_DOUBLE_EQ(fmu.value("w_inj_requested"), 200);
    EXPECT_LE(fmu.value("w_inj_used"), fmu.value("w_inj_requested"));
    lambda_min = std::min(lambda_min, fmu.value("lambda_O"));
    const fmi2ValueReference r = lib().vr.at("smoke_limiter_active");
    fmi2Boolean b = fmi2False;
    EXPECT_EQ(lib().fmi2GetBoolean(fmu.get(), &r, 1, &b), fmi2OK);
    *active_s += b ? 0.01 : 0.0;
  }
  return lambda_min;
}

TEST(AirpathFmu, SmokeLimiterHoldsLambdaOnATipIn) {
  double first = 0, active_s = 0;
  const double off = tip_in_min_lambda(false, &first, &active_s);
  EXPECT_NEAR(off, 1.05, 0.02);  // emissions-physics.md: min 1.05 at ~0.3 s
  EXPECT_DOUBLE_EQ(first, 200);
  EXPECT_EQ(active_s, 0);
  const double on = tip_in_min_lambda(true, &first, &active_s);
  EXPECT_GE(on, 1.2 - 1e-3);  // lambda_min(1200 rpm) = 1.20; the ECU's estimate errs low in a tip-in
  EXPECT_LT(first, 200);
  EXPECT_GT(active_s, 0.1);
}

TEST(AirpathFmu, OutOfRangeInputsAreClampedWithOneWarningPerExcursion) {
  Log log;
  Instance fmu(log);
  fmu.initialize(Inputs{1500, 110, 30, 60});
  // The declared ranges are the model's: the adapter clamps at fmi2SetReal, warning once per excursion in
  // the declared unit, and the model sees the clamped value.
  double t = 0;
  for (int k = 0; k < 20; ++k, t += 0.01) {
    const fmi2Status expected = k == 0 ? fmi2Warning : fmi2OK;  // the excursion starts at k = 0
    EXPECT_EQ(fmu.set("N_e", 2500), expected);
    EXPECT_EQ(fmu.set("w_inj", 300), expected);
    EXPECT_EQ(fmu.set("u_vgt", 10), expected);
    ASSERT_EQ(fmu.step(t, 0.01), fmi2OK);
  }
  EXPECT_EQ(log.count("'N_e' = 2500 rpm is outside its declared range [500, 2000] rpm: clamped to 2000 rpm"), 1);
  EXPECT_EQ(log.count("'w_inj' = 300 mg/stroke"), 1);
  EXPECT_EQ(log.count("'u_vgt' = 10 %"), 1);
  EXPECT_DOUBLE_EQ(fmu.value("N_e_used"), 2000);
  EXPECT_DOUBLE_EQ(fmu.value("w_inj_requested"), 250);  // the request after clamping (the smoke limiter may inject less)
  EXPECT_LE(fmu.value("w_inj_used"), 250);
  fmu.set_inputs(Inputs{1500, 110, 30, 60});
  ASSERT_EQ(fmu.step(t, 0.01), fmi2OK);
  t += 0.01;
  EXPECT_EQ(fmu.set("N_e", 2500), fmi2Warning);
  ASSERT_EQ(fmu.step(t, 0.01), fmi2OK);
  EXPECT_EQ(log.count("'N_e' = 2500 rpm"), 2);  // a new excursion warns again
  EXPECT_NE(fmu.set("w_inj", NAN), fmi2OK);  // NaN never reaches the model
}

TEST(AirpathFmu, FmuStateAndSerializationReproduceTheTrajectory) {
  Log log;
  Instance fmu(log);
  fmu.initialize(Inputs{1400, 100, 30, 50});
  auto drive = [](Instance& f, double t0, std::vector<double>* out) {
    double t = t0;
    for (int k = 0; k < 60; ++k, t += 0.01) {
      f.set_inputs(Inputs{1400, k % 20 < 10 ? 180.0 : 70.0, 10.0 + (k % 7) * 5, 40.0 + (k % 11) * 3});
      ASSERT_EQ(f.step(t, 0.01), fmi2OK);
      out->push_back(f.value("p_im"));
      out->push_back(f.value("x_O_im"));
      out->push_back(f.value("n_t"));
    }
  };
  std::vector<double> warmup, a, b, c;
  drive(fmu, 0, &warmup);
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib().fmi2GetFMUstate(fmu.get(), &s), fmi2OK);
  size_t n = 0;
  ASSERT_EQ(lib().fmi2SerializedFMUstateSize(fmu.get(), s, &n), fmi2OK);
  std::vector<fmi2Byte> bytes(n);
  ASSERT_EQ(lib().fmi2SerializeFMUstate(fmu.get(), s, bytes.data(), n), fmi2OK);
  drive(fmu, 0.6, &a);
  ASSERT_EQ(lib().fmi2SetFMUstate(fmu.get(), s), fmi2OK);
  drive(fmu, 0.6, &b);
  lib().fmi2FreeFMUstate(fmu.get(), &s);
  Instance other(log, "other");
  other.initialize(Inputs{1000, 50, 0, 90});
  fmi2FMUstate s2 = nullptr;
  ASSERT_EQ(lib().fmi2DeSerializeFMUstate(other.get(), bytes.data(), n, &s2), fmi2OK);
  ASSERT_EQ(lib().fmi2SetFMUstate(other.get(), s2), fmi2OK);
  lib().fmi2FreeFMUstate(other.get(), &s2);
  drive(other, 0.6, &c);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i], b[i]) << i;
    ASSERT_EQ(a[i], c[i]) << i;
  }
}

TEST(AirpathFmu, StartPointParametersAndActuatorBypass) {
  Log log;
  Instance fmu(log);
  ASSERT_EQ(fmu.set_bool("init_from_inputs", false), fmi2OK);
  ASSERT_EQ(fmu.set_bool("actuator_dynamics", false), fmi2OK);
  ASSERT_EQ(fmu.set("N_e_start", 1500), fmi2OK);
  ASSERT_EQ(fmu.set("w_inj_start", 110), fmi2OK);
  ASSERT_EQ(fmu.set("u_egr_start", 80), fmi2OK);
  ASSERT_EQ(fmu.set("u_vgt_start", 30), fmi2OK);
  fmu.initialize(Inputs{1500, 110, 80, 25});  // inputs differ from the start point: a VGT step at t = 0
  EXPECT_NEAR(fmu.value("p_im"), 184.986, 0.185);  // checkpoint row 3
  EXPECT_NEAR(fmu.value("maf"), 234.54, 1.2);
  double w_min = 1e9, t = 0;
  for (int k = 0; k < 60; ++k, t += 0.005) {
    ASSERT_EQ(fmu.step(t, 0.005), fmi2OK);
    w_min = std::min(w_min, fmu.value("maf"));
  }
  EXPECT_NEAR(w_min, 217.5, 0.1);  // the 30 -> 25 undershoot of section 6, without actuator dynamics
}

TEST(AirpathFmu, MissingOrMalformedResourceIsAClearError) {
  Log log;
  Instance fmu(log);
  ASSERT_EQ(fmu.set_string("parameter_file", "/nonexistent/engine.txt"), fmi2OK);
  ASSERT_EQ(lib().fmi2SetupExperiment(fmu.get(), fmi2False, 0, 0, fmi2False, 0), fmi2OK);
  EXPECT_EQ(lib().fmi2EnterInitializationMode(fmu.get()), fmi2Error);
  EXPECT_GE(log.count("/nonexistent/engine.txt"), 1);
  // A malformed map file names file and line.
  const std::string bad = ::testing::TempDir() + "/airpath_bad_maps.csv";
  std::ofstream(bad) << "N_e_rpm,w_inj_mg,p_rail_MPa,soi_main_degBTDC,q_pilot_mm3\n1000,10,abc,2,1\n";
  Instance other(log, "other");
  ASSERT_EQ(other.set_string("fuel_map_file", bad), fmi2OK);
  ASSERT_EQ(lib().fmi2SetupExperiment(other.get(), fmi2False, 0, 0, fmi2False, 0), fmi2OK);
  EXPECT_EQ(lib().fmi2EnterInitializationMode(other.get()), fmi2Error);
  EXPECT_GE(log.count(bad + ":2: column 3"), 1);
}

TEST(AirpathFmu, ParallelInstancesEqualSerialRuns) {
  auto run = [](double fuel, std::vector<double>* out) {
    Log log;
    Instance fmu(log);
    fmu.initialize(Inputs{1200, fuel, 20, 50});
    fmu.set_inputs(Inputs{1600, fuel + 60, 40, 35});
    double t = 0;
    for (int k = 0; k < 100; ++k, t += 0.01) {
      if (fmu.step(t, 0.01) != fmi2OK) return;
      out->push_back(fmu.value("p_im"));
    }
  };
  std::vector<double> serial[2], parallel[2];
  run(60, &serial[0]);
  run(120, &serial[1]);
  std::thread t0(run, 60.0, &parallel[0]), t1(run, 120.0, &parallel[1]);
  t0.join();
  t1.join();
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(serial[i].size(), 100u);
    EXPECT_EQ(serial[i], parallel[i]);
  }
}

}  // namespace
}  // namespace dieselmpc::airpath
