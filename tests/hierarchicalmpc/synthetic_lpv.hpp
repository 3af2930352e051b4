#pragma once
// A synthetic 9 × 11 LPV table with physically signed, smoothly varying models (stands in for the
// identified tables until the identification step exists). Not used by the library itself.
#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::hierarchicalmpc::test {

// Steady-state targets of the synthetic engine (the role of the baseline look-up tables).
double synthetic_p_im_kPa(double N_e_rpm, double w_inj_mg);
double synthetic_chi_egr_pct(double N_e_rpm, double w_inj_mg);

LpvTable synthetic_table();

}  // namespace dieselmpc::hierarchicalmpc::test

namespace dieselmpc::hierarchicalmpc::test {

// Positional LPV plants built from a table's models, with optional mismatch: the "true" engine of the
// closed-loop tests. gain scales B (B̃), offset is added to the state each step (a constant model error).
struct EmissionsPlant {
  const LpvTable* table = nullptr;
  double gain = 1.0;
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();  // physical units per step
  Eigen::Vector2d x = Eigen::Vector2d::Zero();       // NOx ppm, soot %
  // Advances one emissions sample with inputs u = (p_im, chi_egr, w_inj) at ρ = (N_e, w_inj).
  void step(double N_e, const Eigen::Vector3d& u);
  void settle(double N_e, const Eigen::Vector3d& u, int steps = 200);
};

struct AirpathPlant {
  const LpvTable* table = nullptr;
  Eigen::Matrix2d gain = Eigen::Matrix2d::Identity();  // B_true = B · gain
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();    // constant additive disturbance per step
  Eigen::Vector2d z = Eigen::Vector2d::Zero();         // p_im kPa, chi_egr %
  void step(double N_e, double w_inj, const Eigen::Vector2d& v);
};

}  // namespace dieselmpc::hierarchicalmpc::test
