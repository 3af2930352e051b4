#pragma once
// Glue for the plant-dependent suites: the plant's signals as EmissionsPhysics inputs (the same mapping
// the FMU's connections make: p_im, T_1, x_r, X_Oim, X_Oe, lambda_O, W_eo, N_e, w_inj).
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dieselairpath/model.hpp"
#include "dieselmpc/dieselairpath/parameters.hpp"
#include "dieselmpc/emissionsphysics/model.hpp"

namespace dieselmpc::emissionsphysics::testing {

inline const airpath::Parameters& plant_parameters() {
  static const airpath::Parameters p =
      airpath::load_parameters(DMPC_TEST_RESOURCES_DIR "/dieselairpath/engine_parameters.txt");
  return p;
}

inline Inputs from_plant(const airpath::Signals& s, double theta_soi_deg_atdc = -6.0, double p_rail_bar = 1500.0) {
  Inputs in;
  in.p_im_Pa = s.p_im_Pa;
  in.T_1_K = s.T_1_K;
  in.x_r = s.x_r;
  in.X_Oim = s.X_Oim;
  in.X_Oe = s.X_Oe;
  in.lambda_O = s.lambda_O;
  in.W_eo_kg_s = s.W_eo;
  in.n_e_rpm = s.N_e_rpm;
  in.u_delta_mg = s.w_inj_mg;
  in.theta_soi_deg_atdc = theta_soi_deg_atdc;
  in.p_rail_bar = p_rail_bar;
  return in;
}

}  // namespace dieselmpc::emissionsphysics::testing
