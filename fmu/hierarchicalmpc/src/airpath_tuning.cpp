#include "dieselmpc/hierarchicalmpc/airpath_tuning.hpp"

#include <cmath>
#include <deque>
#include <string>

namespace dieselmpc::hierarchicalmpc {

namespace {
void check(const AirpathTuningRule& r, const LpvTable& t) {
  if (r.delay_samples < 0 || r.delay_samples > 100) throw ParameterError("airpath tuning rule: delay_samples must be in 0..100");
  if (!(r.gain_factor > 0) || !std::isfinite(r.gain_factor)) throw ParameterError("airpath tuning rule: gain_factor must be > 0");
  if (!(r.disturbance_p_im_kPa > 0) || !(r.disturbance_chi_egr_pct > 0))
    throw ParameterError("airpath tuning rule: the disturbances must be > 0");
  if (!(r.max_contraction > 0) || !(r.max_scale >= 1) || !std::isfinite(r.max_scale))
    throw ParameterError("airpath tuning rule: max_contraction must be > 0 and max_scale >= 1");
  if (!(t.sample_time_airpath_s > 0) || !(r.run_s >= 8 * t.sample_time_airpath_s))
    throw ParameterError("airpath tuning rule: run_s must cover at least 8 airpath samples");
}
}  // namespace

AirpathTuningPoint airpath_contraction(const LpvTable& table, int i, int j, const AirpathMpcParameters& p,
                                       const AirpathTuningRule& rule) {
  check(rule, table);
  AirpathTuningPoint out;
  out.i = i;
  out.j = j;
  const AirpathLpvModel& m = table.point(i, j).airpath;
  const double N_e = table.speeds_rpm()[static_cast<std::size_t>(i)], w = table.fuels_mg()[static_cast<std::size_t>(j)];
  AirpathMpcParameters q = p;
  q.sample_time_s = table.sample_time_airpath_s;
  AirpathMpc mpc(q);
  mpc.set_initial_actuators(m.v_ss[0], m.v_ss[1]);
  const Eigen::Vector2d delta(rule.disturbance_p_im_kPa, rule.disturbance_chi_egr_pct);
  const long n = std::lround(rule.run_s / table.sample_time_airpath_s), quarter = n / 4;
  std::deque<Eigen::Vector2d> pipe(static_cast<std::size_t>(rule.delay_samples), m.v_ss);  // inputs in flight
  Eigen::Vector2d z = m.z_ss, v_last = m.v_ss;
  double first = 0, last = 0;
  for (long k = 0; k <= n; ++k) {
    // The first sample initialises the controller at the steady state; the disturbance acts from k = 1.
    const Eigen::Vector2d z_meas = k == 0 ? z : Eigen::Vector2d(z + delta);
    AirpathInput in;
    in.N_e_rpm = N_e;
    in.w_inj_mg = w;
    in.p_im_ref_kPa = m.z_ss[0];
    in.chi_egr_ref_pct = m.z_ss[1];
    in.p_im_kPa = z_meas[0];
    in.chi_egr_pct = z_meas[1];
    const AirpathOutput o = mpc.step(table, in);
    if (k > n - quarter && o.at_limit) out.limited = true;
    // The moves the disturbance causes: a damped loop's die out (however slowly the output settles), an
    // oscillating one's persist.
    const Eigen::Vector2d v_cmd(o.u_egr_pct, o.u_vgt_pct);
    if (k >= 1) {
      const double m2 = (v_cmd - v_last).squaredNorm();
      if (k <= quarter) first += m2;
      if (k > n - quarter) last += m2;
    }
    v_last = v_cmd;
    pipe.emplace_back(v_cmd);
    const Eigen::Vector2d v = pipe.front();
    pipe.pop_front();
    z = m.z_ss + m.A * (z - m.z_ss) + rule.gain_factor * m.B * (v - m.v_ss);
    if (!z.allFinite()) {
      out.contraction = HUGE_VAL;
      return out;
    }
  }
  out.contraction = std::sqrt(last / std::max(first, 1e-300));
  return out;
}

AirpathTuningResult choose_airpath_weights(const LpvTable& table, const AirpathMpcParameters& given,
                                           const AirpathTuningRule& rule) {
  check(rule, table);
  given.validate();
  AirpathTuningResult best;
  for (double s = 1;; s *= 2) {
    const double scale = std::min(s, rule.max_scale);
    AirpathMpcParameters p = given;
    p.R_fb *= scale;
    p.R_fb_output *= scale;
    AirpathTuningResult t;
    t.parameters = p;
    t.scale = scale;
    for (int i = 0; i < table.num_speeds(); ++i)
      for (int j = 0; j < table.num_fuels(); ++j) {
        const AirpathTuningPoint pt = airpath_contraction(table, i, j, p, rule);
        t.points.push_back(pt);
        if (!pt.limited && !(pt.contraction <= t.worst_contraction) ) {
          t.worst_contraction = pt.contraction;
          t.worst_i = i;
          t.worst_j = j;
        }
      }
    t.satisfied = t.worst_contraction <= rule.max_contraction;
    if (t.satisfied) return t;
    // Past some scale the loop only gets slower, which this measure also counts: when no scale meets c_max,
    // the one that came closest.
    if (scale == 1 || t.worst_contraction < best.worst_contraction) best = t;
    if (scale >= rule.max_scale) return best;
  }
}

}  // namespace dieselmpc::hierarchicalmpc
