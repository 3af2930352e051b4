#pragma once
// The rule that chooses the airpath MPC's feedback weights from an identified LPV table (issue 14 item 3;
// docs/hierarchicalmpc.md, "Choosing the airpath weights for another plant"), so that the loop has a stated
// robustness margin on a plant the defaults were not tuned on (a limit cycle at the rate limit is the
// symptom of a feedback loop without one).
//
// At every grid point (i, j) the library's AirpathMpc runs in closed loop against the point's own identified
// model, z_{k+1} = z_ss + A (z_k − z_ss) + g B (v_{k−d} − v_ss), held at (N_e_i, w_inj_j) with the reference at
// z_ss, after a step output disturbance δ on the measurement: the plant has d samples of input delay and g
// times the gain that the model does not have (unmodelled actuator delays and gain errors). The signals stay
// small, so the constraints are inactive and this is the linearised closed loop. Its contraction, on the
// actuator moves Δv_k = v_k − v_{k−1} the disturbance causes (a damped loop's die out, an oscillating one's
// persist, as in a limit cycle),
//     c(i, j) = rms(Δv over the last quarter of the run) / rms(Δv over the first quarter),
// must not exceed c_max at any point where no actuator sat at a limit. The rule takes the parameters given and
// multiplies both feedback move weights, R_fb and R_fb_output, by the smallest s in 1, 2, 4, ..., s_max that
// meets it everywhere (s = 1: the given weights are kept unchanged); when none does, by the s that came
// closest (satisfied = false). The rate limits are the actuators' own (the plant's data), not something the
// table identifies: the rule keeps them.
#include <string>
#include <vector>

#include "dieselmpc/hierarchicalmpc/airpath_mpc.hpp"
#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::hierarchicalmpc {

struct AirpathTuningRule {
  int delay_samples = 1;          // d: unmodelled input delay [samples of Ts_airpath]
  double gain_factor = 1.5;       // g: plant gain / model gain
  double disturbance_p_im_kPa = 1.0, disturbance_chi_egr_pct = 0.5;  // δ
  double run_s = 10.0;            // length of each closed-loop run
  double max_contraction = 0.2;   // c_max: the last quarter's moves at most a fifth of the first's
  double max_scale = 256;         // s_max
};

struct AirpathTuningPoint {
  int i = 0, j = 0;
  double contraction = 0;  // c(i, j) with the chosen weights
  bool limited = false;    // an actuator sat at a position limit: the point is not judged
};

struct AirpathTuningResult {
  AirpathMpcParameters parameters;  // the given ones with R_fb, R_fb_output × scale
  double scale = 1;
  bool satisfied = false;           // false: no s meets c_max everywhere (parameters: the closest s's)
  double worst_contraction = 0;     // over the judged points
  int worst_i = -1, worst_j = -1;
  std::vector<AirpathTuningPoint> points;
};

// Throws ParameterError for invalid parameters or rule settings.
AirpathTuningResult choose_airpath_weights(const LpvTable& table, const AirpathMpcParameters& given,
                                           const AirpathTuningRule& rule = {});

// c(i, j) of one point with these parameters (what the rule evaluates; exposed for tests and reports).
AirpathTuningPoint airpath_contraction(const LpvTable& table, int i, int j, const AirpathMpcParameters& p,
                                       const AirpathTuningRule& rule = {});

}  // namespace dieselmpc::hierarchicalmpc
