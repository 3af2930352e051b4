// The validation's four emissions readings (master/identify/validation.hpp, score_lpv_readings) on a small synthetic
// format-3 table and record: each reading feeds one airpath u to both the state equation and the output terms
// (soot g(λ̂), the NOx EGR term), so only the "actual" reading responds to the measured airpath. And attaching the
// soot curve to an identified grid (grid_identify.hpp, attach_soot_lambda) on the same table.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "dieselmpc/identify/grid_identify.hpp"
#include "dieselmpc/identify/validation.hpp"

using namespace dieselmpc::identify;
namespace hm = dieselmpc::hierarchicalmpc;

namespace {
// 2 x 2 grid, one model everywhere: the emissions state x_{k+1} = x_ss + σ_x∘B̃ ũ_k (Ã = 0, so the state after one
// sample is the previous u's alone), the airpath z_{k+1} = z_ss + 0.5 (z_k − z_ss) + (v_k − v_ss).
hm::LpvTable table() {
  hm::LpvTable t({1000, 2000}, {10, 20});
  auto soot = std::make_shared<hm::SootLambdaCurve>();
  soot->lambda = {1.0, 1.5, 2.0, 3.0};
  soot->soot_pct = {20, 6, 2, 1};
  auto nox = std::make_shared<hm::SootLambdaCurve>();
  nox->lambda = {-20, 0, 20};
  nox->soot_pct = {1.6, 1.0, 0.5};
  t.soot_lambda = soot;
  t.nox_egr = nox;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      auto& e = t.point(i, j).emissions;
      e.x_ss << 400, 2;
      e.sigma_x << 50, 0.5;
      e.u_ss << 150, 20, 15;
      e.sigma_u << 10, 5, 3;
      e.B << 0.5, -0.8, 0.3, -0.4, 0.2, 0.6;
      e.lambda_ss = 2.0;
      auto& a = t.point(i, j).airpath;
      a.A = 0.5 * Eigen::Matrix2d::Identity();
      a.B = Eigen::Matrix2d::Identity();
      a.z_ss << 150, 20;
      a.v_ss << 50, 50;
    }
  t.sample_time_emissions_s = 0.1;
  t.sample_time_airpath_s = 0.05;
  t.validate();
  return t;
}

// 4 s at 0.05 s: constant schedule and targets, commands that move the airpath model, and a measured airpath that
// differs from the targets and the model (shifted by `measured_shift` after the first sample).
CoSimulationRecord record(double measured_shift) {
  CoSimulationRecord r;
  for (int k = 0; k <= 80; ++k) {
    r.N_e_rpm.push_back(1500);
    r.w_inj_mg.push_back(15);
    r.u_egr_pct.push_back(50 + 8 * std::sin(0.3 * k));
    r.u_vgt_pct.push_back(50 + 6 * std::cos(0.2 * k));
    const double s = k == 0 ? 0.0 : measured_shift;
    r.p_im_kPa.push_back(150 - s + 3 * std::sin(0.5 * k));
    r.chi_egr_pct.push_back(20 + 0.5 * s);
    r.nox_ppm.push_back(420);
    r.soot_pct.push_back(2.5);
    r.lambda_O.push_back(std::nan(""));
    r.p_im_trg_kPa.push_back(158);
    r.chi_egr_trg_pct.push_back(17);
  }
  return r;
}
}  // namespace

TEST(ValidationReadings, OnlyTheActualReadingSeesTheMeasuredAirpath) {
  const hm::LpvTable t = table();
  const ValidationResult a = score_lpv_readings(t, record(0), 0.5), b = score_lpv_readings(t, record(30), 0.5);
  ASSERT_EQ(a.trace.t_s.size(), 36u);  // samples 10, 12, ..., 80 at 0.1 s
  ASSERT_EQ(b.trace.t_s.size(), a.trace.t_s.size());
  for (std::size_t k = 0; k < a.trace.t_s.size(); ++k) {
    EXPECT_EQ(a.trace.nox_lpv_trg[k], b.trace.nox_lpv_trg[k]) << k;
    EXPECT_EQ(a.trace.soot_lpv_trg[k], b.trace.soot_lpv_trg[k]) << k;
    EXPECT_EQ(a.trace.nox_lpv_lag[k], b.trace.nox_lpv_lag[k]) << k;
    EXPECT_EQ(a.trace.soot_lpv_lag[k], b.trace.soot_lpv_lag[k]) << k;
    EXPECT_EQ(a.trace.nox_lpv_air[k], b.trace.nox_lpv_air[k]) << k;
    EXPECT_EQ(a.trace.soot_lpv_air[k], b.trace.soot_lpv_air[k]) << k;
  }
  // The measured airpath 30 kPa down and 15 %-points of EGR up: λ̂ well below λ_ss, soot up, NOx down.
  EXPECT_GT(b.trace.soot_lpv_act.back() - a.trace.soot_lpv_act.back(), 1.0);
  EXPECT_LT(b.trace.nox_lpv_act.back() - a.trace.nox_lpv_act.back(), -50.0);
  EXPECT_NE(a.mae_soot_act, b.mae_soot_act);
  EXPECT_EQ(a.mae_soot_trg, b.mae_soot_trg);
  EXPECT_EQ(a.mae_nox_air, b.mae_nox_air);
}

