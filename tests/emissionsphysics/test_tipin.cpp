// The tip-in transient of emissions-physics.md §B: 1200 rpm, u_egr 30 %, u_vgt 50 %, fuel 100 -> 200 mg at
// t = 0 with the airpath open loop, on the plant's CVODE simulator; emissions at the cylinder (no sensor).
#include <gtest/gtest.h>

#include <cmath>

#include "dieselmpc/dieselairpath/simulator.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"
#include "plant_signals.hpp"

namespace ep = dieselmpc::emissionsphysics;
namespace ap = dieselmpc::airpath;

namespace {
struct Trajectory {
  double t_s[401], lambda[401], opacity[401], NOx[401];
  double lambda_before, opacity_before, NOx_before;
};

Trajectory run_tip_in() {
  const ep::Parameters P{};
  const ap::Inputs before{1200, 100, 30, 50}, after{1200, 200, 30, 50};
  ap::Simulator sim(ep::testing::plant_parameters());
  sim.initialize_at_steady_state(0.0, before);
  Trajectory tr{};
  {
    const ap::Signals s = sim.signals();
    const ep::Outputs o = ep::evaluate(P, ep::testing::from_plant(s));
    tr.lambda_before = s.lambda_O;
    tr.opacity_before = o.opacity_pct;
    tr.NOx_before = o.NOx_ppm;
  }
  for (int k = 0; k <= 400; ++k) {
    const double t = 0.01 * k;
    ap::Signals s;
    if (k == 0) {
      // t = 0+: the new fuel at the old gas state (the fuel path has no dynamics).
      ap::ModelOptions mo;
      EXPECT_TRUE(ap::evaluate(ep::testing::plant_parameters(), mo, sim.state(), after, nullptr, &s));
    } else {
      sim.step(t, after);
      s = sim.signals();
    }
    const ep::Outputs o = ep::evaluate(P, ep::testing::from_plant(s), "tip-in");
    tr.t_s[k] = t;
    tr.lambda[k] = s.lambda_O;
    tr.opacity[k] = o.opacity_pct;
    tr.NOx[k] = o.NOx_ppm;
  }
  return tr;
}

int index_of(double t_s) { return static_cast<int>(std::lround(t_s / 0.01)); }
}  // namespace

TEST(EmissionsPhysicsTipIn, LambdaOpacityAndNoxTrajectory) {
  const Trajectory tr = run_tip_in();
  // Before and at the step: algebraic in the (steady) gas state, so to the printed digit.
  EXPECT_NEAR(tr.lambda_before, 2.14, 0.01);
  EXPECT_NEAR(tr.opacity_before, 1.2, 0.1);
  EXPECT_NEAR(tr.NOx_before, 823, 1.0);
  EXPECT_NEAR(tr.lambda[0], 1.07, 0.01);
  EXPECT_NEAR(tr.opacity[0], 84, 1.0);
  EXPECT_NEAR(tr.NOx[0], 589, 1.0);

  // The turbo-driven recovery: "min 1.05 at ~0.3 s", "87 % peak", "191 ppm (0.35 s)".
  int i_lmin = 0, i_omax = 0, i_nmin = 0;
  for (int k = 0; k <= 400; ++k) {
    if (tr.lambda[k] < tr.lambda[i_lmin]) i_lmin = k;
    if (tr.opacity[k] > tr.opacity[i_omax]) i_omax = k;
    if (tr.NOx[k] < tr.NOx[i_nmin]) i_nmin = k;
  }
  EXPECT_NEAR(tr.lambda[i_lmin], 1.05, 0.01);
  EXPECT_NEAR(tr.t_s[i_lmin], 0.3, 0.1);
  EXPECT_NEAR(tr.opacity[i_omax], 87, 1.0);
  EXPECT_NEAR(tr.t_s[i_omax], 0.25, 0.1);
  EXPECT_NEAR(tr.NOx[index_of(0.35)], 191, 3.0);
  EXPECT_NEAR(tr.t_s[i_nmin], 0.35, 0.05);
  // Later points follow the plant's turbo spool-up; the plant here recovers slightly faster than the doc's
  // reference run (docs/emissionsphysics.md lists the measured deviations), hence the wider bands.
  EXPECT_NEAR(tr.opacity[index_of(1.0)], 54, 3.5);
  EXPECT_NEAR(tr.opacity[index_of(2.0)], 19, 1.5);
  EXPECT_NEAR(tr.opacity[index_of(4.0)], 7, 0.5);
  EXPECT_NEAR(tr.NOx[index_of(2.0)], 929, 0.03 * 929);
  EXPECT_NEAR(tr.NOx[index_of(4.0)], 1485, 0.01 * 1485);
  // Shape: after the peak, opacity decays monotonically and NOx recovers monotonically (per 0.1 s).
  for (int k = i_omax + 10; k <= 400; k += 10) EXPECT_LT(tr.opacity[k], tr.opacity[k - 10]) << "t " << tr.t_s[k];
  for (int k = i_nmin + 10; k <= 400; k += 10) EXPECT_GT(tr.NOx[k], tr.NOx[k - 10]) << "t " << tr.t_s[k];
}
