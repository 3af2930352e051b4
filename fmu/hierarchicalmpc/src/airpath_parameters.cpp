#include "dieselmpc/hierarchicalmpc/airpath_parameters.hpp"

#include <array>

namespace dieselmpc::hierarchicalmpc {

namespace {
using P = AirpathMpcParameters;
// Weights on quadratic costs are >= 0 (the move weights R > 0: validate()); rates > 0.
const std::array<AirpathParameter, 16> kTable{{
    {"Q_ff_p_im", "1/kPa2", 0, "airpath FF MPC weight on the p_im error of the plan (Q_ff)",
     [](P& p) -> double& { return p.Q_ff[0]; }},
    {"Q_ff_chi_egr", "1/%2", 0, "airpath FF MPC weight on the chi_egr error of the plan (Q_ff)",
     [](P& p) -> double& { return p.Q_ff[1]; }},
    {"R_ff_u_egr", "1/%2", 0, "airpath FF MPC weight on EGR valve moves (R_ff, > 0)",
     [](P& p) -> double& { return p.R_ff[0]; }},
    {"R_ff_u_vgt", "1/%2", 0, "airpath FF MPC weight on VGT moves (R_ff, > 0)",
     [](P& p) -> double& { return p.R_ff[1]; }},
    {"S_ff_u_egr", "1/%2", 0,
     "airpath FF MPC weight on the EGR plan's distance from the model's steady-state input for the target (S_ff)",
     [](P& p) -> double& { return p.S_ff[0]; }},
    {"S_ff_u_vgt", "1/%2", 0,
     "airpath FF MPC weight on the VGT plan's distance from the model's steady-state input for the target (S_ff)",
     [](P& p) -> double& { return p.S_ff[1]; }},
    {"Q_fb_p_im", "1/kPa2", 0, "airpath FB MPC weight on the predicted p_im error of the plant (Q_fb)",
     [](P& p) -> double& { return p.Q_fb[0]; }},
    {"Q_fb_chi_egr", "1/%2", 0, "airpath FB MPC weight on the predicted chi_egr error of the plant (Q_fb)",
     [](P& p) -> double& { return p.Q_fb[1]; }},
    {"R_fb_u_egr", "1/%2", 0, "airpath FB MPC weight on EGR valve feedback moves (R_fb, > 0)",
     [](P& p) -> double& { return p.R_fb[0]; }},
    {"R_fb_u_vgt", "1/%2", 0, "airpath FB MPC weight on VGT feedback moves (R_fb, > 0)",
     [](P& p) -> double& { return p.R_fb[1]; }},
    {"R_fb_output_p_im", "1/kPa2", 0,
     "airpath FB MPC weight on the settled p_im change a feedback move causes (R_fb_output)",
     [](P& p) -> double& { return p.R_fb_output[0]; }},
    {"R_fb_output_chi_egr", "1/%2", 0,
     "airpath FB MPC weight on the settled chi_egr change a feedback move causes (R_fb_output)",
     [](P& p) -> double& { return p.R_fb_output[1]; }},
    {"terminal_weight_ff", "1", 0, "airpath FF MPC terminal cost on the settled output, in stage weights Q_ff",
     [](P& p) -> double& { return p.terminal_weight_ff; }},
    {"terminal_weight_fb", "1", 0, "airpath FB MPC terminal cost on the settled deviation, in stage weights Q_fb",
     [](P& p) -> double& { return p.terminal_weight_fb; }},
    {"rate_u_egr", "%/s", 0, "EGR valve rate limit of the airpath MPC's commands (> 0)",
     [](P& p) -> double& { return p.limits.egr_rate_pct_per_s; }},
    {"rate_u_vgt", "%/s", 0, "VGT rate limit of the airpath MPC's commands (> 0)",
     [](P& p) -> double& { return p.limits.vgt_rate_pct_per_s; }},
}};
}  // namespace

std::span<const AirpathParameter> airpath_parameters() { return kTable; }

std::vector<std::pair<std::string, double>> airpath_parameter_values(const AirpathMpcParameters& p) {
  AirpathMpcParameters copy = p;
  std::vector<std::pair<std::string, double>> out;
  for (const auto& a : kTable) out.emplace_back(a.name, a.bind(copy));
  return out;
}

}  // namespace dieselmpc::hierarchicalmpc
