// One-step least squares on synthetic LPV systems whose matrices the test chose: exact recovery without
// noise, a stated tolerance with noise, and the flags (unstable, ill-conditioned).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "identify/excitation.hpp"
#include "identify/least_squares.hpp"

using namespace dieselmpc::identify;

namespace {
// A physical-unit emissions system δx_{k+1} = A δx_k + B δu_k around (x_ss, u_ss), driven by random binary u.
EmissionsRecord simulate_emissions(const Eigen::Matrix2d& A, const Eigen::Matrix<double, 2, 3>& B, int N,
                                   double noise_sd, std::uint64_t seed) {
  EmissionsRecord r;
  r.x_ss << 800.0, 3.0;
  r.u_ss << 180.0, 20.0, 100.0;
  const Eigen::Vector3d amp(5.0, 2.0, 3.0);
  r.x.resize(N + 1, 2);
  r.u.resize(N, 3);
  for (int i = 0; i < 3; ++i) {
    auto s = random_binary_sequence({0.0, amp(i), -1e9, 1e9, 2}, N, seed + i);
    for (int k = 0; k < N; ++k) r.u(k, i) = r.u_ss(i) + s[k];
  }
  std::mt19937_64 g(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  Eigen::Vector2d dx = Eigen::Vector2d::Zero();
  for (int k = 0; k <= N; ++k) {
    r.x.row(k) = (r.x_ss + dx).transpose();
    if (noise_sd > 0) r.x.row(k) += noise_sd * Eigen::RowVector2d(nd(g) * 20.0, nd(g) * 0.1);
    if (k < N) dx = A * dx + B * (r.u.row(k).transpose() - r.u_ss);
  }
  return r;
}

// The physical model implied by the normalised fit: A_p = D_x Ã D_x⁻¹, B_p = D_x B̃ D_u⁻¹.
void physical(const EmissionsFit& f, Eigen::Matrix2d& A, Eigen::Matrix<double, 2, 3>& B) {
  const auto& m = f.model;
  A = m.sigma_x.asDiagonal() * m.A * m.sigma_x.cwiseInverse().asDiagonal();
  B = m.sigma_x.asDiagonal() * m.B * m.sigma_u.cwiseInverse().asDiagonal();
}

// Two grid points of a known LPV system (different dynamics per point).
struct Truth {
  Eigen::Matrix2d A;
  Eigen::Matrix<double, 2, 3> B;
};
std::vector<Truth> lpv_truth() {
  Truth a, b;
  a.A << 0.6, 0.05, -0.02, 0.8;
  a.B << -4.0, -25.0, 6.0, -0.03, 0.08, 0.02;
  b.A << 0.3, 0.1, 0.0, 0.9;
  b.B << -2.0, -40.0, 9.0, -0.05, 0.12, 0.04;
  return {a, b};
}
}  // namespace

TEST(IdentifyFit, RecoversKnownLpvEmissionsExactlyWithoutNoise) {
  for (const auto& t : lpv_truth()) {
    const EmissionsFit f = fit_emissions(simulate_emissions(t.A, t.B, 400, 0.0, 7));
    Eigen::Matrix2d A;
    Eigen::Matrix<double, 2, 3> B;
    physical(f, A, B);
    EXPECT_LT((A - t.A).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((B - t.B).cwiseAbs().maxCoeff(), 1e-9 * t.B.cwiseAbs().maxCoeff());
    EXPECT_LT(f.rms.maxCoeff(), 1e-10);
    EXPECT_FALSE(f.unstable);
    EXPECT_FALSE(f.ill_conditioned);
    EXPECT_NEAR(f.spectral_radius, dieselmpc::hierarchicalmpc::spectral_radius(t.A), 1e-10);
    // Normalisation as the paper's: σ are the record's standard deviations.
    EXPECT_GT(f.model.sigma_u(0), 4.0);
    EXPECT_LT(f.model.sigma_u(0), 5.5);
  }
}

TEST(IdentifyFit, NoisyDataWithinStatedTolerance) {
  // Measurement noise 1 % of the signal's σ on the states makes the one-step LS biased (errors in variables);
  // with 4000 samples the physical A is recovered to 0.03 absolute and B to 5 % of its largest entry.
  for (const auto& t : lpv_truth()) {
    const EmissionsFit f = fit_emissions(simulate_emissions(t.A, t.B, 4000, 0.05, 11));
    Eigen::Matrix2d A;
    Eigen::Matrix<double, 2, 3> B;
    physical(f, A, B);
    EXPECT_LT((A - t.A).cwiseAbs().maxCoeff(), 0.03) << A;
    for (int r = 0; r < 2; ++r)
      EXPECT_LT((B.row(r) - t.B.row(r)).cwiseAbs().maxCoeff(), 0.05 * t.B.row(r).cwiseAbs().maxCoeff()) << B;
  }
}

TEST(IdentifyFit, RecoversKnownAirpathExactlyIncludingFuelColumn) {
  Eigen::Matrix2d A;
  A << 0.7, 0.02, -0.1, 0.5;
  Eigen::Matrix2d B;
  B << 0.2, -1.5, 0.4, 0.05;
  Eigen::Vector2d Bf(0.3, -0.02);
  AirpathRecord r;
  const int N = 300;
  r.z_ss << 150, 18;
  r.v_ss << 40, 55;
  r.w_ss = 80;
  r.z.resize(N + 1, 2);
  r.v.resize(N, 2);
  r.w.resize(N);
  auto e = random_binary_sequence({40, 3, 0, 100, 2}, N, 1);
  auto g = random_binary_sequence({55, 3, 20, 100, 2}, N, 2);
  auto w = random_binary_sequence({80, 2.4, 1, 250, 2}, N, 3);
  Eigen::Vector2d dz(1.0, -0.5);  // not starting at the steady state
  for (int k = 0; k <= N; ++k) {
    r.z.row(k) = (r.z_ss + dz).transpose();
    if (k == N) break;
    r.v.row(k) << e[k], g[k];
    r.w(k) = w[k];
    dz = A * dz + B * (r.v.row(k).transpose() - r.v_ss) + Bf * (w[k] - r.w_ss);
  }
  const AirpathFit f = fit_airpath(r);
  EXPECT_LT((f.model.A - A).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_LT((f.model.B - B).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_LT((f.model.B_f - Bf).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_EQ(f.model.w_inj_ss_mg, 80);
  EXPECT_EQ(f.rank, 5);
  EXPECT_FALSE(f.ill_conditioned);
}

TEST(IdentifyFit, UnstableFitIsFlagged) {
  Truth t = lpv_truth()[0];
  t.A << 1.02, 0.0, 0.0, 0.5;  // an integrating-and-a-bit NOx: ρ = 1.02
  const EmissionsFit f = fit_emissions(simulate_emissions(t.A, t.B, 200, 0.0, 3));
  EXPECT_TRUE(f.unstable);
  EXPECT_NEAR(f.spectral_radius, 1.02, 1e-8);
}

TEST(IdentifyFit, InputThatDidNotMoveIsFlaggedIllConditioned) {
  const Truth t = lpv_truth()[0];
  EmissionsRecord r = simulate_emissions(t.A, t.B, 200, 0.0, 5);
  r.u.col(1).setConstant(r.u_ss(1));  // EGR rate never moved (EGR closed, no flow)
  const EmissionsFit f = fit_emissions(r);
  EXPECT_TRUE(f.ill_conditioned);
  EXPECT_EQ(f.rank, 4);
  EXPECT_TRUE(std::isinf(f.condition));
  ASSERT_FALSE(f.notes.empty());
  EXPECT_NE(f.notes[0].find("chi_egr"), std::string::npos);
  EXPECT_GT(f.model.sigma_u(1), 0.0);      // the table stays valid
  EXPECT_EQ(f.model.B.col(1).norm(), 0.0);  // minimum-norm: no gain invented for it
}

TEST(IdentifyFit, NearlyCollinearInputsAreFlagged) {
  const Truth t = lpv_truth()[0];
  EmissionsRecord r = simulate_emissions(t.A, t.B, 300, 0.0, 9);
  std::mt19937_64 g(1);
  std::normal_distribution<double> nd(0.0, 1e-5);
  for (int k = 0; k < r.u.rows(); ++k)  // w_inj moves exactly with p_im (plus a hair)
    r.u(k, 2) = r.u_ss(2) + 0.6 * (r.u(k, 0) - r.u_ss(0)) + nd(g);
  LsOptions o;
  const EmissionsFit f = fit_emissions(r, o);
  EXPECT_TRUE(f.ill_conditioned);
  EXPECT_GT(f.condition, 1e4);
}

TEST(IdentifyFit, LeastSquaresRejectsBadData) {
  Eigen::MatrixXd phi = Eigen::MatrixXd::Ones(3, 5), y = Eigen::MatrixXd::Ones(3, 2);
  EXPECT_THROW(one_step_least_squares(phi, y), std::invalid_argument);  // fewer samples than parameters
  phi = Eigen::MatrixXd::Random(10, 2);
  y = Eigen::MatrixXd::Random(10, 1);
  y(3, 0) = NAN;
  EXPECT_THROW(one_step_least_squares(phi, y), std::invalid_argument);
}

TEST(IdentifyExcitation, LevelsShiftIntoRangeAndSequencesAreDeterministic) {
  auto [a, b] = rbs_levels({1.0, 0.5, 1.0, 250.0, 2});  // minimum fuel: shifted up, full height kept
  EXPECT_DOUBLE_EQ(a, 1.0);
  EXPECT_DOUBLE_EQ(b, 2.0);
  std::tie(a, b) = rbs_levels({99.0, 3.0, 20.0, 100.0, 1});
  EXPECT_DOUBLE_EQ(a, 94.0);
  EXPECT_DOUBLE_EQ(b, 100.0);
  EXPECT_THROW(rbs_levels({50, 60, 0, 100, 1}), std::invalid_argument);
  const auto s1 = random_binary_sequence({10, 1, 0, 20, 2}, 2000, 42);
  const auto s2 = random_binary_sequence({10, 1, 0, 20, 2}, 2000, 42);
  EXPECT_EQ(s1, s2);
  // Switches only at clock ticks, both levels about equally often, and independent streams per input.
  int highs = 0;
  for (std::size_t k = 0; k < s1.size(); ++k) {
    if (k % 2 == 1) EXPECT_EQ(s1[k], s1[k - 1]);
    highs += s1[k] > 10;
  }
  EXPECT_NEAR(highs / 2000.0, 0.5, 0.06);
  const auto e = random_binary_sequence({0, 1, -5, 5, 2}, 4000, point_seed(1, 2, 3, 0));
  const auto v = random_binary_sequence({0, 1, -5, 5, 2}, 4000, point_seed(1, 2, 3, 1));
  double c = 0;
  for (std::size_t k = 0; k < e.size(); ++k) c += e[k] * v[k];
  EXPECT_LT(std::abs(c / 4000.0), 0.06);
}
