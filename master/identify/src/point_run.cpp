#include "dieselmpc/identify/point_run.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/identify/excitation.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::identify {

namespace {
long ratio(double a, double b, const char* what) {
  const double r = a / b;
  const long n = std::lround(r);
  if (n < 1 || std::abs(r - static_cast<double>(n)) > 1e-9 * r)
    throw std::invalid_argument(std::string(what) + " must be an integer multiple (got ratio " + std::to_string(r) + ")");
  return n;
}
}  // namespace

void validate(const ExcitationConfig& ex) {
  if (!(ex.ts_airpath_s > 0) || !(ex.settle_s >= 1.0) || !(ex.record_s > 0))
    throw std::invalid_argument("excitation: sample time > 0, settle >= 1 s and record > 0 required");
  ratio(ex.ts_emissions_s, ex.ts_airpath_s, "the EMPC sample time / airpath sample time");
  ratio(ex.clock_s, ex.ts_emissions_s, "the excitation clock / EMPC sample time");
  ratio(ex.settle_s, ex.ts_airpath_s, "the settling time / airpath sample time");
  ratio(ex.record_s, ex.ts_emissions_s, "the record length / EMPC sample time");
  if (!(ex.tipin_egr_pct > 0) || !(ex.tipin_vgt_pct > 0))
    throw std::invalid_argument("excitation: the tip-in holds' moves (--tipin-egr, --tipin-vgt) must be > 0");
  if (!ex.tipin_holds && (std::isfinite(ex.tipin_egr_pct) || std::isfinite(ex.tipin_vgt_pct)))
    throw std::invalid_argument("excitation: --tipin-egr / --tipin-vgt set how far the tip-in holds move, which only "
                                "--tipin-holds adds");
  if (!(ex.hold_s >= 0)) throw std::invalid_argument("excitation: the hold time must be >= 0");
  if (ex.hold_s > 0 && ex.hold_s < 2) throw std::invalid_argument("excitation: holds need >= 2 s (the settling check spans 1 s)");
  if (ex.hold_s > 0) ratio(ex.hold_s, ex.ts_airpath_s, "the hold time / airpath sample time");
  if (ex.hold_s > 0 && !(ex.hold_max_s >= ex.hold_s))
    throw std::invalid_argument("excitation: the longest hold (--hold-max) must be >= the hold time (--hold)");
  if (ex.hold_s > 0) ratio(ex.hold_max_s, ex.ts_airpath_s, "the longest hold / airpath sample time");
}

std::string describe(const OperatingPoint& op) {
  char b[160];
  std::snprintf(b, sizeof b, "point (%d, %d) N_e %g rpm, w_inj %g mg (EGR %.3g %%, VGT %.3g %% open)", op.i, op.j,
                op.N_e_rpm, op.w_inj_mg, op.u_egr_pct, op.u_vgt_pct);
  return b;
}

ExcitationSignals excitation_for(const OperatingPoint& op, const ExcitationConfig& ex, std::size_t n) {
  const int clock = static_cast<int>(ratio(ex.clock_s, ex.ts_airpath_s, "the excitation clock / airpath sample time"));
  ExcitationSignals s;
  s.u_egr = random_binary_sequence({op.u_egr_pct, ex.amp_egr_pct, ex.egr_min, ex.egr_max, clock}, n,
                                   point_seed(ex.seed, op.i, op.j, 0));
  s.u_vgt = random_binary_sequence({op.u_vgt_pct, ex.amp_vgt_pct, ex.vgt_min, ex.vgt_max, clock}, n,
                                   point_seed(ex.seed, op.i, op.j, 1));
  const double af = std::max(ex.amp_fuel_frac * op.w_inj_mg, ex.amp_fuel_min_mg);
  s.w_inj = random_binary_sequence({op.w_inj_mg, af, ex.fuel_min, ex.fuel_max, clock}, n,
                                   point_seed(ex.seed, op.i, op.j, 2));
  return s;
}

