// Checkpoints of ../shared/models/airpath-mvem.md section 6 (computed by an independent implementation and
// by a third party, mpc_thesis), none of them written here.
#include <gtest/gtest.h>

#include <cmath>
#include <ostream>
#include <string>

#include "common.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {
namespace {

TEST(AirpathCheckpoints, AlgebraicValues) {
  const Parameters& p = test::params();
  EXPECT_NEAR(f_egr(p, 80), 0.711780, 5e-6);  // the document rounds 0.7117777 up
  EXPECT_NEAR(f_egr(p, 100), 0.71178, 5e-6);  // saturates beyond the parabola's vertex (80.06 %)
  EXPECT_DOUBLE_EQ(f_egr(p, 0), 0.0);
  EXPECT_NEAR(f_vgt(p, 75), 1.06104, 5e-6);
  EXPECT_NEAR(f_vgt(p, 30), 0.63943, 5e-6);
  EXPECT_NEAR(eta_vol(p, 184986, 1500), 0.92669, 5e-6);
}

// mpc_thesis run_gsMPC.m x_opt/u_opt: n_e = 1500, u = (110.976447879888, 15.3657549771663, 70.8311084176616).
class ThirdPartyEquilibrium : public ::testing::Test {
 protected:
  const Inputs u{1500, 110.976447879888, 15.3657549771663, 70.8311084176616};
  const State x_star{156530.17, 162544.52, 0.2284979, 0.1207677, 6598.249, u.u_egr_pct, u.u_egr_pct, u.u_vgt_pct};
};

TEST_F(ThirdPartyEquilibrium, OurSteadyStateIsTheirEquilibrium) {
  const SteadyStateResult ss = solve_steady_state(test::params(), u);
  EXPECT_LT(ss.residual_max, 1e-9);
  // x* is published to 7-8 significant digits; the equilibrium sits within that rounding.
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(ss.x[i] / x_star[i], 1.0, 1e-6) << "state " << i;
}

TEST_F(ThirdPartyEquilibrium, PublishedStateIsAnEquilibriumOfTheFixedPointModel) {
  Signals s;
  ASSERT_TRUE(evaluate(test::params(), ModelOptions{false, TemperatureModel::kFixedPoint}, x_star, u, nullptr, &s));
  const auto r = balance_residuals(test::params(), s);
  // The residual left by rounding x* to its published digits is a few 1e-7; the single-pass temperature
  // variant misses it by 1e-3, which shows x* belongs to the fixed-point model.
  for (double v : r) EXPECT_LT(std::abs(v), 1e-6);
  Signals s1;
  ASSERT_TRUE(evaluate(test::params(), ModelOptions{false, TemperatureModel::kSinglePass}, x_star, u, nullptr, &s1));
  const auto r1 = balance_residuals(test::params(), s1);
  EXPECT_GT(std::abs(r1[1]), 1e-4);
}

TEST_F(ThirdPartyEquilibrium, DerivedValues) {
  const Signals s = solve_steady_state(test::params(), u).signals;
  // Published digits; tolerance one unit of the last digit.
  EXPECT_NEAR(s.M_e_Nm, 800.00, 0.01);
  EXPECT_NEAR(s.W_c, 0.26273, 1e-5);
  EXPECT_NEAR(s.W_egr, 0.00708, 1e-5);
  EXPECT_NEAR(s.W_ei, 0.26981, 1e-5);
  EXPECT_NEAR(s.W_t, 0.27106, 1e-5);
  EXPECT_NEAR(s.lambda_O, 2.1970, 1e-4);
  EXPECT_NEAR(s.x_egr, 0.02623, 1e-5);
  EXPECT_NEAR(s.T_em_K, 721.92, 0.01);
  EXPECT_NEAR(s.T_e_K, 797.02, 0.01);
  EXPECT_NEAR(s.x_r, 0.02649, 1e-5);
  EXPECT_NEAR(s.T_1_K, 313.768, 1e-3);
  EXPECT_NEAR(s.eta_c, 0.6658, 1e-4);
  EXPECT_NEAR(s.eta_tm, 0.6227, 1e-4);
  EXPECT_NEAR(s.BSR, 0.6114, 1e-4);
  EXPECT_NEAR(s.P_c_W, 15727.85, 0.05);
  EXPECT_NEAR(s.P_t_W, 15727.85, 0.05);
  EXPECT_TRUE(s.temperature_converged);
  EXPECT_LE(s.temperature_iterations, 20);
}

struct Row {
  double n_e, u_d, u_egr, u_vgt;
  double p_im, p_em, X_Oim, X_Oem, w_t;
  double W_c, x_egr, lambda_O, M_e, T_em;
};

// airpath-mvem.md section 6, "Steady states of section 2".
const Row kRows[] = {
    {1500, 110, 80, 75, 149592, 153648, 0.225074, 0.113782, 6260.05, 0.24447, 0.05379, 2.0906, 793.31, 729.93},
    {1500, 110, 80, 65, 155125, 160661, 0.223241, 0.115691, 6454.24, 0.24863, 0.07051, 2.1469, 791.81, 720.71},
    {1500, 110, 80, 30, 184986, 212412, 0.199724, 0.108976, 7151.55, 0.23454, 0.25874, 2.2720, 769.62, 690.80},
    {1500, 110, 80, 25, 188783, 225181, 0.190142, 0.101326, 7168.33, 0.22027, 0.31719, 2.2052, 760.52, 692.69},
    {1200, 150, 30, 50, 175159, 177200, 0.22915, 0.10104, 6937.39, 0.23975, 0.0172, 1.8423, 1209.93, 782.1},
    {1000, 80, 0, 60, 112807, 119232, 0.23140, 0.12754, 3659.08, 0.13476, 0, 2.3123, 613.41, 648.6},
    {1800, 200, 50, 70, 269331, 285751, 0.22088, 0.10378, 10325.97, 0.49016, 0.0824, 1.9443, 1503.12, 800.4},
    {800, 50, 60, 40, 107056, 110881, 0.22037, 0.15242, 2658.30, 0.08923, 0.1396, 3.3895, 371.36, 512.5},
    {1500, 110, 15.3658, 70.8311, 155696, 161799, 0.22845, 0.12111, 6564.06, 0.26125, 0.0268, 2.2047, 791.24, 720.3},
};

void PrintTo(const Row& r, std::ostream* os) {
  *os << "(" << r.n_e << " rpm, " << r.u_d << " mg, EGR " << r.u_egr << " %, VGT " << r.u_vgt << " %)";
}

class SteadyStateTable : public ::testing::TestWithParam<Row> {};

TEST_P(SteadyStateTable, StatesWithin0p1PercentDerivedWithin0p5Percent) {
  const Row& r = GetParam();
  const SteadyStateResult ss = solve_steady_state(test::params(), Inputs{r.n_e, r.u_d, r.u_egr, r.u_vgt});
  EXPECT_LT(ss.residual_max, 1e-9);
  const double states[5] = {r.p_im, r.p_em, r.X_Oim, r.X_Oem, r.w_t};
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(ss.x[i], states[i], 1e-3 * states[i]) << "state " << i;
  const Signals& s = ss.signals;
  auto near_rel = [](double v, double ref, double rel, double abs_floor) { return std::abs(v - ref) <= std::max(rel * std::abs(ref), abs_floor); };
  EXPECT_TRUE(near_rel(s.W_c, r.W_c, 5e-3, 0)) << s.W_c;
  EXPECT_TRUE(near_rel(s.x_egr, r.x_egr, 5e-3, 1e-6)) << s.x_egr;
  EXPECT_TRUE(near_rel(s.lambda_O, r.lambda_O, 5e-3, 0)) << s.lambda_O;
  EXPECT_TRUE(near_rel(s.M_e_Nm, r.M_e, 5e-3, 0)) << s.M_e_Nm;
  EXPECT_TRUE(near_rel(s.T_em_K, r.T_em, 5e-3, 0)) << s.T_em_K;
}

INSTANTIATE_TEST_SUITE_P(Section6, SteadyStateTable, ::testing::ValuesIn(kRows),
                         [](const ::testing::TestParamInfo<Row>& info) {
                           const Row& r = info.param;
                           return std::string("N") + std::to_string(static_cast<int>(r.n_e)) + "_fuel" +
                                  std::to_string(static_cast<int>(r.u_d)) + "_egr" +
                                  std::to_string(static_cast<int>(r.u_egr)) + "_vgt" +
                                  std::to_string(static_cast<int>(r.u_vgt)) + "_row" + std::to_string(info.index + 1);
                         });

// The checkpoint table of ../shared/models/emissions-physics.md section B lists the plant's lambda_O and
// x_egr at its operating points (computed by the independent W&E implementation); published digits,
// tolerance half a unit of the last one.
TEST(AirpathCheckpoints, LambdaAndEgrRateOfTheEmissionsTable) {
  struct P {
    double n, u_d, egr, vgt, lambda, lambda_tol, x_egr, x_egr_tol;
  };
  const P pts[] = {{1500, 110, 0, 75, 2.235, 5e-4, 0, 1e-12},     {1500, 110, 80, 75, 2.091, 5e-4, 0.054, 5e-4},
                   {1500, 110, 80, 30, 2.27, 5e-3, 0.259, 5e-4},  {1800, 200, 50, 70, 1.94, 5e-3, 0.082, 5e-4},
                   {1200, 240, 0, 100, 1.28, 5e-3, 0, 1e-12},     {1000, 230, 0, 100, 1.09, 5e-3, 0, 1e-12}};
  for (const P& q : pts) {
    const Signals s = solve_steady_state(test::params(), Inputs{q.n, q.u_d, q.egr, q.vgt}).signals;
    EXPECT_NEAR(s.lambda_O, q.lambda, q.lambda_tol) << q.n << " rpm, " << q.u_d << " mg";
    EXPECT_NEAR(s.x_egr, q.x_egr, q.x_egr_tol) << q.n << " rpm, " << q.u_d << " mg";
  }
}

}  // namespace
}  // namespace dieselmpc::airpath
