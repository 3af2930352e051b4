// One-step-ahead least squares for the two LPV model structures of the paper (Sec. 2.2, 2.3).
//
// With measured states the one-step prediction error  e_k = y_{k+1} − Θ φ_k  is linear in the parameters Θ,
// so minimising Σ‖e_k‖² (the criterion the paper's n4sid setting optimises) is a linear least-squares
// problem. It is solved by an SVD of the column-scaled regressor: the condition number comes out of the same
// factorisation, and a rank-deficient regressor (an input that did not move) gives the minimum-norm solution
// with that direction set to zero instead of garbage — and is flagged.
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::identify {

struct LsOptions {
  // Singular values below rank_tolerance · σ_max of the scaled regressor count as zero.
  double rank_tolerance = 1e-10;
  // A fit whose scaled-regressor condition number exceeds this is flagged ill-conditioned.
  double max_condition = 1e3;
  // The fits bound the spectral radius of their state matrix to this (stable_least_squares.hpp); the MPCs need
  // ρ < 1 with a margin. +∞ turns the bound off (plain LS).
  double max_spectral_radius = 0.995;
  // The emissions FMUs here are static maps of the plant's signals (the NN, the physics model), so the emissions
  // can be no slower than the airpath that feeds them: fit_point bounds ρ(Ã) also by ρ(A_airpath)^(Ts_em/Ts_air),
  // the airpath's slowest pole seen at the EMPC sample. Without it the one-step fit uses NOx_k as a proxy for the
  // actuator positions the NN sees directly but the model does not have (the random-binary levels hold over
  // several samples), which gives ρ(Ã) of 1.1-1.6 at 78 of the 99 points.
  // Directions of the holds' normalised input moves below this fraction of the largest are not used for the
  // emissions' steady-state gains (they get the minimum-norm gain 0 there).
  double hold_gain_rel_tolerance = 0.1;
  // With equalized hold moves (tip-in holds): a pair whose input move is shorter than this, in units of the record's
  // σ_u (a length, not a ratio), did not move the inputs (EGR already closed at the baseline) and is dropped.
  double hold_move_min_sigma_u = 0.1;
  bool emissions_no_slower_than_airpath = true;
  // The emissions model's state (file format 2): e.g. log(soot + offset) for soot. fit_emissions fits in these
  // coordinates (record, steady state and holds mapped) and the model carries the map.
  hierarchicalmpc::EmissionsStateMap emissions_state;
};

struct LsResult {
  Eigen::MatrixXd theta;       // ny × np:  y_{k+1} ≈ θ φ_k
  Eigen::VectorXd rms;         // one-step RMS residual per output, in the units of Y
  double condition = 0;        // σ_max/σ_min of the column-scaled regressor (∞ when rank deficient)
  int rank = 0;
  bool ill_conditioned = false;
};

// Rows of `phi` (N × np) are the regressors φ_k, rows of `y` (N × ny) the targets. Columns of φ are scaled
// to unit RMS before the SVD (the condition number then measures the excitation, not the units). Throws
// std::invalid_argument on size mismatch, fewer rows than parameters, or non-finite data.
LsResult one_step_least_squares(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& y, const LsOptions& o = {});

// ------------------------------------------------------------------------------------------------ emissions
// Sampled at the EMPC sample time: x.row(k) = (NOx, soot) at t_k, k = 0..N; u.row(k) = (p_im, chi_egr, w_inj)
// at t_k, k = 0..N−1 (held over [t_k, t_{k+1})). x_ss, u_ss are the steady state at the baseline.
struct EmissionsRecord {
  Eigen::MatrixXd x;  // (N+1) × 2
  Eigen::MatrixXd u;  // N × 3 (rows beyond N are ignored)
  Eigen::Vector2d x_ss;
  Eigen::Vector3d u_ss;
  // The settled holds' differences (columns: the EGR, VGT and fuel pair): dX = (dNOx, dsoot), dU = (dp_im, dchi_egr,
  // dw_inj). When set, the fit keeps the steady-state gains they determine (see fit_emissions).
  std::optional<Eigen::Matrix<double, 2, 3>> hold_dX;
  std::optional<Eigen::Matrix3d> hold_dU;
  // The settled (NOx, soot) at the low end of each pair (columns as hold_dX): with a log state the holds'
  // differences are taken in the state's coordinates, which needs the levels, not only their difference.
  std::optional<Eigen::Matrix<double, 2, 3>> hold_X_low;
  // The pairs' moves differ in size by design (tip-in holds against the fuel pair): the gain solve scales each to
  // unit length before truncating, so the tolerance tests parallel moves, not short ones (fit_emissions).
  bool hold_moves_equalized = false;
  // The plant's λ_O at the end of the settling (the point's steady state); 0 when the plant has no λ_O output.
  double lambda_ss = 0;
};

struct EmissionsFit {
  hierarchicalmpc::EmissionsLpvModel model;
  bool gains_from_steady_state = false;
  int gain_rank = 0;  // directions of (p_im, chi_egr, w_inj) the holds determined
  Eigen::Vector2d rms = Eigen::Vector2d::Zero();  // normalised units
  double condition = 0;
  int rank = 0;
  double spectral_radius = 0;
  bool ill_conditioned = false;
  bool unstable = false;                   // ρ ≥ 1 after the bound (cannot happen while the bound is < 1)
  bool stabilized = false;                 // the bound was active: the unconstrained fit had ρ > bound
  double spectral_radius_unconstrained = 0;
  std::vector<std::string> notes;  // e.g. "chi_egr not excited (sigma 0)"
};

// σ_x, σ_u: the standard deviations of the recorded signals (paper eq. normalization); a signal that did
// not move gets a tiny σ (so the table stays valid), a note, and — through the regressor — the flag.
EmissionsFit fit_emissions(const EmissionsRecord& r, const LsOptions& o = {});

// ------------------------------------------------------------------------------------------------- airpath
// Sampled at the airpath MPC sample time: z.row(k) = (p_im, chi_egr), k = 0..N; v.row(k) = (u_egr, u_vgt % open),
// w(k) = w_inj, k = 0..N−1. Physical units (kPa, %, mg).
struct AirpathRecord {
  Eigen::MatrixXd z;  // (N+1) × 2
  Eigen::MatrixXd v;  // N × 2
  Eigen::VectorXd w;  // N
  Eigen::Vector2d z_ss, v_ss;
  double w_ss = 0;
  // Steady-state gains d(p_im, chi_egr)/d(u_egr, u_vgt, w_inj) measured by settled holds (point_run). When set,
  // the fit keeps them exactly: B = (I − A) G_v, B_f = (I − A) G_w, and only A is fitted, from
  //     z_{k+1} − G u_k = A (z_k − G u_k)   (deviations from the steady state),
  // so the MPC's feedforward, which inverts (I − A)⁻¹ B, gets the plant's own steady state.
  std::optional<Eigen::Matrix<double, 2, 3>> G_ss;
};

struct AirpathFit {
  hierarchicalmpc::AirpathLpvModel model;
  bool gains_from_steady_state = false;  // the record's G_ss was used
  Eigen::Vector2d rms = Eigen::Vector2d::Zero();  // kPa, %
  double condition = 0;
  int rank = 0;
  double spectral_radius = 0;
  bool ill_conditioned = false;
  bool unstable = false;
  bool stabilized = false;
  double spectral_radius_unconstrained = 0;
  std::vector<std::string> notes;
};

AirpathFit fit_airpath(const AirpathRecord& r, const LsOptions& o = {});

// The soot row's static curve soot(λ) (table format 3, docs/identify.md "Soot scheduled on λ"), and the NOx row's
// over the EGR-rate deviation: least squares of a piecewise-linear function with the given knots (strictly increasing) to samples (λ_k, soot_k), constant beyond the
// end knots (samples there count for the end knot). A knot whose support (the segments on either side of it) holds
// fewer than min_samples samples is dropped before the fit, so no knot is left without data; throws
// std::invalid_argument when fewer than two knots remain or on bad input (sizes, non-finite values).
struct SootLambdaFit {
  hierarchicalmpc::SootLambdaCurve curve;
  std::size_t samples = 0;
  std::vector<double> dropped_knots;
  double rms_pct = 0;  // residual RMS of the fit
};
SootLambdaFit fit_soot_lambda_curve(const std::vector<double>& lambda, const std::vector<double>& soot_pct,
                                    const std::vector<double>& knots, std::size_t min_samples = 20);
// The default knots: every 0.1 from 1.0 to 2.0 (where soot rises steeply), then 2.25, 2.5, 3, 3.5, 4, 5, 6, 8, 10, 15.
std::vector<double> default_soot_lambda_knots();
// The NOx EGR term's knots (the same fit, of NOx / NOx_ss over the EGR rate's deviation from the point's, %-points):
// -30, -20, -15, -10, -7, -5, -3, -2, -1, 0, 1, 2, 3, 5, 10, 25.
std::vector<double> default_nox_egr_knots();

}  // namespace dieselmpc::identify