// With Ã = 0 the targets reading's output is x_ss + σ_x∘B̃ ũ_trg plus the terms at u_trg: the model's response to the
// targets alone, whatever the plant measured.
TEST(ValidationReadings, TargetsReadingIsTheModelFedTheTargets) {
  const hm::LpvTable t = table();
  const ValidationResult v = score_lpv_readings(t, record(30), 0.5);
  const hm::EmissionsLpvModel m = t.emissions_at(1500, 15);
  const Eigen::Vector3d u(158, 17, 15);
  const Eigen::Vector2d x = m.x_ss + m.sigma_x.cwiseProduct(m.B * (u - m.u_ss).cwiseQuotient(m.sigma_u));
  const double soot_term = hm::soot_lambda_term(m, u), nox_term = hm::nox_egr_term(m, u);
  EXPECT_GT(std::abs(soot_term), 0.1);  // the terms are not zero at the targets (the test can tell them apart)
  EXPECT_GT(std::abs(nox_term), 5.0);
  for (std::size_t k = 0; k < v.trace.t_s.size(); ++k) {
    EXPECT_NEAR(v.trace.nox_lpv_trg[k], x[0] + nox_term, 1e-9) << k;
    EXPECT_NEAR(v.trace.soot_lpv_trg[k], x[1] + soot_term, 1e-12) << k;
  }
}

TEST(ValidationReadings, RejectsSignalsOfUnequalLength) {
  CoSimulationRecord r = record(0);
  r.chi_egr_trg_pct.pop_back();
  EXPECT_THROW(score_lpv_readings(table(), r, 0.5), std::invalid_argument);
}

// attach_soot_lambda: each point's λ_ss from its own steady state, a failed point's from the point it was filled from;
// an identified point without λ_O (a plant with no lambda_O output) is refused, naming the point.
TEST(SootLambdaAttach, FilledPointsTakeTheirSourcesLambdaAndAPointWithoutLambdaIsRefused) {
  GridResult r;
  r.table = table();
  r.table.soot_lambda = nullptr;
  r.table.nox_egr = nullptr;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) r.table.point(i, j).emissions.lambda_ss = 0;
  r.table.validate();  // format 2
  const double lambdas[4] = {2.0, 2.1, 0.0, 2.3};
  for (int k = 0; k < 4; ++k) {
    PointResult p;
    p.op.i = k / 2;
    p.op.j = k % 2;
    p.op.N_e_rpm = r.table.speeds_rpm()[p.op.i];
    p.op.w_inj_mg = r.table.fuels_mg()[p.op.j];
    p.ok = k != 2;
    p.lambda_ss = lambdas[k];
    if (k == 2) p.filled_from = std::make_pair(0, 1);
    r.points.push_back(p);
  }
  const hm::SootLambdaCurve curve = *table().soot_lambda;
  GridResult refused = r;
  refused.points[3].lambda_ss = 0;
  try {
    attach_soot_lambda(refused, curve);
    ADD_FAILURE() << "a point without lambda_ss was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("point (1, 1)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no lambda_O"), std::string::npos) << e.what();
  }
  attach_soot_lambda(r, curve);
  ASSERT_NE(r.table.soot_lambda, nullptr);
  EXPECT_EQ(*r.table.soot_lambda, curve);
  EXPECT_EQ(r.table.point(0, 0).emissions.lambda_ss, 2.0);
  EXPECT_EQ(r.table.point(0, 1).emissions.lambda_ss, 2.1);
  EXPECT_EQ(r.table.point(1, 0).emissions.lambda_ss, 2.1);  // filled from (0, 1)
  EXPECT_EQ(r.table.point(1, 1).emissions.lambda_ss, 2.3);
}
