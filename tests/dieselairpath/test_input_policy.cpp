#include <gtest/gtest.h>

#include <limits>

#include "common.hpp"
#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/input_policy.hpp"

namespace dieselmpc::airpath {
namespace {

TEST(AirpathInputPolicy, ClampsAndWarnsOncePerExcursion) {
  InputPolicy pol(test::params());
  auto r = pol.apply(Inputs{1500, 110, 50, 60}, 0);
  EXPECT_TRUE(r.warnings.empty());
  r = pol.apply(Inputs{2300, 110, 50, 10}, 1);
  EXPECT_EQ(r.warnings.size(), 2u);
  EXPECT_DOUBLE_EQ(r.clamped.N_e_rpm, 2000);
  EXPECT_DOUBLE_EQ(r.clamped.u_vgt_pct, 20);
  EXPECT_NE(r.warnings[0].find("N_e = 2300 rpm at t = 1 s"), std::string::npos) << r.warnings[0];
  r = pol.apply(Inputs{2400, 110, 50, 5}, 2);  // same excursion: no new warning
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_DOUBLE_EQ(r.clamped.N_e_rpm, 2000);
  r = pol.apply(Inputs{1900, 110, 50, 60}, 3);  // back in range
  EXPECT_TRUE(r.warnings.empty());
  r = pol.apply(Inputs{2100, 0, 50, 60}, 4);  // a new excursion warns again, fuel below range too
  EXPECT_EQ(r.warnings.size(), 2u);
  EXPECT_DOUBLE_EQ(r.clamped.w_inj_mg, 1);
  r = pol.apply(Inputs{400, 0, 50, 60}, 5);  // crossing to the other side is a new excursion
  EXPECT_EQ(r.warnings.size(), 1u);
  EXPECT_DOUBLE_EQ(r.clamped.N_e_rpm, 500);
  r = pol.apply(Inputs{1000, 300, -3, 101}, 6);
  EXPECT_DOUBLE_EQ(r.clamped.w_inj_mg, 250);
  EXPECT_DOUBLE_EQ(r.clamped.u_egr_pct, 0);
  EXPECT_DOUBLE_EQ(r.clamped.u_vgt_pct, 100);
}

TEST(AirpathInputPolicy, NanAndInfAreErrorsNamingTheInput) {
  InputPolicy pol(test::params());
  try {
    pol.apply(Inputs{1500, std::numeric_limits<double>::quiet_NaN(), 0, 50}, 2.5);
    FAIL();
  } catch (const InvalidInputError& e) {
    EXPECT_NE(std::string(e.what()).find("w_inj is NaN at t = 2.5 s"), std::string::npos) << e.what();
  }
  EXPECT_THROW(pol.apply(Inputs{1500, 100, 0, -std::numeric_limits<double>::infinity()}, 0), InvalidInputError);
}

}  // namespace
}  // namespace dieselmpc::airpath
