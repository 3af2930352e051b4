#include "dieselmpc/dieselairpath/steady_state.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "dieselmpc/dieselairpath/errors.hpp"

namespace dieselmpc::airpath {
namespace {

constexpr int kN = 5;
constexpr double kDtFloor = 0.02;  // [s]  // p_im, p_em, X_Oim, X_Oem, omega_t
using Vec = Eigen::Matrix<double, kN, 1>;
using Mat = Eigen::Matrix<double, kN, kN>;

struct Problem {
  const Parameters& p;
  ModelOptions mopt;
  Inputs u;
  Vec scale;
  Vec lo, hi;  // integrator limits of airpath-mvem.md section 1, used as box constraints
  int evaluations = 0;

  State full_state(const Vec& z) const {
    State x{};
    for (int i = 0; i < kN; ++i) x[i] = z[i] * scale[i];
    x[kUegr1] = x[kUegr2] = u.u_egr_pct;
    x[kUvgt] = u.u_vgt_pct;
    return x;
  }
  // Scaled time derivatives dz/dt [1/s]; false outside the model's domain.
  bool rhs(const Vec& z, Vec& f, Signals* sig) {
    ++evaluations;
    State dx;
    if (!evaluate(p, mopt, full_state(z), u, &dx, sig)) return false;
    for (int i = 0; i < kN; ++i) f[i] = dx[i] / scale[i];
    return f.allFinite();
  }
  Vec project(const Vec& z) const { return z.cwiseMax(lo).cwiseMin(hi); }
};

std::string describe(const Inputs& u) {
  std::ostringstream os;
  os.precision(10);
  os << "N_e=" << u.N_e_rpm << " rpm, w_inj=" << u.w_inj_mg << " mg, u_egr=" << u.u_egr_pct
     << " %, u_vgt=" << u.u_vgt_pct << " %";
  return os.str();
}

}  // namespace

SteadyStateResult solve_steady_state(const Parameters& p, const Inputs& u_raw, const SteadyStateOptions& opt) {
  for (double v : {u_raw.N_e_rpm, u_raw.w_inj_mg, u_raw.u_egr_pct, u_raw.u_vgt_pct})
    if (!std::isfinite(v))
      throw InvalidInputError("airpath steady state: non-finite input (" + describe(u_raw) + ")");
  const Inputs u = saturate(p, u_raw);
  Problem pb{p, ModelOptions{false, opt.temperature}, u, {}, {}, {}};
  pb.scale << p.p_amb, p.p_amb, 0.1, 0.1, 1e4;
  const double w_rpm = std::numbers::pi / 30.0;
  State lo_x{0.5 * p.p_amb, 0.5 * p.p_amb, 0.0, 0.0, 100 * w_rpm};
  State hi_x{10 * p.p_amb, 20 * p.p_amb, p.X_Oc, p.X_Oc, 200000 * w_rpm};
  for (int i = 0; i < kN; ++i) {
    pb.lo[i] = lo_x[i] / pb.scale[i];
    pb.hi[i] = hi_x[i] / pb.scale[i];
  }

  Vec z;
  if (opt.initial_guess) {
    for (int i = 0; i < kN; ++i) z[i] = (*opt.initial_guess)[i] / pb.scale[i];
  } else {
    // Generic guess from the compressor's speed-pressure relation and a fuel-flow/turbo-speed trend of the
    // W&E engine; pseudo-transient continuation does the rest.
    const double W_f = 1e-6 * u.w_inj_mg * u.N_e_rpm * p.n_cyl / 120.0;
    const double w_t = std::min(1800.0 + 5.5e5 * W_f, 12000.0);
    const double p_im = p.p_amb * std::pow(1.0 + 3e-9 * w_t * w_t, p.gamma_a / (p.gamma_a - 1.0));
    const double W_ei = eta_vol(p, p_im, u.N_e_rpm) * p_im * u.N_e_rpm * p.V_d / (120.0 * p.R_a * p.T_im);
    const double X_Oe = std::max(0.0, (W_ei * p.X_Oc - W_f * p.AFs * p.X_Oc) / (W_ei + W_f));
    z << p_im / pb.scale[0], 1.05 * p_im / pb.scale[1], 0.97 * p.X_Oc / pb.scale[2], X_Oe / pb.scale[3],
        w_t / pb.scale[4];
  }
  z = pb.project(z);

  Vec f, f_trial, f_pert;
  Signals sig;
  if (!pb.rhs(z, f, &sig)) throw SteadyStateError("airpath steady state: the model is undefined at the initial guess (" + describe(u) + ")");
  // [s] pseudo time step; grows as the residual falls. A warm start is trusted to be close: nearly Newton.
  double dt = opt.initial_guess ? 100.0 : 0.02;
  double res_max = 0;
  int it = 0;
  Vec prev_step = Vec::Zero();
  for (;; ++it) {
    const auto r = balance_residuals(p, sig);
    res_max = 0;
    for (double v : r) res_max = std::max(res_max, std::abs(v));
    if (res_max < opt.tolerance) break;
    if (it >= opt.max_iterations) {
      std::ostringstream os;
      os << "airpath steady state did not converge at " << describe(u) << " after " << it
         << " iterations: max balance residual " << res_max << " (tolerance " << opt.tolerance
         << "), p_im=" << z[0] * pb.scale[0] << " Pa, p_em=" << z[1] * pb.scale[1]
         << " Pa, omega_t=" << z[4] * pb.scale[4] << " rad/s";
      throw SteadyStateError(os.str());
    }
    // Difference Jacobian of the scaled derivatives.
    Mat J;
    for (int j = 0; j < kN; ++j) {
      const double h = 1e-7 * std::max(std::abs(z[j]), 0.1);
      Vec zp = z;
      zp[j] += h;
      double hh = h;
      if (!pb.rhs(zp, f_pert, nullptr)) {
        zp[j] = z[j] - h;
        hh = -h;
        if (!pb.rhs(zp, f_pert, nullptr))
          throw SteadyStateError("airpath steady state: the model is undefined around the iterate (" + describe(u) + ")");
      }
      J.col(j) = (f_pert - f) / hh;
    }
    const double fn = f.norm();
    bool accepted = false;
    for (int tries = 0; tries < 40 && !accepted; ++tries) {
      const Mat A = Mat::Identity() / dt - J;
      const Vec delta = A.partialPivLu().solve(f);
      const Vec z_trial = pb.project(z + delta);
      Signals sig_trial;
      const bool ok_trial = delta.allFinite() && pb.rhs(z_trial, f_trial, &sig_trial);
      if (ok_trial && f_trial.norm() < 1.5 * fn + 1e-300) {
        const double fn_new = f_trial.norm();
        // Switched evolution relaxation: the time step grows as the residual shrinks. A mild rise of the
        // residual is normal on the way (the slow turbo mode, or lingering near the ghost of a saddle-node
        // where the engine itself takes tens of seconds): keep marching with growing steps. A strong rise
        // means Newton steps across a kink of the model (c_m switch at omega_tlin, compressor and EGR
        // clamps) that would settle into a 2-cycle: damp hard, down to a floor that keeps it an
        // implicit-Euler march along the physical transient.
        const double ratio = fn / std::max(fn_new, 1e-300);
        const Vec step = z_trial - z;
        const bool reversal = step.dot(prev_step) < -0.3 * step.norm() * prev_step.norm();
        prev_step = step;
        if (reversal)  // zig-zag across a kink: damp
          dt = std::max(0.3 * dt, std::min(dt, kDtFloor));
        else if (ratio >= 1.0)
          dt = std::min(dt * std::clamp(ratio, 2.0, 10.0), 1e12);
        else if (ratio >= 0.9)
          dt = std::min(dt * 1.5, 1e12);
        else
          dt = std::max(0.25 * dt, std::min(dt, kDtFloor));
        z = z_trial;
        f = f_trial;
        sig = sig_trial;
        accepted = true;
      } else {
        dt *= 0.25;
      }
    }
    if (!accepted) {
      std::ostringstream os;
      os << "airpath steady state stalled at " << describe(u) << " after " << it
         << " iterations (no acceptable step): max balance residual " << res_max;
      throw SteadyStateError(os.str());
    }
  }

  SteadyStateResult res;
  res.x = pb.full_state(z);
  res.signals = sig;
  res.residual = balance_residuals(p, sig);
  res.residual_max = res_max;
  res.iterations = it;
  res.evaluations = pb.evaluations;
  return res;
}

}  // namespace dieselmpc::airpath
