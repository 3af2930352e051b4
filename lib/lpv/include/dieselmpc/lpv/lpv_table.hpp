#pragma once
// LPV models over a rectangular grid of the scheduling variable ρ = (N_e [rpm], w_inj [mg/stroke]):
// per grid point the normalised emissions model (paper eq. LPV model) and the airpath model (eq. airpath
// LPV model), evaluated by bilinear interpolation clamped at the grid edges.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace dieselmpc::hierarchicalmpc {

// How the emissions model's state x is formed from the measured (NOx [ppm], soot [%]) (file format 2): each
// component is the value itself (offset 0) or log(value + offset) (offset > 0, in the value's unit). A log state
// carries the multiplicative large-signal response of soot as λ collapses on a tip-in (docs/identify.md); a limit
// value ≤ x_max stays linear in it: log(x + offset) ≤ log(x_max + offset). Values below 0 count as 0 (NOx and
// opacity are not negative).
struct EmissionsStateMap {
  Eigen::Vector2d log_offset = Eigen::Vector2d::Zero();  // (NOx ppm, soot %); 0: linear
  bool is_log(int i) const { return log_offset[i] > 0; }
  bool linear() const { return !is_log(0) && !is_log(1); }
  double to_state(int i, double value) const {
    return is_log(i) ? std::log(std::max(value, 0.0) + log_offset[i]) : value;
  }
  double to_physical(int i, double state) const { return is_log(i) ? std::exp(state) - log_offset[i] : state; }
  // d(physical)/d(state) at a state value: 1 for a linear component, value + offset for a log one.
  double slope(int i, double state) const { return is_log(i) ? std::exp(state) : 1.0; }
  Eigen::Vector2d to_state(const Eigen::Vector2d& x) const { return {to_state(0, x[0]), to_state(1, x[1])}; }
  Eigen::Vector2d to_physical(const Eigen::Vector2d& s) const { return {to_physical(0, s[0]), to_physical(1, s[1])}; }
  bool operator==(const EmissionsStateMap& o) const { return log_offset == o.log_offset; }
};

// The soot row's λ term (file format 3, docs/identify.md "Soot scheduled on λ"): one static curve soot(λ) in % over
// the oxygen-fuel ratio λ_O, piecewise linear between knots (λ strictly increasing), constant beyond the ends. The
// NOx row's EGR term uses the same piecewise-linear form (`lambda` then holds its abscissa, the EGR-rate deviation).
struct SootLambdaCurve {
  std::vector<double> lambda, soot_pct;
  double at(double l) const;     // NaN for a NaN l
  double slope(double l) const;  // d soot/d λ [%]; 0 beyond the ends, the right segment's at a knot; NaN for a NaN l
  bool operator==(const SootLambdaCurve& o) const { return lambda == o.lambda && soot_pct == o.soot_pct; }
};

// x̃_{k+1} = Ã x̃_k + B̃ ũ_k with x̃ = (x − x_ss)/σ_x, ũ = (u − u_ss)/σ_u (elementwise);
// x = state.to_state(NOx [ppm], soot [%]) (x_ss, σ_x in the state's units), u = (p_im [kPa], chi_egr [%],
// w_inj [mg/stroke]).
struct EmissionsLpvModel {
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Matrix<double, 2, 3> B = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Vector2d x_ss = Eigen::Vector2d::Zero();
  Eigen::Vector2d sigma_x = Eigen::Vector2d::Ones();
  Eigen::Vector3d u_ss = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_u = Eigen::Vector3d::Ones();
  EmissionsStateMap state;  // the same at every point of a table (LpvTable::validate checks it)
  // Format 3: the plant's λ_O at the point's steady state and the table's soot(λ) curve. With both, the soot output
  // is the linear model's soot state plus a static term, soot_k = x_soot,k + h_k, h_k = g(λ̂_k) − g(λ_ss), λ̂ estimated
  // from (p_im, chi_egr, w_inj) of the actual airpath at k (lambda_estimate); the state equation and NOx are the
  // paper's (the term has no path into them: in the state equation's input it moved NOx by the coupling Ã_NOx,soot).
  double lambda_ss = 0;  // 0: no λ term (formats 1, 2)
  std::shared_ptr<const SootLambdaCurve> soot_lambda;
  bool has_lambda_term() const { return lambda_ss > 0 && soot_lambda != nullptr; }
  // Format 3, optional: the NOx output's EGR term, NOx_k = x_NOx,k + x_ss,NOx (r(chi_egr,k − chi_egr,ss) − r(0)), r the
  // table's curve of NOx / NOx_ss over the measured EGR rate's deviation from the point's [%-points].
  std::shared_ptr<const SootLambdaCurve> nox_egr;
};

