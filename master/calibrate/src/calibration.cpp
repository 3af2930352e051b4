#include "dieselmpc/calibrate/calibration.hpp"

#include <nlopt.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

namespace dieselmpc::calibrate {
namespace {

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

// Evaluations of one optimisation, memoised on the exact argument: NLopt asks for the objective and the
// constraints at the same point separately. The last converged state warm-starts the next steady state.
class PointCache {
public:
  PointCache(const SteadyPlant& e, double n) : e_(e), n_(n) {}
  // nullptr when the steady state failed (counted; the optimiser then sees a penalty)
  const PointResult* get(double w, double egr, double vgt) {
    if (valid_ && w == w_ && egr == egr_ && vgt == vgt_) return ok_ ? &r_ : nullptr;
    w_ = w, egr_ = egr, vgt_ = vgt, valid_ = true;
    try {
      r_ = evaluate_point(e_, n_, w, egr, vgt, warm_);
      warm_ = r_.ss.x;
      ok_ = true;
    } catch (const CalibrationError& ex) {
      ok_ = false;
      ++failures_;
      last_error_ = ex.what();
    }
    ++evaluations_;
    return ok_ ? &r_ : nullptr;
  }
  int failures() const { return failures_; }
  int evaluations() const { return evaluations_; }
  const std::string& last_error() const { return last_error_; }

private:
  const SteadyPlant& e_;
  double n_;
  double w_ = 0, egr_ = 0, vgt_ = 0;
  bool valid_ = false, ok_ = false;
  PointResult r_{};
  std::optional<airpath::State> warm_;
  int failures_ = 0, evaluations_ = 0;
  std::string last_error_;
};

// A box-constrained problem in scaled variables z in [0, 1]^n for NLopt's COBYLA, with m inequality
// constraints g(z) <= 0 evaluated together with the objective (cached).
struct Problem {
  std::size_t n = 0, m = 0;
  std::function<double(const double* z)> objective;          // minimised
  std::function<void(const double* z, double* g)> constraints;
};

double nl_objective(unsigned, const double* z, double*, void* data) {
  return static_cast<Problem*>(data)->objective(z);
}
void nl_constraints(unsigned, double* g, unsigned, const double* z, double*, void* data) {
  static_cast<Problem*>(data)->constraints(z, g);
}

// Runs COBYLA from z0 (in place); returns NLopt's result code.
nlopt_result run_cobyla(Problem& pb, std::vector<double>& z, int max_eval, double& f) {
  nlopt_opt o = nlopt_create(NLOPT_LN_COBYLA, static_cast<unsigned>(pb.n));
  std::vector<double> lb(pb.n, 0.0), ub(pb.n, 1.0), tol(pb.m, 1e-7);
  nlopt_set_lower_bounds(o, lb.data());
  nlopt_set_upper_bounds(o, ub.data());
  nlopt_set_min_objective(o, nl_objective, &pb);
  if (pb.m > 0) nlopt_add_inequality_mconstraint(o, static_cast<unsigned>(pb.m), nl_constraints, &pb, tol.data());
  nlopt_set_xtol_abs1(o, 1e-6);
  nlopt_set_ftol_abs(o, 1e-10);
  nlopt_set_maxeval(o, max_eval);
  std::vector<double> step(pb.n, 0.1);
  nlopt_set_initial_step(o, step.data());
  const nlopt_result res = nlopt_optimize(o, z.data(), &f);
  nlopt_destroy(o);
  return res;
}

double max_violation(const Problem& pb, const std::vector<double>& z) {
  std::vector<double> g(pb.m);
  pb.constraints(z.data(), g.data());
  double v = 0;
  for (double x : g) v = std::max(v, x);
  return v;
}

}  // namespace

void parallel_for(std::size_t n, unsigned threads, const std::function<void(std::size_t)>& f) {
  threads = std::max(1u, std::min<unsigned>(threads, static_cast<unsigned>(std::max<std::size_t>(n, 1))));
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex m;
  auto work = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= n) return;
      {
        std::lock_guard<std::mutex> lk(m);
        if (error) return;
      }
      try {
        f(i);
      } catch (...) {
        std::lock_guard<std::mutex> lk(m);
        if (!error) error = std::current_exception();
        return;
      }
    }
  };
  if (threads == 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t) pool.emplace_back(work);
    for (auto& t : pool) t.join();
  }
  if (error) std::rethrow_exception(error);
}

