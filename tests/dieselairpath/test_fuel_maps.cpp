#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "common.hpp"
#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/fuel_maps.hpp"

namespace dieselmpc::airpath {
namespace {

const FuelSystemMaps& maps() {
  static const FuelSystemMaps m = FuelSystemMaps::load(test::resource("fuel_system_maps.csv"), test::params().rho_fuel);
  return m;
}

TEST(AirpathFuelMaps, CoverTheModelRange) {
  EXPECT_DOUBLE_EQ(maps().speeds_rpm().front(), test::params().N_e_min_rpm);
  EXPECT_DOUBLE_EQ(maps().speeds_rpm().back(), test::params().N_e_max_rpm);
  EXPECT_DOUBLE_EQ(maps().fuels_mg().front(), test::params().w_inj_min_mg);
  EXPECT_DOUBLE_EQ(maps().fuels_mg().back(), test::params().w_inj_max_mg);
}

TEST(AirpathFuelMaps, PlausibleForAHeavyDutyCommonRailEngine) {
  for (double n = 500; n <= 2000; n += 50)
    for (double w = 1; w <= 250; w += 7) {
      const FuelSystemCommand c = maps().evaluate(n, w);
      EXPECT_GE(c.p_rail_MPa, 60 - 1e-9);
      EXPECT_LE(c.p_rail_MPa, 250 + 1e-9);
      EXPECT_GE(c.soi_main_degBTDC, 0);
      EXPECT_LE(c.soi_main_degBTDC, 10);
      EXPECT_GE(c.q_pilot_mm3, 0);
      EXPECT_LE(c.q_pilot_mm3, 3);
      EXPECT_GE(c.q_main_mm3, 0);
      // The two injections add up to the commanded mass.
      EXPECT_NEAR((c.q_main_mm3 + c.q_pilot_mm3) * 1e-3 * maps().rho_fuel_kg_m3(), w, 1e-9);
      // Rail pressure rises with speed and with load.
      EXPECT_GT(maps().evaluate(n + 50, w).p_rail_MPa, c.p_rail_MPa - 1e-9);
      EXPECT_GT(maps().evaluate(n, w + 7).p_rail_MPa, c.p_rail_MPa);
    }
  EXPECT_NEAR(maps().evaluate(500, 1).p_rail_MPa, 60, 1e-9);
  EXPECT_NEAR(maps().evaluate(2000, 250).p_rail_MPa, 250, 1e-9);
  // One steady-state pilot everywhere (as on the paper's engine), even at the plant's 1 mg minimum.
  for (double n : {500.0, 1200.0, 2000.0})
    for (double w : {1.0, 60.0, 250.0}) EXPECT_DOUBLE_EQ(maps().evaluate(n, w).q_pilot_mm3, 1.0) << n << " rpm " << w << " mg";
  // Reference point of the emissions model (1500 rpm, 110 mg: 1500 bar, SOI 6 deg BTDC) is close by.
  const FuelSystemCommand ref = maps().evaluate(1500, 110);
  EXPECT_NEAR(ref.p_rail_MPa, 150, 10);
  EXPECT_NEAR(ref.soi_main_degBTDC, 6, 1);
}

TEST(AirpathFuelMaps, TipInPilotCorrectionOnTheTurboSpeedGradient) {
  const double base = maps().evaluate(1200, 60).q_pilot_mm3;
  const double k = FuelSystemMaps::kPilotGain_mm3_per_rpm_s;
  EXPECT_DOUBLE_EQ(maps().evaluate(1200, 60, 10000).q_pilot_mm3, base + 10000 * k);
  EXPECT_DOUBLE_EQ(maps().evaluate(1200, 60, -30000).q_pilot_mm3, base) << "no correction while the turbo slows";
  EXPECT_DOUBLE_EQ(maps().evaluate(1200, 60, 1e9).q_pilot_mm3, base + FuelSystemMaps::kPilotBoostMax_mm3);
  const FuelSystemCommand low = maps().evaluate(1200, 1, 1e9);  // never above the commanded total
  EXPECT_DOUBLE_EQ(low.q_pilot_mm3, 1e3 * 1 / maps().rho_fuel_kg_m3());
  EXPECT_DOUBLE_EQ(low.q_main_mm3, 0);
  EXPECT_THROW(maps().evaluate(1200, 60, std::nan("")), InvalidInputError);
}

TEST(AirpathFuelMaps, BilinearInsideClampedOutside) {
  const std::string table =
      "# test\nN_e_rpm,w_inj_mg,p_rail_MPa,soi_main_degBTDC,q_pilot_mm3\n"
      "1000,10,100,2,1\n1000,20,120,4,2\n2000,10,140,6,1\n2000,20,200,10,3\n";
  const FuelSystemMaps m = FuelSystemMaps::parse(table, "t.csv", 1000);  // 1 mg = 1 mm3
  FuelSystemCommand c = m.evaluate(1500, 15);
  EXPECT_DOUBLE_EQ(c.p_rail_MPa, (100 + 120 + 140 + 200) / 4.0);
  EXPECT_DOUBLE_EQ(c.soi_main_degBTDC, 5.5);
  EXPECT_DOUBLE_EQ(c.q_pilot_mm3, 1.75);
  EXPECT_DOUBLE_EQ(c.q_main_mm3, 15 - 1.75);
  c = m.evaluate(1250, 10);  // along an edge
  EXPECT_DOUBLE_EQ(c.p_rail_MPa, 110);
  c = m.evaluate(500, 5);  // clamped to the corner; the pilot cannot exceed the total
  EXPECT_DOUBLE_EQ(c.p_rail_MPa, 100);
  EXPECT_DOUBLE_EQ(c.q_pilot_mm3, 1);
  c = m.evaluate(9000, 99);
  EXPECT_DOUBLE_EQ(c.p_rail_MPa, 200);
  EXPECT_THROW(m.evaluate(std::numeric_limits<double>::quiet_NaN(), 10), InvalidInputError);
}

std::string error_of(const std::string& text) {
  try {
    FuelSystemMaps::parse(text, "m.csv", 832);
  } catch (const ResourceFileError& e) {
    return e.what();
  }
  return "";
}

TEST(AirpathFuelMaps, MalformedTablesAreClearErrors) {
  const std::string h = "N_e_rpm,w_inj_mg,p_rail_MPa,soi_main_degBTDC,q_pilot_mm3\n";
  EXPECT_NE(error_of("1000,10,100,2,1\n").find("m.csv:1: expected the column header"), std::string::npos);
  EXPECT_NE(error_of(h + "1000,10,100,2\n").find("m.csv:2: expected 5 columns"), std::string::npos);
  EXPECT_NE(error_of(h + "1000,10,x,2,1\n").find("m.csv:2: column 3: 'x' is not a number"), std::string::npos);
  EXPECT_NE(error_of(h + "1000,10,nan,2,1\n").find("not finite"), std::string::npos);
  EXPECT_NE(error_of(h + "1000,10,100,2,1\n1000,20,100,2,1\n2000,10,100,2,1\n").find("rectangular"), std::string::npos);
  EXPECT_NE(error_of(h + "2000,10,100,2,1\n1000,10,100,2,1\n").find("ascending"), std::string::npos);
  EXPECT_NE(error_of(h + "1000,1,100,2,3\n").find("pilot quantity exceeds"), std::string::npos);
  EXPECT_NE(error_of(h).find("no data rows"), std::string::npos);
  EXPECT_THROW(FuelSystemMaps::load("/nonexistent.csv", 832), ResourceFileError);
}

}  // namespace
}  // namespace dieselmpc::airpath