// λ̂ from u = (p_im kPa, chi_egr %, w_inj mg) at the model's point, by speed-density from its steady state: the charge
// per stroke scales with p_im (T_im and η_v as at the point), λ_air = λ_air,ss (p_im/p_ss)(w_ss/w_inj) with
// λ_air,ss = λ_ss²/(λ_ss − χ_ss), and the oxygen-based λ_O = λ_air (1 − χ/λ_O) (the EGR carries the exhaust's
// oxygen, X_Oe/X_Oc ≈ 1 − 1/λ_O): λ̂ = (λ_air + sqrt(λ_air² − 4 λ_air χ))/2, χ as a fraction. Exact at u = u_ss when
// λ_ss > 2 χ_ss (the larger root is λ_ss only then; LpvTable::validate requires it). w_inj is the fuel the caller
// gives: the commanded fuel in the EMPC and the validation, not what a smoke limiter downstream may cut it to.
// grad (optional): dλ̂/du. Requires lambda_ss > 0; a non-finite u gives NaN (and a NaN grad).
double lambda_estimate(const EmissionsLpvModel& m, const Eigen::Vector3d& u, Eigen::Vector3d* grad = nullptr);
// h = g(λ̂(u)) − g(λ_ss) [%] and (optional) dh/du; 0 without a λ term.
double soot_lambda_term(const EmissionsLpvModel& m, const Eigen::Vector3d& u, Eigen::Vector3d* grad = nullptr);
// The NOx output's EGR term [ppm] at the airpath u = (p_im, chi_egr, w_inj); 0 without the curve.
double nox_egr_term(const EmissionsLpvModel& m, const Eigen::Vector3d& u);
// One step of the model's state in physical units (NOx ppm, soot %; the state map applied): x_{k+1} from x_k, u_k.
Eigen::Vector2d emissions_step(const EmissionsLpvModel& m, const Eigen::Vector2d& x, const Eigen::Vector3d& u);
// The model's output from its state x and the airpath its terms read: (NOx + the EGR term, soot + h); x itself without
// the terms.
Eigen::Vector2d emissions_output(const EmissionsLpvModel& m, const Eigen::Vector2d& x, const Eigen::Vector3d& u_lambda);

// z_{k+1} − z_ss = A (z_k − z_ss) + B (v_k − v_ss) + B_f (w_inj,k − w_ss), with
// z = (p_im [kPa], chi_egr [%]), v = (u_egr [%], u_vgt [% open, 100 = fully open]) and w_ss = ρ₂
// (the fuel coordinate of the grid point, clamped to the grid like every other entry).
struct AirpathLpvModel {
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d B = Eigen::Matrix2d::Zero();
  Eigen::Vector2d B_f = Eigen::Vector2d::Zero();
  Eigen::Vector2d z_ss = Eigen::Vector2d::Zero();
  Eigen::Vector2d v_ss = Eigen::Vector2d::Zero();
  double w_inj_ss_mg = 0;
};

// What the identification reports about its fit at one point (written to and read from the file).
struct LpvFitReport {
  Eigen::Vector2d emissions_rms = Eigen::Vector2d::Zero();  // one-step RMS error, normalised units
  Eigen::Vector2d airpath_rms = Eigen::Vector2d::Zero();    // one-step RMS error, kPa and %
  double emissions_spectral_radius = 0;                     // of Ã (computed, checked on reading)
  double airpath_spectral_radius = 0;                       // of A
};

struct LpvPoint {
  EmissionsLpvModel emissions;
  AirpathLpvModel airpath;  // w_inj_ss_mg is set from the grid
  LpvFitReport fit;
};

class LpvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

double spectral_radius(const Eigen::Matrix2d& A);

class LpvTable {
 public:
  LpvTable() = default;
  // Grid values strictly increasing, at least 1 each; points sized n_speed × n_fuel, all zero models.
  LpvTable(std::vector<double> N_e_rpm, std::vector<double> w_inj_mg);

  const std::vector<double>& speeds_rpm() const { return N_e_rpm_; }
  const std::vector<double>& fuels_mg() const { return w_inj_mg_; }
  int num_speeds() const { return static_cast<int>(N_e_rpm_.size()); }
  int num_fuels() const { return static_cast<int>(w_inj_mg_.size()); }

  LpvPoint& point(int i_speed, int j_fuel);
  const LpvPoint& point(int i_speed, int j_fuel) const;

  // The table's emissions state map (one per table, validate() checks it): point (0, 0)'s, a linear map for an
  // empty table (which emissions_at refuses anyway).
  const EmissionsStateMap& emissions_state() const;

  // Bilinear interpolation of every entry, ρ clamped to the grid. Exact at grid points.
  EmissionsLpvModel emissions_at(double N_e_rpm, double w_inj_mg) const;
  AirpathLpvModel airpath_at(double N_e_rpm, double w_inj_mg) const;
  // The points' λ_ss, interpolated like the models (also without a curve: the identification fits the curve on it).
  double lambda_ss_at(double N_e_rpm, double w_inj_mg) const;

  // Grid points (i_speed, j_fuel) whose emissions or airpath model has a spectral radius ≥ threshold.
  std::vector<std::pair<int, int>> unstable_points(double threshold = 1.0) const;

  // Recomputes the spectral radii of every point into its fit report.
  void update_spectral_radii();
  // Throws LpvError naming the point and entry if a model is non-finite or a σ is not positive.
  void validate() const;

  // Format 3: the soot row's λ curve (null: none; every point then has lambda_ss 0). emissions_at passes it on.
  std::shared_ptr<const SootLambdaCurve> soot_lambda;
  // Format 3, optional: the NOx output's EGR term's curve (null: none).
  std::shared_ptr<const SootLambdaCurve> nox_egr;

  // Header information carried by the file.
  std::string command;               // the command line that produced the table
  double sample_time_emissions_s = 0.1;
  double sample_time_airpath_s = 0.05;

 private:
  struct Weights {
    int i0, i1, j0, j1;
    double wi, wj;  // weight of i1, j1
  };
  Weights weights(double N_e_rpm, double w_inj_mg) const;

  std::vector<double> N_e_rpm_, w_inj_mg_;
  std::vector<LpvPoint> points_;  // index i_speed * num_fuels + j_fuel
};

}  // namespace dieselmpc::hierarchicalmpc
