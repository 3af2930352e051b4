#pragma once
// A synthetic 9 × 11 LPV table with physically signed, smoothly varying models (stands in for the
// identified tables until the identification step exists). Not used by the library itself.
#include "lpv/lpv_table.hpp"

namespace dieselmpc::hierarchicalmpc::test {

// Steady-state targets of the synthetic engine (the role of the baseline look-up tables).
double synthetic_p_im_kPa(double N_e_rpm, double w_inj_mg);
double synthetic_chi_egr_pct(double N_e_rpm, double w_inj_mg);

LpvTable synthetic_table();

}  // namespace dieselmpc::hierarchicalmpc::test