// ------------------------------------------------------------------------------------------ full load
namespace {

struct FullLoadLimits {
  double lambda_min, p_em_max_kPa, n_t_max_rpm;
  // scaled constraint values g <= 0
  void eval(const PointResult& r, double* g) const {
    g[0] = (lambda_min - r.lambda_O) / lambda_min;
    g[1] = (r.p_em_kPa - p_em_max_kPa) / p_em_max_kPa;
    g[2] = (r.n_t_rpm - n_t_max_rpm) / n_t_max_rpm;
  }
  bool feasible(const PointResult& r) const {
    return r.lambda_O >= lambda_min && r.p_em_kPa <= p_em_max_kPa && r.n_t_rpm <= n_t_max_rpm;
  }
};

// Largest fuel in [w_lo, w_hi] at fixed actuators that meets the limits (all of them tighten with fuel).
// Returns w_lo - 1 if even w_lo is infeasible.
double max_feasible_fuel(PointCache& c, const FullLoadLimits& lim, double egr, double vgt, double w_lo, double w_hi) {
  const PointResult* r = c.get(w_hi, egr, vgt);
  if (r && lim.feasible(*r)) return w_hi;
  r = c.get(w_lo, egr, vgt);
  if (!r || !lim.feasible(*r)) return w_lo - 1;
  double lo = w_lo, hi = w_hi;
  while (hi - lo > 1e-6) {
    const double mid = 0.5 * (lo + hi);
    r = c.get(mid, egr, vgt);
    if (r && lim.feasible(*r)) lo = mid; else hi = mid;
  }
  return lo;
}

}  // namespace

