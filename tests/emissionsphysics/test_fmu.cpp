// The EmissionsPhysics FMU through its FMI 2.0 C API (dlopen, as an importer would): its declared
// interface, outputs equal to the library's at the interface-unit conversions, direct feedthrough,
// errors for bad inputs, independent instances in parallel threads.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "dieselmpc/dieselairpath/steady_state.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"
#include "fmu_harness.hpp"
#include "plant_signals.hpp"

namespace ep = dieselmpc::emissionsphysics;
namespace ap = dieselmpc::airpath;

namespace {
using ep::testing::FmuInstance;
using ep::testing::FmuLibrary;

FmuLibrary& lib() {
  static FmuLibrary l(DMPC_TEST_FMU_DIR "/EmissionsPhysics", "EmissionsPhysics");
  return l;
}
const dieselmpc::md::ModelDescription& md() { return lib().md(); }
const dieselmpc::md::ScalarVariable& var(const std::string& name) { return lib().var(name); }

class Instance : public FmuInstance {
 public:
  explicit Instance(const std::string& name = "cell") : FmuInstance(lib(), name) {}
  void set_from_plant(const ap::Signals& s, double soi_main_deg_btdc, double p_rail_MPa) {
    for (const auto& [n, v] : std::map<std::string, double>{{"p_im", 1e-3 * s.p_im_Pa}, {"T_1", s.T_1_K},
                                                            {"x_r", s.x_r}, {"x_O_im", s.X_Oim},
                                                            {"X_Oe", s.X_Oe}, {"lambda_O", s.lambda_O},
                                                            {"W_eo", 1e3 * s.W_eo}, {"N_e", s.N_e_rpm},
                                                            {"w_inj", s.w_inj_mg}, {"soi_main", soi_main_deg_btdc},
                                                            {"p_rail", p_rail_MPa}})
      ASSERT_EQ(set(n, v), fmi2OK) << n;
  }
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
  EXPECT_EQ(var("soot_mg_m3").unit, "mg/m3");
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
  {  // Outside the declared range (the model's): clamped into it by the adapter, one warning per excursion.
    Instance fmu;
    fmu.initialize();
    ASSERT_EQ(fmu.step(0, 0.1), fmi2OK);
    ASSERT_EQ(fmu.set("lambda_O", -1.0), fmi2Warning);
    EXPECT_NE(fmu.log_.text.find("input 'lambda_O' = -1 is outside its declared range ["), std::string::npos)
        << fmu.log_.text;
    ASSERT_EQ(fmu.step(0.1, 0.1), fmi2OK) << fmu.log_.text;
    const double nox_clamped = fmu.get("NOx");
    EXPECT_EQ(fmu.set("lambda_O", -2.0), fmi2OK);  // the same excursion: warned already
    ASSERT_EQ(fmu.step(0.2, 0.1), fmi2OK);
    EXPECT_EQ(fmu.get("NOx"), nox_clamped);
    Instance at_min;  // the clamped run is the run at the bound
    at_min.initialize();
    ASSERT_EQ(at_min.set("lambda_O", dieselmpc::emissionsphysics::InputRanges::lambda_O_min), fmi2OK);
    ASSERT_EQ(at_min.step(0, 0.1), fmi2OK) << at_min.log_.text;
    EXPECT_EQ(at_min.get("NOx"), nox_clamped);
  }
}

TEST(EmissionsPhysicsFmu, OutOfRangeInputIsClampedWithAWarningInTheDeclaredUnit) {
  Instance fmu;
  fmu.initialize();
  EXPECT_EQ(fmu.set("soi_main", 45.0), fmi2Warning);  // 45 deg BTDC: outside the model's [-20, 30] deg BTDC
  EXPECT_EQ(fmu.step(0, 0.1), fmi2OK) << fmu.log_.text;
  EXPECT_NE(fmu.log_.text.find("input 'soi_main' = 45 deg is outside its declared range"), std::string::npos)
      << fmu.log_.text;
  EXPECT_EQ(fmu.set("p_im", 0.0), fmi2Warning);  // a tool starting every connector at 0
  EXPECT_NE(fmu.log_.text.find("input 'p_im' = 0 kPa is outside its declared range [10, "), std::string::npos)
      << fmu.log_.text;
  EXPECT_EQ(fmu.step(0.1, 0.1), fmi2OK) << fmu.log_.text;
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