std::array<double, 6> hold_levels(const OperatingPoint& op, const ExcitationConfig& ex) {
  const double af = std::max(ex.amp_fuel_frac * op.w_inj_mg, ex.amp_fuel_min_mg);
  const auto [e_lo, e_hi] = rbs_levels({op.u_egr_pct, ex.amp_egr_pct, ex.egr_min, ex.egr_max, 1});
  const auto [v_lo, v_hi] = rbs_levels({op.u_vgt_pct, ex.amp_vgt_pct, ex.vgt_min, ex.vgt_max, 1});
  const auto [w_lo, w_hi] = rbs_levels({op.w_inj_mg, af, ex.fuel_min, ex.fuel_max, 1});
  return {e_hi, e_lo, v_hi, v_lo, w_hi, w_lo};
}

std::array<double, 3> hold_inputs(const OperatingPoint& op, const ExcitationConfig& ex, int seg) {
  std::array<double, 3> u = {op.u_egr_pct, op.u_vgt_pct, op.w_inj_mg};
  if (seg >= 0 && seg < 6) u[static_cast<std::size_t>(seg / 2)] = hold_levels(op, ex)[static_cast<std::size_t>(seg)];
  if (seg == 6) u[0] = std::max(ex.egr_min, std::min(op.u_egr_pct, op.u_egr_pct - ex.tipin_egr_pct));
  if (seg == 7) u[1] = std::min(ex.vgt_max, std::max(op.u_vgt_pct, op.u_vgt_pct + ex.tipin_vgt_pct));
  return u;
}