FullLoadResult compute_full_load(const SteadyPlant& e, const FullLoadSettings& s, const RunSettings& run) {
  if (s.speeds_rpm.size() < 2) throw CalibrationError("full-load curve: at least 2 speeds needed");
  const FullLoadLimits lim{s.lambda_min, s.p_em_max_kPa, s.n_t_max_rpm};
  const double w_lo = std::max(e.w_inj_min_mg(), 10.0), w_hi = s.w_inj_max_mg;
  const double vgt_lo = s.u_vgt_min_pct, vgt_hi = s.u_vgt_max_pct, egr_hi = s.u_egr_max_pct;
  FullLoadResult out;
  out.points.resize(s.speeds_rpm.size());
  std::vector<std::string> warn(s.speeds_rpm.size()), caps(s.speeds_rpm.size());

  parallel_for(s.speeds_rpm.size(), run.threads, [&](std::size_t k) {
    const double n = s.speeds_rpm[k];
    PointCache cache(e, n);
    // z = (fuel, egr, vgt) scaled to [0, 1]
    auto unscale = [&](const double* z, double& w, double& egr, double& vgt) {
      w = w_lo + z[0] * (w_hi - w_lo);
      egr = z[1] * egr_hi;
      vgt = vgt_lo + z[2] * (vgt_hi - vgt_lo);
    };
    Problem pb;
    pb.n = 3;
    pb.m = 3;
    pb.objective = [&](const double* z) {
      double w, egr, vgt;
      unscale(z, w, egr, vgt);
      const PointResult* r = cache.get(w, egr, vgt);
      // The small EGR term picks the closed valve where the torque does not depend on it (no EGR flow
      // while p_im >= p_em); it is worth 0.1 N.m over the valve's whole travel.
      return r ? -r->M_e_Nm / 1000.0 + 1e-4 * z[1] : 10.0;
    };
    pb.constraints = [&](const double* z, double* g) {
      double w, egr, vgt;
      unscale(z, w, egr, vgt);
      const PointResult* r = cache.get(w, egr, vgt);
      if (r) lim.eval(*r, g); else g[0] = g[1] = g[2] = 1.0;
    };
    double best_M = -std::numeric_limits<double>::infinity();
    double best_egr = 0, best_vgt = 0, best_w = 0;
    int good_starts = 0;
    for (double vgt0 : s.start_vgt_pct) {
      std::vector<double> z{0.5, 0.0, std::clamp((vgt0 - vgt_lo) / (vgt_hi - vgt_lo), 0.0, 1.0)};
      double f = 0;
      const nlopt_result res = run_cobyla(pb, z, s.max_evaluations, f);
      if (res < 0) continue;
      double w, egr, vgt;
      unscale(z.data(), w, egr, vgt);
      // Polish: at the optimiser's actuator positions, the largest fuel that meets every limit exactly
      // (COBYLA ends within its tolerance of the constraint, possibly just outside).
      if (egr < 1e-6) egr = 0.0;  // round-off on the inactive bound: a closed valve
      const double wf = max_feasible_fuel(cache, lim, egr, vgt, w_lo, w_hi);
      if (wf < w_lo) continue;
      const PointResult* r = cache.get(wf, egr, vgt);
      if (!r) continue;
      ++good_starts;
      if (r->M_e_Nm > best_M) best_M = r->M_e_Nm, best_egr = egr, best_vgt = vgt, best_w = wf;
    }
    if (good_starts == 0)
      throw CalibrationError("full-load optimisation found no feasible point at N_e = " + fmt("%g", n) +
                             " rpm (" + std::to_string(cache.failures()) + " failed steady states; last: " +
                             cache.last_error() + ")");
    PointResult r = evaluate_point(e, n, best_w, best_egr, best_vgt);
    // The plant's own limiter (a plant FMU's smoke limiter or fuel cap) may inject less than asked: then more
    // requested fuel gives no more torque, and the full load is what the plant delivers. The point is taken
    // again at the injected fuel as the request, which the plant must then deliver.
    const double requested_w = best_w;
    const bool plant_cut = r.w_inj_applied_mg < best_w * (1 - kFeasibilityTolerance);
    if (plant_cut) {
      best_w = r.w_inj_applied_mg;
      const PointResult again = evaluate_point(e, n, best_w, best_egr, best_vgt);
      if (again.w_inj_applied_mg < best_w * (1 - kFeasibilityTolerance) ||
          std::abs(again.M_e_Nm - r.M_e_Nm) > 1e-3 * std::max(std::abs(r.M_e_Nm), 100.0))
        throw CalibrationError("full load at N_e = " + fmt("%g rpm: the plant injected %.6g mg of %.6g mg requested, ", n,
                                                           best_w, requested_w) +
                               fmt("but %.6g mg of %.6g mg requested when asked for that (torque %.6g against ", again.w_inj_applied_mg,
                                   best_w, again.M_e_Nm) +
                               fmt("%.6g N.m): its fuel cap depends on the request, so no full-load fuel is defined", r.M_e_Nm));
      r = again;
    }
    FullLoadPoint p{};
    p.N_e_rpm = n;
    p.M_max_Nm = r.M_e_Nm;
    p.w_inj_mg = best_w;
    p.u_egr_pct = best_egr;
    p.u_vgt_pct = best_vgt;
    p.lambda_O = r.lambda_O;
    p.p_em_kPa = r.p_em_kPa;
    p.n_t_rpm = r.n_t_rpm;
    p.p_im_kPa = r.p_im_kPa;
    p.chi_egr_pct = r.chi_egr_pct;
    p.M_motoring_Nm = 0;
    constexpr double band = 2e-3;  // a limit within 0.2 % counts as active
    if (r.lambda_O <= s.lambda_min * (1 + band)) p.active_limits |= kLimitSmoke;
    if (r.p_em_kPa >= s.p_em_max_kPa * (1 - band)) p.active_limits |= kLimitPem;
    if (r.n_t_rpm >= s.n_t_max_rpm * (1 - band)) p.active_limits |= kLimitTurbo;
    if (best_w >= w_hi - 1e-3) p.active_limits |= kLimitFuel;
    if (plant_cut) {
      p.active_limits |= kLimitPlant;
      caps[k] = fmt("%g rpm: requested %.4g, injected %.4g mg", n, requested_w, best_w);
    }
    if (good_starts < static_cast<int>(s.start_vgt_pct.size()) || cache.failures() > 0) {
      if (good_starts < static_cast<int>(s.start_vgt_pct.size())) p.active_limits |= kLimitStruggled;
      warn[k] = "full load at N_e = " + fmt("%g", n) + " rpm: " + std::to_string(good_starts) + " of " +
                std::to_string(s.start_vgt_pct.size()) + " starts usable, " + std::to_string(cache.failures()) +
                " of " + std::to_string(cache.evaluations()) + " steady states failed" +
                (cache.failures() ? " (last: " + cache.last_error() + ")" : "");
    }
    out.points[k] = p;
    if (run.log)
      run.log(fmt("full load %5.0f rpm: M_max %7.1f N.m, w_inj %6.1f mg, u_egr %5.1f %%, ", n, p.M_max_Nm, best_w,
                  best_egr) +
              fmt("u_vgt %5.1f %%, lambda_O %.3f, p_em %.1f kPa, ", best_vgt, r.lambda_O, r.p_em_kPa) +
              fmt("n_t %.0f rpm, limits ", r.n_t_rpm) + limits_to_string(p.active_limits));
  });
  for (auto& w : warn)
    if (!w.empty()) out.warnings.push_back(w);
  for (auto& c : caps)
    if (!c.empty()) out.plant_caps.push_back(c);
  return out;
}

