// The two FMUs of the virtual test cell coupled as the system file connects them (by name): the plant
// DieselAirpath feeds EmissionsPhysics. Checks the interface contract (every EmissionsPhysics input is a
// plant variable of the same name and unit) and runs the tip-in through both binaries, against the same
// scenario computed with the libraries (Simulator + fuel-system maps + evaluate()).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dieselairpath/fuel_maps.hpp"
#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/emissionsphysics/interface_units.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"
#include "fmu_harness.hpp"
#include "plant_signals.hpp"

namespace ep = dieselmpc::emissionsphysics;
namespace ap = dieselmpc::airpath;
using ep::testing::FmuInstance;
using ep::testing::FmuLibrary;

namespace {
FmuLibrary& plant_lib() {
  static FmuLibrary l(DMPC_TEST_FMU_DIR "/DieselAirpath", "DieselAirpath");
  return l;
}
FmuLibrary& emissions_lib() {
  static FmuLibrary l(DMPC_TEST_FMU_DIR "/EmissionsPhysics", "EmissionsPhysics");
  return l;
}
std::vector<std::string> emissions_inputs() {
  std::vector<std::string> names;
  for (const auto& v : emissions_lib().md().variables)
    if (v.causality == "input") names.push_back(v.name);
  return names;
}
}  // namespace

TEST(EmissionsPhysicsCoupled, EveryInputIsAPlantVariableOfTheSameNameAndUnit) {
  const auto names = emissions_inputs();
  ASSERT_EQ(names.size(), 11u);
  for (const auto& n : names) {
    const auto* p = plant_lib().find(n);
    ASSERT_NE(p, nullptr) << "DieselAirpath has no variable '" << n << "'";
    // N_e and w_inj are the plant's own inputs (the same command is connected to both units).
    EXPECT_EQ(p->causality, (n == "N_e" || n == "w_inj") ? "input" : "output") << n;
    EXPECT_EQ(p->unit, emissions_lib().var(n).unit) << n;
  }
}

TEST(EmissionsPhysicsCoupled, TipInThroughBothFmusEqualsTheLibraries) {
  const double h = 0.01;
  // --- the FMUs, Gauss-Seidel: plant first, then emissions from the plant's outputs at the same time.
  FmuInstance plant(plant_lib(), "plant"), cell(emissions_lib(), "cell");
  plant.setup_and_enter();
  ASSERT_EQ(plant.set_bool("init_from_inputs", true), fmi2OK);
  // The libraries below have no ECU: compare without the smoke limiter (it would cut this tip-in's fuel).
  ASSERT_EQ(plant.set_bool("smoke_limiter", false), fmi2OK);
  for (const auto& [n, v] : {std::pair{"N_e", 1200.0}, {"w_inj", 100.0}, {"u_egr", 30.0}, {"u_vgt", 50.0}})
    ASSERT_EQ(plant.set(n, v), fmi2OK) << plant.log_.text;
  plant.exit_init();
  cell.setup_and_enter();
  const auto names = emissions_inputs();
  auto connect = [&] {
    for (const auto& n : names) ASSERT_LE(cell.set(n, plant.get(n)), fmi2Warning) << n << cell.log_.text;
  };
  connect();
  cell.exit_init();
  std::vector<double> nox_fmu{cell.get("NOx")}, opa_fmu{cell.get("soot")};
  ASSERT_EQ(plant.set("w_inj", 200.0), fmi2OK);
  for (int k = 0; k < 400; ++k) {
    ASSERT_EQ(plant.step(k * h, h), fmi2OK) << plant.log_.text;
    connect();
    ASSERT_EQ(cell.step(k * h, h), fmi2OK) << cell.log_.text;
    nox_fmu.push_back(cell.get("NOx"));
    opa_fmu.push_back(cell.get("soot"));
  }

  // --- the same with the libraries.
  const auto& P = ep::testing::plant_parameters();
  const auto maps = ap::FuelSystemMaps::load(DMPC_TEST_RESOURCES_DIR "/dieselairpath/fuel_system_maps.csv", P.rho_fuel);
  ap::Simulator sim(P, ap::options_for_tolerance(plant.get("rtol")));  // the plant FMU's default tolerance
  const ap::Inputs before{1200, 100, 30, 50}, after{1200, 200, 30, 50};
  sim.initialize_at_steady_state(0.0, before);
  auto emissions = [&](const ap::Signals& s) {
    const ap::FuelSystemCommand c = maps.evaluate(s.N_e_rpm, s.w_inj_mg);
    return ep::evaluate(ep::Parameters{}, ep::testing::from_plant(
        s, ep::units::theta_soi_deg_atdc_from_soi_main_deg_btdc(c.soi_main_degBTDC), ep::units::p_rail_bar_from_MPa(c.p_rail_MPa)));
  };
  std::vector<double> nox_lib{emissions(sim.signals()).NOx_ppm}, opa_lib{emissions(sim.signals()).opacity_pct};
  for (int k = 0; k < 400; ++k) {
    sim.step((k + 1) * h, after);
    const ep::Outputs o = emissions(sim.signals());
    nox_lib.push_back(o.NOx_ppm);
    opa_lib.push_back(o.opacity_pct);
  }

  for (std::size_t k = 0; k < nox_lib.size(); k += 10) {
    EXPECT_NEAR(nox_fmu[k], nox_lib[k], 1e-6 * nox_lib[k] + 1e-9) << "t " << k * h;
    EXPECT_NEAR(opa_fmu[k], opa_lib[k], 1e-6 * opa_lib[k] + 1e-9) << "t " << k * h;
  }
  // With the ECU's base-map timing and rail pressure the puff is still there: opacity jumps by an order of
  // magnitude and decays, NOx dips and recovers above its start.
  EXPECT_GT(opa_fmu[1], 10 * opa_fmu[0]);
  EXPECT_LT(opa_fmu[400], 0.25 * opa_fmu[1]);
  EXPECT_LT(nox_fmu[35], 0.5 * nox_fmu[0]);
  EXPECT_GT(nox_fmu[400], nox_fmu[0]);
}