PointRecord run_point(const master::System& sys, const SystemConfig& cfg, const OperatingPoint& op,
                      const ExcitationConfig& ex) {
  const auto wall0 = std::chrono::steady_clock::now();
  try {
    validate(ex);
    const double h = ex.ts_airpath_s;
    const long n_settle = ratio(ex.settle_s, h, "settle");
    const long r = ratio(ex.ts_emissions_s, h, "EMPC sample time");
    const long n_air = std::lround(ex.record_s / h);  // samples with an input; z has n_air + 1
    const long n_em = n_air / r;
    // Inputs stay inside the plant's ranges, so the plant never clamps what the record says it got.
    if (op.u_egr_pct < ex.egr_min || op.u_egr_pct > ex.egr_max || op.u_vgt_pct < ex.vgt_min ||
        op.u_vgt_pct > ex.vgt_max || op.w_inj_mg < ex.fuel_min || op.w_inj_mg > ex.fuel_max)
      throw std::invalid_argument("baseline outside the admissible input ranges");
    auto sig = std::make_shared<ExcitationSignals>(excitation_for(op, ex, static_cast<std::size_t>(n_air)));
    // The six holds follow the record: the baseline with one input at a level, the others at the baseline. Each
    // lasts n_hold steps, longer if it has not settled by then (up to n_hold_max), so the inputs of a hold come
    // from the segment the run is in (hold_seg, advanced by sample() after the step that ended a segment).
    const long n_hold = ex.hold_s > 0 ? ratio(ex.hold_s, h, "hold") : 0;
    const long n_hold_max = ex.hold_s > 0 ? ratio(ex.hold_max_s, h, "longest hold") : 0;
    const std::array<double, 6> lv = hold_levels(op, ex);
    const int n_seg = n_hold > 0 ? (ex.tipin_holds ? 8 : 6) : 0;
    auto hold_seg = std::make_shared<int>(0);
    std::array<std::array<double, 3>, 8> hold_u;
    for (int seg = 0; seg < 8; ++seg) hold_u[static_cast<std::size_t>(seg)] = hold_inputs(op, ex, seg);
    auto hold_input = [hold_u, op, n_seg](int seg, int input) {  // input 0 EGR, 1 VGT, 2 fuel
      const double base[3] = {op.u_egr_pct, op.u_vgt_pct, op.w_inj_mg};
      return seg < n_seg ? hold_u[static_cast<std::size_t>(seg)][static_cast<std::size_t>(input)] : base[input];
    };
    const long n_total_max = n_air + n_seg * n_hold_max;

    master::ExecutionOptions o;
    o.start = 0.0;
    o.step = h;
    o.stop = static_cast<double>(n_settle + n_total_max) * h;  // the run ends after the last hold
    master::Execution exe(sys, o);
    const double t_rec = static_cast<double>(n_settle) * h;
    // Sample index of a communication time; the master evaluates inputs only at t_k = k h.
    auto pick = [sig, hold_seg, hold_input, t_rec, h, n_air](const std::vector<double>& v, double base, int input) {
      return [&v, sig, hold_seg, hold_input, base, t_rec, h, n_air, input](double t) {
        const long k = std::lround((t - t_rec) / h);
        if (k < 0) return base;
        if (k < n_air) return v[static_cast<std::size_t>(k)];
        return hold_input(*hold_seg, input);
      };
    };
    exe.set_input(signals::N_e, op.N_e_rpm);
    exe.set_input(signals::u_egr, std::function<double(double)>(pick(sig->u_egr, op.u_egr_pct, 0)));
    exe.set_input(signals::u_vgt, std::function<double(double)>(pick(sig->u_vgt, op.u_vgt_pct, 1)));
    exe.set_input(signals::w_inj, std::function<double(double)>(pick(sig->w_inj, op.w_inj_mg, 2)));
    const std::size_t ip = exe.add_signal(plant_signal(cfg, signals::p_im));
    const std::size_t ic = exe.add_signal(plant_signal(cfg, signals::chi_egr));
    const std::size_t in = exe.add_signal(emissions_signal(cfg, signals::NOx));
    const std::size_t is = exe.add_signal(emissions_signal(cfg, signals::soot));
    // What the plant applied (plant_applied_roles: fuel, EGR, VGT), where it says so.
    std::array<std::optional<std::size_t>, 3> applied;
    for (std::size_t a = 0; a < 3; ++a)
      if (const std::string name = applied_signal(sys, cfg, plant_applied_roles()[a]); !name.empty())
        applied[a] = exe.add_signal(name);

    const std::string lambda_name = applied_signal(sys, cfg, plant_lambda_role());
    const std::optional<std::size_t> il =
        lambda_name.empty() ? std::nullopt : std::optional<std::size_t>(exe.add_signal(lambda_name));

    PointRecord rec;
    auto& ap = rec.airpath;
    auto& em = rec.emissions;
    ap.z.resize(n_air + 1, 2);
    ap.v.resize(n_air, 2);
    ap.w.resize(n_air);
    em.x.resize(n_em + 1, 2);
    em.u.resize(n_em, 3);
    const long n_check = std::lround(1.0 / h);
    double p_check = 0, c_check = 0;
    std::array<Eigen::Vector2d, 8> z_hold, z_hold_check, x_hold;
    std::array<long, 8> hold_steps{};     // how long each hold lasted
    std::vector<Eigen::Vector2d> seg_z;  // (p_im, chi_egr) of the current hold, one per step
    auto settled = [&](const Eigen::Vector2d& now, const Eigen::Vector2d& before) {
      const Eigen::Vector2d d = (now - before).cwiseAbs();
      return d(0) <= ex.settle_tol_p_rel * std::abs(now(0)) && d(1) <= ex.settle_tol_chi_pct;
    };
    // Applied fuel: after the step to t_k the plant's output tells what it injected over [t_{k-1}, t_k).
    double w_base = op.w_inj_mg, fuel_dev_max = 0;
    long fuel_dev_n = 0;
    std::array<double, 8> w_hold{};
    std::vector<std::string> position_notes;
    auto check_positions = [&](double egr_cmd, double vgt_cmd, const std::string& where) {
      const double cmd[2] = {egr_cmd, vgt_cmd};
      static const char* name[] = {"EGR", "VGT"};
      for (int a = 0; a < 2; ++a) {
        if (!applied[a + 1]) continue;
        const double eff = exe.value(*applied[a + 1]);
        if (std::abs(eff - cmd[a]) > kAppliedPositionTol_pct) {
          char b[256];
          std::snprintf(b, sizeof b, "the plant's effective %s position settled at %.4g %% for the command %.4g %% (%s): "
                        "it clamps or limits the actuator there; the fit's input is the command", name[a], eff, cmd[a],
                        where.c_str());
          position_notes.push_back(b);
        }
      }
    };
    auto applied_fuel = [&](double commanded) {
      if (!applied[0]) return commanded;
      const double w = exe.value(*applied[0]);
      if (!std::isfinite(w)) throw std::runtime_error("non-finite applied fuel at t = " + std::to_string(exe.time()) + " s");
      if (w != commanded) {
        fuel_dev_max = std::max(fuel_dev_max, std::abs(w - commanded));
        ++fuel_dev_n;
      }
      return w;
    };

    exe.initialize();
    long k_total = 0;
    auto sample = [&]() {
      const double p = exe.value(ip), c = exe.value(ic), nox = exe.value(in), soot = exe.value(is);
      if (!std::isfinite(p) || !std::isfinite(c) || !std::isfinite(nox) || !std::isfinite(soot))
        throw std::runtime_error("non-finite output at t = " + std::to_string(exe.time()) + " s");
      if (k_total == n_settle - n_check) {
        p_check = p;
        c_check = c;
      }
      const long k = k_total - n_settle;
      if (k < 0) return;
      if (k >= 1 && k <= n_air) {  // the fuel applied over the previous sample
        const long kp = k - 1;
        ap.w(kp) = applied_fuel(sig->w_inj[kp]);
        if (kp % r == 0 && kp / r < n_em) em.u(kp / r, 2) = ap.w(kp);
      }
      if (k > n_air) {  // in the holds: the value at the end of each, and 1 s before it for the settling check
        const int seg = *hold_seg;
        if (seg >= n_seg) return;
        seg_z.emplace_back(p, c);
        const long in_seg = static_cast<long>(seg_z.size());
        if (in_seg < n_hold) return;
        const Eigen::Vector2d before = seg_z[static_cast<std::size_t>(in_seg - n_check - 1)];
        if (!settled(seg_z.back(), before) && in_seg < n_hold_max) return;  // not yet: the hold goes on
        z_hold_check[seg] = before;
        z_hold[seg] = seg_z.back();
        x_hold[seg] << nox, soot;
        hold_steps[seg] = in_seg;
        w_hold[seg] = applied_fuel(hold_input(seg, 2));
        check_positions(hold_input(seg, 0), hold_input(seg, 1),
                        "end of hold " + std::to_string(seg + 1) + " of " + std::to_string(n_seg));
        seg_z.clear();
        ++*hold_seg;
        return;
      }
      if (k == 0) {
        const double dp = std::abs(p - p_check), dc = std::abs(c - c_check);
        if (dp > ex.settle_tol_p_rel * std::abs(p) || dc > ex.settle_tol_chi_pct) {
          char b[256];
          std::snprintf(b, sizeof b,
                        "the plant did not settle at the baseline: over the last 1 s of the %g s settling p_im moved "
                        "%.4g kPa and chi_egr %.4g %% (lengthen --settle)",
                        ex.settle_s, dp, dc);
          throw std::runtime_error(b);
        }
        w_base = applied_fuel(op.w_inj_mg);
        check_positions(op.u_egr_pct, op.u_vgt_pct, "end of the settling");
        ap.z_ss << p, c;
        ap.v_ss << op.u_egr_pct, op.u_vgt_pct;
        ap.w_ss = w_base;
        em.x_ss << nox, soot;
        em.u_ss << p, c, w_base;
        if (il) em.lambda_ss = exe.value(*il);
      }
      ap.z.row(k) << p, c;
      if (k < n_air) ap.v.row(k) << sig->u_egr[k], sig->u_vgt[k];  // the fuel ap.w(k): after the next step
      if (k % r == 0 && k / r <= n_em) {
        const long m = k / r;
        em.x.row(m) << nox, soot;
        if (m < n_em) em.u.row(m) << p, c, sig->w_inj[k];  // its fuel column: replaced by the applied fuel
      }
    };
    sample();
    // step() performs a step and tells whether another one remains.
    for (bool more = true; more && !(k_total >= n_settle + n_air && *hold_seg >= n_seg);) {
      more = exe.step();
      ++k_total;
      sample();
    }
    exe.finish();
    if (k_total < n_settle + n_air || *hold_seg < n_seg)
      throw std::runtime_error("the run ended early at step " + std::to_string(k_total));
    if (n_hold > 0) {
      static const char* in_name[] = {"EGR", "VGT", "fuel"};
      // A hold that did not settle fails the point; one that needed longer than --hold gets a note.
      auto check_hold = [&](int seg) {
        char what[64];
        if (seg < 6) std::snprintf(what, sizeof what, "%s hold at %g", in_name[seg / 2], lv[seg]);
        else std::snprintf(what, sizeof what, "%s tip-in hold", seg == 6 ? "EGR-closed" : "VGT-open");
        const Eigen::Vector2d d = (z_hold[seg] - z_hold_check[seg]).cwiseAbs();
        char b[320];
        if (!settled(z_hold[seg], z_hold_check[seg])) {
          std::snprintf(b, sizeof b,
                        "the plant did not settle in the %s within %g s: over its last 1 s p_im moved "
                        "%.4g kPa and chi_egr %.4g %% (lengthen --hold-max)",
                        what, ex.hold_max_s, d(0), d(1));
          throw std::runtime_error(b);
        }
        if (hold_steps[seg] > n_hold) {
          std::snprintf(b, sizeof b, "the %s needed %g s to settle (--hold %g s)", what,
                        static_cast<double>(hold_steps[seg]) * h, ex.hold_s);
          rec.notes.push_back(b);
        }
      };
      Eigen::Matrix<double, 2, 3> G, dX, X_low;
      Eigen::Matrix3d dU;
      for (int c = 0; c < 3; ++c) {
        for (int seg = 2 * c; seg < 2 * c + 2; ++seg) check_hold(seg);
        // The fuel difference the plant injected (the commanded one unless it clamped or limited it).
        const double du = c == 2 ? w_hold[4] - w_hold[5] : lv[2 * c] - lv[2 * c + 1];
        if (du == 0) throw std::runtime_error("the plant injected the same fuel in both fuel holds (it clamps them)");
        G.col(c) = (z_hold[2 * c] - z_hold[2 * c + 1]) / du;
        dX.col(c) = x_hold[2 * c] - x_hold[2 * c + 1];
        X_low.col(c) = x_hold[2 * c + 1];
        dU.col(c) << z_hold[2 * c] - z_hold[2 * c + 1], c == 2 ? du : 0.0;
      }
      ap.G_ss = G;
      if (ex.tipin_holds) {
        // The emissions' EGR and VGT directions from the baseline to the tip-in holds (7: EGR closed, 8: VGT open),
        // settled like the others; the baseline (end of the settling) is the low end of each pair.
        for (int c = 0; c < 2; ++c) {
          const int seg = 6 + c;
          check_hold(seg);
          dX.col(c) = x_hold[seg] - em.x_ss;
          X_low.col(c) = em.x_ss;
          dU.col(c) << z_hold[seg] - ap.z_ss, w_hold[seg] - w_base;
        }
        em.hold_moves_equalized = true;
      }
      em.hold_dX = dX;
      em.hold_dU = dU;
      em.hold_X_low = X_low;
    }
    if (!applied[0])
      rec.notes.push_back("the plant has no output '" + mapped(cfg, kWinjUsed) +
                          "' (map it with --map w_inj_used=<name>): the record holds the fuel commands");
    if (fuel_dev_n > 0) {
      char b[256];
      std::snprintf(b, sizeof b, "the plant injected other fuel than commanded in %ld samples (by up to %.4g mg): "
                    "the record holds what it injected", fuel_dev_n, fuel_dev_max);
      rec.notes.push_back(b);
    }
    rec.notes.insert(rec.notes.end(), position_notes.begin(), position_notes.end());
    rec.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    return rec;
  } catch (const std::exception& e) {
    throw std::runtime_error(describe(op) + ": " + e.what());
  }
}

}  // namespace dieselmpc::identify