// ------------------------------------------------------------------------------------------- baseline
namespace {

struct BaselineProblemData {
  const SteadyPlant* e;
  const BaselineSettings* s;
  double n, w, lambda_min, soot_cap, p_em_max, n_t_max;
};

BaselinePoint to_baseline_point(const PointResult& r, double egr, double vgt, int full_load) {
  BaselinePoint q{};
  q.u_egr_pct = egr;
  q.u_vgt_pct = vgt;
  q.p_im_trg_kPa = r.p_im_kPa;
  q.chi_egr_trg_pct = r.chi_egr_pct;
  q.M_e_Nm = r.M_e_Nm;
  q.lambda_O = r.lambda_O;
  q.p_em_kPa = r.p_em_kPa;
  q.n_t_rpm = r.n_t_rpm;
  q.NOx_ppm = r.em.NOx_ppm;
  q.soot_mg_m3 = r.soot_mg_m3;
  q.bsfc_g_kWh = std::isfinite(r.bsfc_g_kWh) ? r.bsfc_g_kWh : 0.0;  // 0: no positive brake power
  q.full_load = full_load;
  return q;
}

}  // namespace

BaselineResult compute_baseline(const SteadyPlant& e, const BaselineSettings& s, const FullLoadCurve& fl,
                                double lambda_min_fl, double p_em_max_kPa, double n_t_max_rpm,
                                const RunSettings& run) {
  const std::size_t nn = s.speeds_rpm.size(), nw = s.fuels_mg.size();
  if (nn < 2 || nw < 2) throw CalibrationError("baseline calibration: at least a 2 x 2 grid needed");
  for (std::size_t i = 1; i < nn; ++i)
    if (!(s.speeds_rpm[i] > s.speeds_rpm[i - 1])) throw CalibrationError("baseline grid speeds not increasing");
  for (std::size_t j = 1; j < nw; ++j)
    if (!(s.fuels_mg[j] > s.fuels_mg[j - 1])) throw CalibrationError("baseline grid fuels not increasing");
  const double egr_hi = s.u_egr_max_pct;
  const double q_HV_kJ_g = e.q_HV_J_kg() * 1e-6;

  BaselineResult out;
  out.points.resize(nn * nw);
  std::vector<char> is_fl(nn * nw, 0), feasible(nn * nw, 1);
  std::vector<double> soot_cap(nn * nw, s.soot_max_mg_m3), lam_min(nn * nw, lambda_min_fl);
  std::vector<std::string> warn(nn * nw);

  // Points at or above the full-load fuel: the full-load actuator positions and the full-load steady state.
  for (std::size_t i = 0; i < nn; ++i)
    for (std::size_t j = 0; j < nw; ++j)
      if (s.fuels_mg[j] >= fl.fuel_max_mg(s.speeds_rpm[i])) is_fl[i * nw + j] = 1;

  // Actuator positions of the full-load curve at speed n, linear in speed (clamped).
  auto fl_position = [&](double n) {
    const auto& pts = fl.points();
    if (n <= pts.front().N_e_rpm) return std::pair{pts.front().u_egr_pct, pts.front().u_vgt_pct};
    if (n >= pts.back().N_e_rpm) return std::pair{pts.back().u_egr_pct, pts.back().u_vgt_pct};
    std::size_t i = 0;
    while (pts[i + 1].N_e_rpm < n) ++i;
    const double t = (n - pts[i].N_e_rpm) / (pts[i + 1].N_e_rpm - pts[i].N_e_rpm);
    return std::pair{pts[i].u_egr_pct + t * (pts[i + 1].u_egr_pct - pts[i].u_egr_pct),
                     pts[i].u_vgt_pct + t * (pts[i + 1].u_vgt_pct - pts[i].u_vgt_pct)};
  };

  // Per-point objective with an optional smoothness penalty towards fixed neighbour positions.
  auto solve_point = [&](std::size_t k, const std::vector<std::pair<double, double>>& starts,
                         const std::vector<std::pair<double, double>>& neighbours, bool first_pass) {
    const double n = s.speeds_rpm[k / nw], w = s.fuels_mg[k % nw];
    PointCache cache(e, n);
    // The VGT range always includes the full-load position at this speed, so the part load next to full
    // load can reach the air the full-load point has.
    const double vgt_fl = fl_position(n).second;
    const double vgt_lo = std::min(s.u_vgt_min_pct, vgt_fl), vgt_hi = std::max(s.u_vgt_max_pct, vgt_fl);
    const double r_load = std::clamp(w / fl.fuel_max_mg(n), 0.0, 1.0);
    // J is scaled by the full-load fuel flow at this speed (not by the point's own fuel flow, which would
    // magnify the few ppm of NOx near motoring), so the penalty weights mean the same across a speed.
    const double fuel_scale_g_s = fl.fuel_max_mg(n) * 1e-3 * e.n_cyl() * n / 120.0;
    const double lmin = lambda_min_fl + s.lambda_margin_full_load +
                        (s.lambda_margin_part_load - s.lambda_margin_full_load) * (1.0 - r_load);
    double cap = s.soot_max_mg_m3;
    if (first_pass) {
      // Where the engine smokes above the bound even with the EGR valve closed, EGR may raise soot by at most
      // soot_growth over that level: the least soot with the valve closed among VGT positions that keep
      // lambda, p_em and n_t within their limits (if none does, the most open VGT: lowest p_em).
      double soot0 = std::numeric_limits<double>::infinity();
      for (int q = 0; q <= 8; ++q) {
        const PointResult* r0 = cache.get(w, 0.0, vgt_lo + (vgt_hi - vgt_lo) * q / 8.0);
        if (r0 && r0->lambda_O >= lmin && r0->p_em_kPa <= p_em_max_kPa && r0->n_t_rpm <= n_t_max_rpm &&
            r0->w_inj_applied_mg >= w * (1 - kFeasibilityTolerance))
          soot0 = std::min(soot0, r0->soot_mg_m3);
      }
      if (!std::isfinite(soot0))
        if (const PointResult* r0 = cache.get(w, 0.0, vgt_hi)) soot0 = r0->soot_mg_m3;
      if (std::isfinite(soot0)) cap = std::max(cap, s.soot_growth * soot0);
      soot_cap[k] = cap;
      lam_min[k] = lmin;
    } else {
      cap = soot_cap[k];
    }
    auto unscale = [&](const double* z, double& egr, double& vgt) {
      egr = z[0] * egr_hi;
      vgt = vgt_lo + z[1] * (vgt_hi - vgt_lo);
    };
    Problem pb;
    pb.n = 2;
    // A plant that can cut the fuel (its own smoke limiter) must inject the grid's fuel at a part-load point:
    // a fifth constraint, injected >= requested within the feasibility tolerance (strictly inactive where it
    // injects the request, so it does not move the optimiser there).
    const bool cut_constraint = e.may_cut_fuel();
    pb.m = cut_constraint ? 5 : 4;
    pb.objective = [&](const double* z) {
      double egr, vgt;
      unscale(z, egr, vgt);
      const PointResult* r = cache.get(w, egr, vgt);
      if (!r) return 1e3;
      const double J = (s.k_NOx * r->NOx_g_s - r->P_e_kW / (s.eta_ref * q_HV_kJ_g)) / fuel_scale_g_s;
      double pen = 0;
      for (const auto& [ne, nv] : neighbours) {
        const double de = (egr - ne) / 100.0, dv = (vgt - nv) / 100.0;
        pen += de * de + dv * dv;
      }
      // A weak pull towards a closed EGR valve and a mid VGT position decides where J is flat (no EGR
      // flow, f_egr saturated, motoring).
      const double re = egr / 100.0, rv = (vgt - s.u_vgt_preferred_pct) / 100.0;
      return J + s.smoothness * pen + s.regularisation * (re * re + rv * rv);
    };
    pb.constraints = [&](const double* z, double* g) {
      double egr, vgt;
      unscale(z, egr, vgt);
      const PointResult* r = cache.get(w, egr, vgt);
      if (!r) {
        for (std::size_t q = 0; q < pb.m; ++q) g[q] = 1.0;
        return;
      }
      g[0] = (lmin - r->lambda_O) / lmin;
      g[1] = (r->soot_mg_m3 - cap) / cap;
      g[2] = (r->p_em_kPa - p_em_max_kPa) / p_em_max_kPa;
      g[3] = (r->n_t_rpm - n_t_max_rpm) / n_t_max_rpm;
      if (cut_constraint) g[4] = (w - r->w_inj_applied_mg) / w - kFeasibilityTolerance;
    };
    double best_f = std::numeric_limits<double>::infinity(), best_v = std::numeric_limits<double>::infinity();
    std::pair<double, double> best{0, 0};
    int usable = 0;
    for (const auto& [egr0, vgt0] : starts) {
      std::vector<double> z{std::clamp(egr0 / egr_hi, 0.0, 1.0), std::clamp((vgt0 - vgt_lo) / (vgt_hi - vgt_lo), 0.0, 1.0)};
      double f = 0;
      if (run_cobyla(pb, z, s.max_evaluations, f) < 0) continue;
      double egr, vgt;
      unscale(z.data(), egr, vgt);
      if (!cache.get(w, egr, vgt)) continue;
      ++usable;
      const double v = max_violation(pb, z);
      f = pb.objective(z.data());
      // feasible beats infeasible; among feasible the lower objective; among infeasible the smaller violation
      constexpr double tol = kFeasibilityTolerance;
      const bool better = (v <= tol && (best_v > tol || f < best_f)) || (v > tol && best_v > tol && v < best_v);
      if (better) best_f = f, best_v = v, best = {egr, vgt};
    }
    if (usable == 0)
      throw CalibrationError("baseline optimisation failed at N_e = " + fmt("%g rpm, w_inj = %g mg", n, w) + ": " +
                             std::to_string(cache.failures()) + " steady states failed (last: " + cache.last_error() +
                             ")");
    feasible[k] = best_v <= kFeasibilityTolerance;
    warn[k].clear();
    if (!feasible[k])
      warn[k] = "baseline at N_e = " + fmt("%g rpm, w_inj = %g mg: no start met every constraint, ", n, w) +
                fmt("least violation %.3g kept (u_egr %.1f %%, u_vgt %.1f %%)", best_v, best.first, best.second);
    // COBYLA leaves round-off below its step tolerance on an inactive bound; a closed valve is 0.
    if (best.first < 1e-6) best.first = 0.0;
    const PointResult r = evaluate_point(e, n, w, best.first, best.second);
    out.points[k] = to_baseline_point(r, best.first, best.second, 0);
  };

  // Full-load points first (they are fixed neighbours for the smoothing pass).
  std::vector<std::size_t> fl_idx, free_idx;
  for (std::size_t k = 0; k < nn * nw; ++k) (is_fl[k] ? fl_idx : free_idx).push_back(k);
  parallel_for(fl_idx.size(), run.threads, [&](std::size_t t) {
    const std::size_t k = fl_idx[t];
    const double n = s.speeds_rpm[k / nw];
    const auto [egr, vgt] = fl_position(n);
    const PointResult r = evaluate_point(e, n, fl.fuel_max_mg(n), egr, vgt);
    out.points[k] = to_baseline_point(r, egr, vgt, 1);
  });

  // Pass 1: every part-load point on its own from several starts.
  // On a plant that can cut the fuel, a point where no shipped start met every constraint is solved again with
  // the full-load positions at its speed as one more start: they give the air for the full-load fuel without a
  // cut, where the shipped starts (VGT 40-80 %) may all be cut near full load (DieselAirpath.fmu with its own
  // limiter at 700 rpm, 200 mg). Only as a fallback, so a point the shipped starts solve stays the optimum the
  // library calibration finds (an extra start elsewhere reaches other local optima where the objective is flat).
  parallel_for(free_idx.size(), run.threads, [&](std::size_t t) {
    const std::size_t k = free_idx[t];
    solve_point(k, s.starts, {}, true);
    if (feasible[k] || !e.may_cut_fuel()) return;
    std::vector<std::pair<double, double>> starts = s.starts;
    starts.push_back(fl_position(s.speeds_rpm[k / nw]));
    solve_point(k, starts, {}, true);
  });

  // Pass 2: smoothing sweeps, red-black so that a sweep's result does not depend on the thread count.
  for (int sweep = 0; sweep < s.smoothing_sweeps && s.smoothness > 0; ++sweep) {
    for (int colour = 0; colour < 2; ++colour) {
      std::vector<std::size_t> idx;
      for (std::size_t k : free_idx)
        if (static_cast<int>((k / nw + k % nw) % 2) == colour) idx.push_back(k);
      const std::vector<BaselinePoint> snapshot = out.points;
      parallel_for(idx.size(), run.threads, [&](std::size_t t) {
        const std::size_t k = idx[t], i = k / nw, j = k % nw;
        std::vector<std::pair<double, double>> nb;
        if (i > 0) nb.emplace_back(snapshot[k - nw].u_egr_pct, snapshot[k - nw].u_vgt_pct);
        if (i + 1 < nn) nb.emplace_back(snapshot[k + nw].u_egr_pct, snapshot[k + nw].u_vgt_pct);
        if (j > 0) nb.emplace_back(snapshot[k - 1].u_egr_pct, snapshot[k - 1].u_vgt_pct);
        if (j + 1 < nw) nb.emplace_back(snapshot[k + 1].u_egr_pct, snapshot[k + 1].u_vgt_pct);
        solve_point(k, {{snapshot[k].u_egr_pct, snapshot[k].u_vgt_pct}}, nb, false);
      });
    }
  }
  for (std::size_t k = 0; k < nn * nw; ++k) {
    if (!warn[k].empty()) out.warnings.push_back(warn[k]);
    if (!feasible[k]) ++out.infeasible;
  }
  if (run.log)
    for (std::size_t k = 0; k < nn * nw; ++k) {
      const auto& q = out.points[k];
      run.log(fmt("baseline %5.0f rpm %6.1f mg: ", s.speeds_rpm[k / nw], s.fuels_mg[k % nw]) +
              fmt("u_egr %5.1f %%, u_vgt %5.1f %%, p_im %6.1f kPa, ", q.u_egr_pct, q.u_vgt_pct, q.p_im_trg_kPa) +
              fmt("chi_egr %5.2f %%, lambda_O %.2f, NOx %6.0f ppm, ", q.chi_egr_trg_pct, q.lambda_O, q.NOx_ppm) +
              fmt("soot %6.2f mg/m3, bsfc %.1f g/kWh", q.soot_mg_m3, q.bsfc_g_kWh) + (q.full_load ? " (full load)" : ""));
    }
  return out;
}

