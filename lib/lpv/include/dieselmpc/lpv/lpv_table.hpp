#pragma once
// LPV models over a rectangular grid of the scheduling variable ρ = (N_e [rpm], w_inj [mg/stroke]):
// per grid point the normalised emissions model (paper eq. LPV model) and the airpath model (eq. airpath
// LPV model), evaluated by bilinear interpolation clamped at the grid edges.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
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
};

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

  // Grid points (i_speed, j_fuel) whose emissions or airpath model has a spectral radius ≥ threshold.
  std::vector<std::pair<int, int>> unstable_points(double threshold = 1.0) const;

  // Recomputes the spectral radii of every point into its fit report.
  void update_spectral_radii();
  // Throws LpvError naming the point and entry if a model is non-finite or a σ is not positive.
  void validate() const;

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
