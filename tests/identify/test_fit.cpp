// One-step least squares on synthetic LPV systems whose matrices the test chose: exact recovery without
// noise, a stated tolerance with noise, and the flags (unstable, ill-conditioned).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "dieselmpc/identify/excitation.hpp"
#include "dieselmpc/identify/least_squares.hpp"
#include "dieselmpc/identify/stable_least_squares.hpp"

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

TEST(IdentifyFit, EmissionsKeepTheSteadyStateGainsOfTheHolds) {
  // Holds that move (p_im, chi_egr, w_inj) independently determine the gains fully: the known system is
  // recovered exactly. Holds whose p_im and chi_egr moves are nearly parallel leave that split undetermined, and
  // it gets no gain rather than the huge one an exact inverse would give.
  for (const auto& t : lpv_truth()) {
    EmissionsRecord r = simulate_emissions(t.A, t.B, 400, 0.0, 7);
    const Eigen::Matrix<double, 2, 3> G = (Eigen::Matrix2d::Identity() - t.A).inverse() * t.B;  // physical units
    Eigen::Matrix3d dU;
    dU << 6.0, -8.0, 4.0, 3.0, 2.5, -0.5, 0.0, 0.0, 5.0;  // columns: the EGR, VGT and fuel hold pairs
    r.hold_dU = dU;
    r.hold_dX = G * dU;
    const EmissionsFit f = fit_emissions(r);
    EXPECT_TRUE(f.gains_from_steady_state);
    EXPECT_EQ(f.gain_rank, 3);
    Eigen::Matrix2d A;
    Eigen::Matrix<double, 2, 3> B;
    physical(f, A, B);
    EXPECT_LT((A - t.A).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((B - t.B).cwiseAbs().maxCoeff(), 1e-9 * t.B.cwiseAbs().maxCoeff());

    dU.col(1) = 1.001 * dU.col(0);  // VGT moved p_im and chi_egr exactly as the EGR did (to 0.1 %)
    dU(2, 1) = 0.0;
    r.hold_dU = dU;
    r.hold_dX = G * dU;
    const EmissionsFit g = fit_emissions(r);
    EXPECT_EQ(g.gain_rank, 2);
    const auto& m = g.model;
    const Eigen::Matrix<double, 2, 3> Gm = m.sigma_x.asDiagonal() * (Eigen::Matrix2d::Identity() - m.A).inverse() * m.B *
                                           m.sigma_u.cwiseInverse().asDiagonal();
    EXPECT_LT((Gm * dU.col(0) - G * dU.col(0)).norm(), 1e-3 * (G * dU.col(0)).norm());  // the determined move kept
    EXPECT_LT(Gm.cwiseAbs().maxCoeff(), 2.0 * G.cwiseAbs().maxCoeff());                  // nothing invented
  }
}

TEST(IdentifyFit, TipInHoldMovesAreEqualizedBeforeTheTruncation) {
  // Tip-in holds (EGR closed, VGT open) move p_im and chi_egr far more than the fuel pair moves anything. Without
  // equalizing, the fuel direction falls under the 10 % truncation and loses its gain; with it the three
  // independent moves determine the known gains exactly. A pair that did not move (EGR closed at the baseline
  // already) is dropped, not inverted.
  for (const auto& t : lpv_truth()) {
    EmissionsRecord r = simulate_emissions(t.A, t.B, 400, 0.0, 7);
    const Eigen::Matrix<double, 2, 3> G = (Eigen::Matrix2d::Identity() - t.A).inverse() * t.B;
    Eigen::Matrix3d dU;
    dU << -20.0, -90.0, 0.02, -14.0, -3.0, 0.01, 0.0, -1.0, 1.0;  // columns: EGR closed, VGT open, fuel pair
    r.hold_dU = dU;
    r.hold_dX = G * dU;
    const EmissionsFit plain = fit_emissions(r);
    EXPECT_LT(plain.gain_rank, 3) << "sigma_u " << plain.model.sigma_u.transpose();
    r.hold_moves_equalized = true;
    const EmissionsFit f = fit_emissions(r);
    EXPECT_EQ(f.gain_rank, 3);
    Eigen::Matrix2d A;
    Eigen::Matrix<double, 2, 3> B;
    physical(f, A, B);
    EXPECT_LT((A - t.A).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((B - t.B).cwiseAbs().maxCoeff(), 1e-9 * t.B.cwiseAbs().maxCoeff());

    dU.col(0) *= 1e-6;  // the EGR-closed hold left the airpath where it was
    r.hold_dU = dU;
    r.hold_dX = G * dU;
    const EmissionsFit g = fit_emissions(r);
    EXPECT_EQ(g.gain_rank, 2);
    EXPECT_TRUE(g.model.B.allFinite());
    EXPECT_LT(g.model.B.cwiseAbs().maxCoeff(), 10.0 * f.model.B.cwiseAbs().maxCoeff());
  }
}

// The equalized solve's two thresholds are separate (session 9's review nit): a pair counts as moved by its length in
// σ_u (hold_move_min_sigma_u), the truncation by the ratio of singular values (hold_gain_rel_tolerance). A coarser
// truncation no longer drops a short but independent move, and a move below the length is dropped whatever the ratio.
TEST(IdentifyFit, EqualizedHoldsJudgeMoveLengthApartFromTheTruncation) {
  for (const auto& t : lpv_truth()) {
    EmissionsRecord r = simulate_emissions(t.A, t.B, 400, 0.0, 7);
    const Eigen::Matrix<double, 2, 3> G = (Eigen::Matrix2d::Identity() - t.A).inverse() * t.B;
    const EmissionsFit probe = fit_emissions(r);  // the record's σ_u, to size the moves in its units
    const Eigen::Vector3d su = probe.model.sigma_u;
    Eigen::Matrix3d dU = Eigen::Matrix3d::Zero();  // three orthogonal moves in σ_u units: 0.2, 5, 1 long
    dU.col(0) << 0.2 * su[0], 0, 0;
    dU.col(1) << 0, 5 * su[1], 0;
    dU.col(2) << 0, 0, su[2];
    r.hold_dU = dU;
    r.hold_dX = G * dU;
    r.hold_moves_equalized = true;
    LsOptions coarse;
    coarse.hold_gain_rel_tolerance = 0.3;  // above the short move's 0.2: that length used to drop it
    for (const LsOptions& o : {LsOptions{}, coarse}) {
      const EmissionsFit f = fit_emissions(r, o);
      EXPECT_EQ(f.gain_rank, 3) << "tolerance " << o.hold_gain_rel_tolerance;
      Eigen::Matrix2d A;
      Eigen::Matrix<double, 2, 3> B;
      physical(f, A, B);
      EXPECT_LT((B - t.B).cwiseAbs().maxCoeff(), 1e-9 * t.B.cwiseAbs().maxCoeff());
    }
    LsOptions strict_length;
    strict_length.hold_move_min_sigma_u = 0.5;  // now the 0.2-long move counts as not moved
    EXPECT_EQ(fit_emissions(r, strict_length).gain_rank, 2);
  }
}

TEST(IdentifyFit, LogSootStateIsFittedInItsOwnCoordinates) {
  // The truth is linear in (NOx, log(soot + s₀)); the record holds physical soot = exp(ℓ) − s₀, and the holds'
  // levels in physical units. With the log map the fit recovers the truth exactly (x_ss and the steady-state gains in
  // log units); the linear fit of the same record does not.
  const double s0 = 0.5;
  dieselmpc::hierarchicalmpc::EmissionsStateMap map;
  map.log_offset = Eigen::Vector2d(0, s0);
  for (const auto& t : lpv_truth()) {
    Truth lt = t;
    lt.B.row(1) *= 0.5;   // log-soot moves of ~0.1-0.3 (soot ±10-30 % of its level) over the record,
    lt.A(1, 0) *= 0.01;   // and NOx's coupling into log soot scaled to it (soot stays positive: no clamp at 0)
    EmissionsRecord r = simulate_emissions(lt.A, lt.B, 400, 0.0, 7);  // (NOx, ℓ) with ℓ_ss = 3.0
    const Eigen::Matrix<double, 2, 3> G = (Eigen::Matrix2d::Identity() - lt.A).inverse() * lt.B;
    Eigen::Matrix3d dU;
    dU << 6.0, -8.0, 4.0, 3.0, 2.5, -0.5, 0.0, 0.0, 5.0;
    const Eigen::Vector3d u_low = r.u_ss - 0.5 * dU.rowwise().sum();  // any levels: the holds' low ends
    Eigen::Matrix<double, 2, 3> X_low, dX;
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector2d lo = r.x_ss + G * (u_low - r.u_ss), hi = lo + G * dU.col(c);
      X_low.col(c) << lo[0], std::exp(lo[1]) - s0;
      dX.col(c) << hi[0] - lo[0], (std::exp(hi[1]) - s0) - (std::exp(lo[1]) - s0);
    }
    EmissionsRecord phys = r;
    for (Eigen::Index k = 0; k < r.x.rows(); ++k) phys.x(k, 1) = std::exp(r.x(k, 1)) - s0;
    phys.x_ss[1] = std::exp(r.x_ss[1]) - s0;
    phys.hold_dU = dU;
    phys.hold_dX = dX;
    phys.hold_X_low = X_low;
    LsOptions o;
    o.emissions_state = map;
    const EmissionsFit f = fit_emissions(phys, o);
    EXPECT_EQ(f.model.state, map);
    EXPECT_NEAR(f.model.x_ss[1], r.x_ss[1], 1e-12);
    Eigen::Matrix2d A;
    Eigen::Matrix<double, 2, 3> B;
    physical(f, A, B);
    EXPECT_LT((A - lt.A).cwiseAbs().maxCoeff(), 1e-9) << "fit\n" << A << "\ntruth\n" << lt.A << "\nrms " << f.rms.transpose()
                                                       << " gain rank " << f.gain_rank << " stabilized " << f.stabilized;
    EXPECT_LT((B - lt.B).cwiseAbs().maxCoeff(), 1e-8 * lt.B.cwiseAbs().maxCoeff()) << B << "\n" << lt.B;
    const EmissionsFit lin = fit_emissions(phys);
    EXPECT_GT(lin.rms.maxCoeff(), 1e3 * std::max(f.rms.maxCoeff(), 1e-12)) << "the log map is what fits";
    // Without the holds' levels the log map cannot form their differences: an error, not a guess.
    phys.hold_X_low.reset();
    EXPECT_THROW(fit_emissions(phys, o), std::invalid_argument);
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

namespace {
// A synthetic airpath record; `slow` adds a second, slow mode to p_im (a turbo the first-order model lacks).
AirpathRecord simulate_airpath(const Eigen::Matrix2d& A, const Eigen::Matrix2d& B, const Eigen::Vector2d& Bf, int N,
                               double slow, Eigen::Matrix<double, 2, 3>* dc_gain) {
  AirpathRecord r;
  r.z_ss << 150, 18;
  r.v_ss << 40, 55;
  r.w_ss = 80;
  r.z.resize(N + 1, 2);
  r.v.resize(N, 2);
  r.w.resize(N);
  auto e = random_binary_sequence({40, 3, 0, 100, 4}, N, 1);
  auto g = random_binary_sequence({55, 3, 20, 100, 4}, N, 2);
  auto w = random_binary_sequence({80, 2.4, 1, 250, 4}, N, 3);
  const double a_s = 0.97;  // slow mode: s_{k+1} = a_s s_k + slow (−u_vgt), adds to p_im
  Eigen::Vector2d dz(1.0, -0.5);
  double sm = 0;
  for (int k = 0; k <= N; ++k) {
    r.z.row(k) = (r.z_ss + dz + Eigen::Vector2d(sm, 0)).transpose();
    if (k == N) break;
    r.v.row(k) << e[k], g[k];
    r.w(k) = w[k];
    dz = A * dz + B * (r.v.row(k).transpose() - r.v_ss) + Bf * (w[k] - r.w_ss);
    sm = a_s * sm - slow * (g[k] - r.v_ss(1));
  }
  Eigen::Matrix<double, 2, 3> BB;
  BB << B, Bf;
  *dc_gain = (Eigen::Matrix2d::Identity() - A).inverse() * BB;
  (*dc_gain)(0, 1) += -slow / (1 - a_s);
  return r;
}
}  // namespace

TEST(IdentifyFit, RecoversKnownAirpathExactlyWithMeasuredSteadyStateGains) {
  Eigen::Matrix2d A, B;
  A << 0.7, 0.02, -0.1, 0.5;
  B << 0.2, -1.5, 0.4, 0.05;
  const Eigen::Vector2d Bf(0.3, -0.02);
  Eigen::Matrix<double, 2, 3> G;
  AirpathRecord r = simulate_airpath(A, B, Bf, 300, 0.0, &G);
  r.G_ss = G;
  const AirpathFit f = fit_airpath(r);
  EXPECT_TRUE(f.gains_from_steady_state);
  EXPECT_LT((f.model.A - A).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_LT((f.model.B - B).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_LT((f.model.B_f - Bf).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_LT(f.rms.maxCoeff(), 1e-10);
}

TEST(IdentifyFit, MeasuredSteadyStateGainsAreKeptWhenTheStructureIsTooSimple) {
  // A slow second mode in p_im that the first-order structure cannot hold: plain one-step LS fits the fast
  // response and misses the DC gain of p_im to the VGT; with the measured gains the model's DC gain is the
  // plant's exactly, also under the spectral-radius bound.
  Eigen::Matrix2d A, B;
  A << 0.7, 0.02, -0.1, 0.5;
  B << 0.2, -1.5, 0.4, 0.05;
  const Eigen::Vector2d Bf(0.3, -0.02);
  Eigen::Matrix<double, 2, 3> G;
  AirpathRecord r = simulate_airpath(A, B, Bf, 2000, 0.1, &G);
  auto dc = [](const AirpathFit& f) {
    Eigen::Matrix<double, 2, 3> BB;
    BB << f.model.B, f.model.B_f;
    return Eigen::Matrix<double, 2, 3>((Eigen::Matrix2d::Identity() - f.model.A).inverse() * BB);
  };
  const AirpathFit plain = fit_airpath(r);
  EXPECT_GT(std::abs(dc(plain)(0, 1) - G(0, 1)), 0.1 * std::abs(G(0, 1))) << "plain LS " << dc(plain) << "\ntrue " << G;
  r.G_ss = G;
  LsOptions o;
  o.max_spectral_radius = 0.6;  // active here: the bound must not move the DC gain
  const AirpathFit kept = fit_airpath(r, o);
  EXPECT_TRUE(kept.stabilized);
  EXPECT_LE(kept.spectral_radius, 0.6 * (1 + 1e-9));
  EXPECT_LT((dc(kept) - G).cwiseAbs().maxCoeff(), 1e-10 * G.cwiseAbs().maxCoeff());
}

TEST(IdentifyFit, UnstableFitIsFlaggedWithoutTheBound) {
  Truth t = lpv_truth()[0];
  t.A << 1.02, 0.0, 0.0, 0.5;  // an integrating-and-a-bit NOx: ρ = 1.02
  LsOptions o;
  o.max_spectral_radius = std::numeric_limits<double>::infinity();
  const EmissionsFit f = fit_emissions(simulate_emissions(t.A, t.B, 200, 0.0, 3), o);
  EXPECT_TRUE(f.unstable);
  EXPECT_FALSE(f.stabilized);
  EXPECT_NEAR(f.spectral_radius, 1.02, 1e-8);
}

TEST(IdentifyFit, BoundedFitOfAnUnstableSystemHasTheBoundedRadius) {
  Truth t = lpv_truth()[0];
  t.A << 1.02, 0.0, 0.0, 0.5;
  LsOptions o;
  o.max_spectral_radius = 0.98;
  const EmissionsFit f = fit_emissions(simulate_emissions(t.A, t.B, 200, 0.0, 3), o);
  EXPECT_TRUE(f.stabilized);
  EXPECT_FALSE(f.unstable);
  EXPECT_NEAR(f.spectral_radius_unconstrained, 1.02, 1e-8);
  EXPECT_LE(f.spectral_radius, 0.98 * (1 + 1e-9));
  EXPECT_GT(f.spectral_radius, 0.98 * (1 - 1e-6));  // the optimum is on the boundary, not inside
  // A stable truth below the bound is left exactly as plain LS has it.
  const EmissionsFit g = fit_emissions(simulate_emissions(lpv_truth()[0].A, t.B, 200, 0.0, 3), o);
  EXPECT_FALSE(g.stabilized);
  EXPECT_LT(g.rms.maxCoeff(), 1e-10);
}

namespace {
// Sum of squared one-step residuals for a given A, with B fitted by plain LS (Householder QR: a second
// implementation of the concentration the bounded fit uses).
double residual_with_refit_B(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& y, const Eigen::Matrix2d& A) {
  const Eigen::MatrixXd U = phi.rightCols(phi.cols() - 2);
  const Eigen::MatrixXd R = y - phi.leftCols(2) * A.transpose();
  const Eigen::MatrixXd B = U.colPivHouseholderQr().solve(R);
  return (R - U * B).squaredNorm();
}
}  // namespace

TEST(IdentifyFit, BoundedFitIsNoWorseThanAnyFeasibleSampledModel) {
  // Random regressions whose LS optimum has ρ > r: a real eigenvalue beyond +r, one beyond −r, a complex pair
  // outside the circle. The bounded solution must have ρ ≤ r and a residual no larger than that of any of
  // 20000 feasible matrices sampled around the LS optimum (each with its own LS-optimal B), nor than the
  // scaled LS optimum.
  std::mt19937_64 g(17);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double r = 0.95;
  std::vector<Eigen::Matrix2d> truths(3);
  truths[0] << 1.05, 0.1, 0.0, 0.4;
  truths[1] << -1.04, 0.0, 0.2, 0.3;
  truths[2] << 0.7, -0.8, 0.75, 0.7;  // eigenvalues 0.7 ± 0.775i, |λ| = 1.04
  for (const auto& At : truths) {
    const int N = 150;
    Eigen::MatrixXd phi(N, 4), y(N, 2);
    Eigen::Vector2d x(0.3, -0.2);
    for (int k = 0; k < N; ++k) {
      const Eigen::Vector2d u(nd(g), nd(g));
      phi.row(k) << x.transpose(), u.transpose();
      Eigen::Vector2d xn = At * x + Eigen::Vector2d(0.5 * u(0) - 0.2 * u(1), 0.3 * u(1)) + 0.3 * Eigen::Vector2d(nd(g), nd(g));
      y.row(k) = xn.transpose();
      x = xn.cwiseMax(-20).cwiseMin(20);  // keep the unstable recursion bounded
    }
    const LsResult ls = one_step_least_squares(phi, y);
    const Eigen::Matrix2d A_ls = ls.theta.leftCols<2>();
    ASSERT_GT(dieselmpc::hierarchicalmpc::spectral_radius(A_ls), r);
    const StableLsResult s = bound_spectral_radius(phi, y, ls.theta, r, 1e-10);
    EXPECT_TRUE(s.constrained);
    EXPECT_LE(s.radius, r * (1 + 1e-9));
    const double J = (y - phi * s.theta.transpose()).squaredNorm();
    EXPECT_NEAR(J, residual_with_refit_B(phi, y, s.theta.leftCols<2>()), 1e-9 * J);  // B is the refit optimum
    const double rho_ls = dieselmpc::hierarchicalmpc::spectral_radius(A_ls);
    EXPECT_LE(J, residual_with_refit_B(phi, y, A_ls * (r / rho_ls)) * (1 + 1e-12));
    std::uniform_real_distribution<double> ud(-1.0, 1.0);
    double best_sample = std::numeric_limits<double>::infinity();
    for (int n = 0; n < 20000; ++n) {
      Eigen::Matrix2d A;
      const double span = n % 2 ? 0.3 : 0.05;  // a wide and a close cloud
      A << A_ls(0, 0) + span * ud(g), A_ls(0, 1) + span * ud(g), A_ls(1, 0) + span * ud(g), A_ls(1, 1) + span * ud(g);
      if (dieselmpc::hierarchicalmpc::spectral_radius(A) > r) continue;
      best_sample = std::min(best_sample, residual_with_refit_B(phi, y, A));
    }
    ASSERT_TRUE(std::isfinite(best_sample));
    EXPECT_LE(J, best_sample * (1 + 1e-12)) << "A_ls\n" << A_ls << "\nbounded\n" << s.theta.leftCols<2>();
  }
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
    if (k % 2 == 1) {
      EXPECT_EQ(s1[k], s1[k - 1]);
    }
    highs += s1[k] > 10;
  }
  EXPECT_NEAR(highs / 2000.0, 0.5, 0.06);
  const auto e = random_binary_sequence({0, 1, -5, 5, 2}, 4000, point_seed(1, 2, 3, 0));
  const auto v = random_binary_sequence({0, 1, -5, 5, 2}, 4000, point_seed(1, 2, 3, 1));
  double c = 0;
  for (std::size_t k = 0; k < e.size(); ++k) c += e[k] * v[k];
  EXPECT_LT(std::abs(c / 4000.0), 0.06);
}

// The soot(λ) curve of table format 3: noise-free samples of a piecewise-linear curve with the same knots give it
// back; with noise the knot values equal the least-squares solution written out here (the normal equations of the
// hat basis built from its definition, solved by Cholesky, not the fitter's QR); knots without data are dropped.
TEST(IdentifySootLambda, FitIsTheLeastSquaresCurveOnItsKnots) {
  const std::vector<double> knots{1.0, 1.2, 1.5, 2.0, 3.0, 5.0};
  const std::vector<double> truth{45, 30, 12, 4, 1, 0.2};
  auto curve_at = [&](double l) {
    if (l <= knots.front()) return truth.front();
    if (l >= knots.back()) return truth.back();
    std::size_t i = 0;
    while (knots[i + 1] < l) ++i;
    return truth[i] + (truth[i + 1] - truth[i]) * (l - knots[i]) / (knots[i + 1] - knots[i]);
  };
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.9, 6.0);
  std::normal_distribution<double> noise(0, 1.5);
  std::vector<double> L, S, Sn;
  for (int k = 0; k < 3000; ++k) {
    L.push_back(U(rng));
    S.push_back(curve_at(L.back()));
    Sn.push_back(S.back() + noise(rng));
  }
  const SootLambdaFit exact = fit_soot_lambda_curve(L, S, knots);
  ASSERT_EQ(exact.curve.lambda, knots);
  for (std::size_t i = 0; i < knots.size(); ++i) EXPECT_NEAR(exact.curve.soot_pct[i], truth[i], 1e-9) << i;
  EXPECT_LT(exact.rms_pct, 1e-9);
  EXPECT_TRUE(exact.dropped_knots.empty());

  const SootLambdaFit noisy = fit_soot_lambda_curve(L, Sn, knots);
  const int m = static_cast<int>(knots.size());
  Eigen::MatrixXd XtX = Eigen::MatrixXd::Zero(m, m);
  Eigen::VectorXd Xty = Eigen::VectorXd::Zero(m);
  for (std::size_t k = 0; k < L.size(); ++k) {
    Eigen::VectorXd phi = Eigen::VectorXd::Zero(m);  // φ_i(λ) = max(0, 1 − |λ − λ_i| / (width of the side λ is on))
    for (int i = 0; i < m; ++i) {
      const double l = std::clamp(L[k], knots.front(), knots.back());
      if (l >= knots[i] && i + 1 < m && l < knots[i + 1]) phi[i] = (knots[i + 1] - l) / (knots[i + 1] - knots[i]);
      if (l < knots[i] && i > 0 && l > knots[i - 1]) phi[i] = (l - knots[i - 1]) / (knots[i] - knots[i - 1]);
      if (l == knots[i] && (i + 1 == m || l != knots[i + 1])) phi[i] = std::max(phi[i], 1.0);
    }
    XtX += phi * phi.transpose();
    Xty += phi * Sn[k];
  }
  const Eigen::VectorXd c = XtX.llt().solve(Xty);
  for (int i = 0; i < m; ++i) EXPECT_NEAR(noisy.curve.soot_pct[static_cast<std::size_t>(i)], c[i], 1e-8) << i;
  EXPECT_NEAR(noisy.rms_pct, 1.5, 0.1);

  // A knot inside a gap of the data is dropped (and named), its neighbours span the gap.
  std::vector<double> L2, S2;
  for (std::size_t k = 0; k < L.size(); ++k)
    if (L[k] < 2.0 || L[k] > 5.0) {  // no data in the knot 3.2's support (2, 5)
      L2.push_back(L[k]);
      S2.push_back(S[k]);
    }
  const SootLambdaFit gap = fit_soot_lambda_curve(L2, S2, {1.0, 1.2, 1.5, 2.0, 3.2, 5.0}, 20);
  EXPECT_EQ(gap.dropped_knots, std::vector<double>{3.2});
  EXPECT_EQ(gap.curve.lambda, (std::vector<double>{1.0, 1.2, 1.5, 2.0, 5.0}));
  // Bad input is refused.
  EXPECT_THROW(fit_soot_lambda_curve({1.0, 2.0}, {1.0}, knots), std::invalid_argument);
  EXPECT_THROW(fit_soot_lambda_curve({1.0, NAN}, {1.0, 2.0}, knots), std::invalid_argument);
  EXPECT_THROW(fit_soot_lambda_curve(L, S, {1.0, 1.0, 2.0}), std::invalid_argument);
  EXPECT_THROW(fit_soot_lambda_curve({1.5, 1.6}, {1.0, 2.0}, knots), std::invalid_argument);  // too few samples anywhere
}