// ----------------------------------------------------------------------------------------- torque map
TorqueMapResult compute_torque_map(const SteadyPlant& e, const std::vector<double>& speeds,
                                   const std::vector<double>& fuels, const FullLoadCurve& fl,
                                   const BaselineCalibration& bl, const RunSettings& run) {
  if (fuels.size() < 2 || fuels.front() != 0.0) throw CalibrationError("torque map: the fuel axis must start at 0 mg");
  const std::size_t nn = speeds.size(), nw = fuels.size();
  std::vector<double> m(nn * nw), mot(nn);
  std::vector<std::vector<std::string>> cut(nn);  // map points below full load where the plant injected less than requested
  std::vector<std::string> not_rising(nn);
  std::vector<double> clamp(nn);
  parallel_for(nn, run.threads, [&](std::size_t i) {
    const double n = speeds[i];
    clamp[i] = fl.fuel_max_mg(n);
    std::optional<airpath::State> warm;
    for (std::size_t j = 0; j < nw; ++j) {
      // The motoring row: the plant's smallest fuel at the baseline positions of that fuel, with the
      // indicated work of the fuel removed (the closed-throttle torque, w_inj -> 0).
      const double w = j == 0 ? e.w_inj_min_mg() : fuels[j];
      const double egr = bl.u_egr_pct(n, w), vgt = bl.u_vgt_pct(n, w);
      const PointResult r = evaluate_point(e, n, w, egr, vgt, warm);
      warm = r.ss.x;
      if (j > 0 && w < fl.fuel_max_mg(n) * (1 - kFeasibilityTolerance) && r.w_inj_applied_mg < w * (1 - kFeasibilityTolerance)) {
        const std::string c = fmt("N_e = %g rpm, w_inj = %g mg (injected %.4g mg)", n, w, r.w_inj_applied_mg);
        cut[i].push_back(c);
        if (j > 1 && !(r.M_e_Nm > m[i * nw + j - 1]) && not_rising[i].empty() && w < clamp[i]) {
          clamp[i] = fuels[j - 1];
          not_rising[i] = fmt("%g rpm: %g mg (the plant injected %.4g mg of %g requested at ", n, fuels[j - 1], r.w_inj_applied_mg, w) +
                          fmt("the baseline positions, torque %.6g N.m against %.6g N.m; full-load fuel %.6g mg)", r.M_e_Nm,
                              m[i * nw + j - 1], fl.fuel_max_mg(n));
        }
      }
      if (j == 0) {
        mot[i] = e.motoring_torque_Nm(n, egr, vgt, r);
        m[i * nw] = mot[i];
      } else {
        m[i * nw + j] = r.M_e_Nm;
      }
    }
    if (run.log)
      run.log(fmt("torque map %5.0f rpm: motoring %7.1f N.m, at %g mg %7.1f N.m", n, mot[i], fuels.back(),
                  m[i * nw + nw - 1]));
  });
  TorqueMapResult out{Grid2D(speeds, fuels, m), mot, clamp, {}, {}};
  for (const auto& row : cut) out.plant_cuts.insert(out.plant_cuts.end(), row.begin(), row.end());
  for (const auto& c : not_rising)
    if (!c.empty()) out.clamp_lowered.push_back(c);
  return out;
}

}  // namespace dieselmpc::calibrate
