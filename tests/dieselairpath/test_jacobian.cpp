// The Jacobian the simulator gives CVODE (JacobianMethod::kExactOxygenColumns, issue 16): its exact oxygen
// columns against difference quotients of the model at many states, and the simulator with it against the
// simulator with CVODE's own difference-quotient Jacobian.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "common.hpp"
#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/dieselairpath/steady_state.hpp"

namespace dieselmpc::airpath {
namespace {

constexpr int kPhysical = kOmegaT + 1;

// States over the whole input range: steady states of random inputs, moved off them at random (pressures
// and turbo speed by up to ±25 %, the O2 fractions anywhere in 0.02-0.23, the actuator states anywhere).
struct Point {
  State x;
  Inputs u;
};
std::vector<Point> random_points(int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<Point> points;
  while (static_cast<int>(points.size()) < count) {
    const Inputs u{500 + 1500 * U(rng), 1 + 249 * U(rng), 100 * U(rng), 20 + 80 * U(rng)};
    State x = solve_steady_state(test::params(), u).x;
    x[kPim] *= 0.75 + 0.5 * U(rng);
    x[kPem] *= 0.75 + 0.5 * U(rng);
    x[kOmegaT] *= 0.75 + 0.5 * U(rng);
    x[kXOim] = 0.02 + 0.21 * U(rng);
    x[kXOem] = 0.02 + 0.21 * U(rng);
    x[kUegr1] = 100 * U(rng);
    x[kUegr2] = 100 * U(rng);
    x[kUvgt] = 20 + 80 * U(rng);
    State f;
    if (evaluate(test::params(), ModelOptions{}, x, u, &f, nullptr)) points.push_back({x, u});
  }
  return points;
}

// The right-hand side is linear in the O2 fractions, so a central difference is exact up to round-off; the
// rows of p_im, p_em and omega_t must not move at all. A wrong entry (W_eo for W_ei, a lost W_egr term, a
// sign) is off by more than 1 %.
TEST(AirpathJacobian, OxygenColumnsEqualDifferenceQuotientsOfTheModelAtManyStates) {
  const Parameters& p = test::params();
  const ModelOptions mo{};
  int clamped = 0, compared = 0;
  double worst = 0;
  for (const Point& q : random_points(400, 20261221)) {
    Signals s;
    State f0;
    ASSERT_TRUE(evaluate(p, mo, q.x, q.u, &f0, &s));
    const OxygenJacobianColumns exact = oxygen_jacobian_columns(p, s);
    for (int j : {static_cast<int>(kXOim), static_cast<int>(kXOem)}) {
      const double delta = 1e-6;
      State xp = q.x, xm = q.x, fp, fm;
      xp[j] += delta;
      xm[j] -= delta;
      Signals sp, sm;
      ASSERT_TRUE(evaluate(p, mo, xp, q.u, &fp, &sp));
      ASSERT_TRUE(evaluate(p, mo, xm, q.u, &fm, &sm));
      if ((sp.X_Oe > 0) != (sm.X_Oe > 0)) {  // the X_Oe clamp between the two: no derivative to compare
        ++clamped;
        continue;
      }
      const auto& column = j == kXOim ? exact.d_dX_Oim : exact.d_dX_Oem;
      for (int i : {static_cast<int>(kPim), static_cast<int>(kPem), static_cast<int>(kOmegaT)}) {
        EXPECT_EQ(fp[i], fm[i]) << "row " << i << " depends on O2 state " << j;
        EXPECT_EQ(column[i], 0.0);
      }
      for (int i : {static_cast<int>(kXOim), static_cast<int>(kXOem)}) {
        const double fd = (fp[i] - fm[i]) / (2 * delta);
        // Scale: the row's diagonal entry (the O2 balance's rate, 1/s), never zero here.
        const double scale = std::abs((i == kXOim ? exact.d_dX_Oim : exact.d_dX_Oem)[i]);
        ASSERT_GT(scale, 0);
        const double err = std::abs(column[i] - fd) / scale;
        worst = std::max(worst, err);
        EXPECT_LT(err, 1e-6) << "d f_" << i << " / d x_" << j << ": exact " << column[i] << ", difference " << fd
                             << " at p_im " << q.x[kPim] << " Pa, N_e " << q.u.N_e_rpm << " rpm, w_inj " << q.u.w_inj_mg;
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 1400);  // (of 1600: the clamp's neighbourhood is rare)
  char worst_text[32];
  std::snprintf(worst_text, sizeof worst_text, "%.3g", worst);
  RecordProperty("largest_relative_error", worst_text);
  RecordProperty("skipped_at_the_clamp", std::to_string(clamped));
}

// A rich state (X_Oe clamped at 0): the exhaust O2 no longer follows X_Oim.
TEST(AirpathJacobian, ClampedExhaustOxygenHasNoIntakeOxygenSlope) {
  const Parameters& p = test::params();
  State x = solve_steady_state(p, Inputs{1200, 250, 0, 50}).x;
  x[kXOim] = 0.02;  // far too little oxygen for 250 mg
  Signals s;
  State f;
  ASSERT_TRUE(evaluate(p, ModelOptions{}, x, Inputs{1200, 250, 0, 50}, &f, &s));
  ASSERT_EQ(s.X_Oe, 0.0);
  const OxygenJacobianColumns j = oxygen_jacobian_columns(p, s);
  EXPECT_EQ(j.d_dX_Oim[kXOem], 0.0);
  EXPECT_LT(j.d_dX_Oem[kXOem], 0.0);
}

// The same closed-loop-like commands (50 ms steps, every step new actuator commands, speed and fuel moves)
// with either Jacobian: the Newton matrix differs only in how its oxygen columns are obtained, so the
// trajectories agree to the integration tolerance; CVODE's counters show three model evaluations per
// Jacobian instead of five.
TEST(AirpathJacobian, SimulatorWithExactOxygenColumnsAgreesWithCvodesDifferenceQuotients) {
  for (double rtol : {1e-8, 1e-7}) {
    SimulatorOptions a_opt = options_for_tolerance(rtol), b_opt = options_for_tolerance(rtol);
    a_opt.jacobian = JacobianMethod::kExactOxygenColumns;
    b_opt.jacobian = JacobianMethod::kDifferenceQuotient;
    Simulator a(test::params(), a_opt), b(test::params(), b_opt);
    const Inputs u0{1300, 90, 30, 55};
    a.initialize_at_steady_state(0, u0);
    b.initialize_at_steady_state(0, u0);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(-1, 1);
    Inputs u = u0;
    double p_rel = 0, x_abs = 0, w_rel = 0;
    for (int k = 0; k < 400; ++k) {
      u.N_e_rpm = std::clamp(u.N_e_rpm + 20 * U(rng), 600.0, 1900.0);
      u.w_inj_mg = std::clamp(u.w_inj_mg + (k % 80 == 40 ? 100 : 5) * U(rng), 5.0, 240.0);
      u.u_egr_pct = std::clamp(u.u_egr_pct + 8 * U(rng), 0.0, 100.0);
      u.u_vgt_pct = std::clamp(u.u_vgt_pct + 6 * U(rng), 20.0, 100.0);
      a.step(0.05 * (k + 1), u);
      b.step(0.05 * (k + 1), u);
      const State& xa = a.state();
      const State& xb = b.state();
      p_rel = std::max({p_rel, std::abs(xa[kPim] / xb[kPim] - 1), std::abs(xa[kPem] / xb[kPem] - 1)});
      x_abs = std::max({x_abs, std::abs(xa[kXOim] - xb[kXOim]), std::abs(xa[kXOem] - xb[kXOem])});
      w_rel = std::max(w_rel, std::abs(xa[kOmegaT] / xb[kOmegaT] - 1));
    }
    // The bounds of the 10 ms / 1 ms accuracy test (1e-4 pressures and turbo speed, 5e-5 O2), ten times tighter.
    EXPECT_LT(p_rel, 1e-5) << "rtol " << rtol;
    EXPECT_LT(x_abs, 5e-6) << "rtol " << rtol;
    EXPECT_LT(w_rel, 1e-5) << "rtol " << rtol;
    const SolverStatistics& sa = a.statistics();
    const SolverStatistics& sb = b.statistics();
    ASSERT_GT(sa.jacobian_evals, 0);
    EXPECT_EQ(sb.rhs_evals_jacobian, 5 * sb.jacobian_evals);
    // Three per Jacobian, one more only where CVODE's last right-hand side was at another point.
    EXPECT_GE(sa.rhs_evals_jacobian, 3 * sa.jacobian_evals);
    EXPECT_LE(sa.rhs_evals_jacobian, 3 * sa.jacobian_evals + sa.jacobian_evals / 10);
    // Newton converges as well with it: no more than a few per cent more steps or convergence failures.
    EXPECT_LE(sa.steps, sb.steps + sb.steps / 20 + 10) << "rtol " << rtol;
    EXPECT_LE(sa.nonlinear_conv_failures, sb.nonlinear_conv_failures + sb.nonlinear_conv_failures / 5 + 5);
  }
}

}  // namespace
}  // namespace dieselmpc::airpath
