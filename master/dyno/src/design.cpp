#include "dieselmpc/dyno/design.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace dieselmpc::dyno {

namespace {
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Uniform numbers for the program generator: splitmix64 stream, 53-bit mantissa.
class Uniform {
public:
  explicit Uniform(std::uint64_t seed) : s_(seed) {}
  double next() {
    s_ += 0x9e3779b97f4a7c15ULL;
    return static_cast<double>(mix64(s_ - 0x9e3779b97f4a7c15ULL) >> 11) * 0x1.0p-53;
  }
  double in(double a, double b) { return a + (b - a) * next(); }

private:
  std::uint64_t s_;
};

double radical_inverse(std::size_t i, unsigned base) {
  double f = 1.0, r = 0.0;
  while (i > 0) {
    f /= base;
    r += f * static_cast<double>(i % base);
    i /= base;
  }
  return r;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// The narrowest speed band of a program: a speed ramp draws targets at least 150 rpm from the current speed.
constexpr double kSpeedBandMin_rpm = 400;

// Move order: baseline, the four axial moves, the four diagonals ({EGR, VGT} multipliers of the steps).
constexpr int kMoves[9][2] = {{0, 0}, {1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {1, -1}, {-1, 1}, {-1, -1}};
constexpr const char* kMoveNames[9] = {"baseline", "EGR+",      "EGR-",      "VGT+",     "VGT-",
                                       "EGR+VGT+", "EGR+VGT-", "EGR-VGT+", "EGR-VGT-"};

// Level `k` in {-1, 0, +1} around `base`; a move that would leave [lo, hi] goes twice as far the other way,
// so a site at a travel end still gets three distinct levels.
double level(double base, int k, double step, double lo, double hi) {
  if (k == 0) return base;
  double u = base + k * step;
  if (u < lo || u > hi) u = base - 2.0 * k * step;
  return std::clamp(u, lo, hi);
}
}  // namespace

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  return mix64(mix64(seed ^ (stream * 0xd1b54a32d192ed03ULL)) + index);
}

const char* move_name(std::size_t move) { return move < 9 ? kMoveNames[move] : "?"; }

std::string SteadyPoint::label() const {
  return "point " + std::to_string(index) + " (site " + std::to_string(site) + ", " + move_name(move) +
         ": N_e " + fmt("%.0f", cmd.N_e_rpm) + " rpm, w_inj " + fmt("%.1f", cmd.w_inj_mg) + " mg, u_egr " +
         fmt("%.1f", cmd.u_egr_pct) + " %, u_vgt " + fmt("%.1f", cmd.u_vgt_pct) + " %)";
}

std::vector<SteadyPoint> steady_state_design(const Envelope& env, const SteadyDesignOptions& opt) {
  if (opt.points == 0) throw std::invalid_argument("steady-state design: --points must be at least 1");
  if (opt.moves_per_site == 0 || opt.moves_per_site > 9)
    throw std::invalid_argument("steady-state design: moves per site must be 1..9");
  if (!(opt.motoring_share >= 0 && opt.low_load_share >= 0 && opt.full_load_share >= 0 &&
        opt.motoring_share + opt.low_load_share + opt.full_load_share < 1))
    throw std::invalid_argument("steady-state design: need motoring, low-load and full-load shares >= 0 with a sum below 1");
  const std::size_t m = opt.moves_per_site;
  const std::size_t sites = (opt.points + m - 1) / m;
  struct Site {
    double N, r;
  };
  // Halton value h in [0, 1) -> load fraction r: a motoring plateau, the overrun band, the fuelled range,
  // a full-load plateau.
  const double h_m = opt.motoring_share, h_0 = opt.motoring_share + opt.low_load_share;
  const double h_1 = 1.0 - opt.full_load_share;
  auto load_of = [&](double h) {
    if (h < h_m) return -1.0;
    if (h < h_0) return -1.0 + (h - h_m) / (h_0 - h_m);
    return std::min(1.0, (h - h_0) / (h_1 - h_0));
  };
  std::vector<Site> s(sites);
  std::vector<Site> fixed;
  if (opt.idle_site) fixed.push_back({env.N_e_min_rpm, env.idle_load_fraction(env.N_e_min_rpm)});
  if (opt.low_speed_sites) {
    if (env.N_e_idle_rpm > env.N_e_min_rpm + 1 && env.N_e_idle_rpm < env.N_e_max_rpm)
      fixed.push_back({env.N_e_idle_rpm, env.idle_load_fraction(env.N_e_idle_rpm)});
    fixed.push_back({env.N_e_min_rpm, -1.0});  // motoring
    fixed.push_back({env.N_e_min_rpm, 1.0});   // full load
  }
  const std::size_t first_halton = std::min(fixed.size(), sites);
  for (std::size_t i = 0; i < first_halton; ++i) s[i] = fixed[i];
  for (std::size_t i = first_halton; i < sites; ++i) {
    // Halton points from index 1 (index 0 is the corner (0, 0)).
    const std::size_t k = i + 1 - first_halton;
    s[i].N = env.N_e_min_rpm + radical_inverse(k, 2) * (env.N_e_max_rpm - env.N_e_min_rpm);
    s[i].r = load_of(radical_inverse(k, 3));
  }
  std::stable_sort(s.begin(), s.end(), [](const Site& a, const Site& b) { return a.N != b.N ? a.N < b.N : a.r < b.r; });
  std::vector<SteadyPoint> pts;
  pts.reserve(opt.points);
  for (std::size_t i = 0; i < sites; ++i) {
    const double w = env.fuel_at(s[i].N, s[i].r);
    const double eb = env.clamp_egr(env.u_egr_base_pct(s[i].N, w));
    const double vb = env.clamp_vgt(env.u_vgt_base_pct(s[i].N, w));
    for (std::size_t k = 0; k < m && pts.size() < opt.points; ++k) {
      SteadyPoint p;
      p.index = pts.size() + 1;
      p.site = i + 1;
      p.move = k;
      p.load_fraction = s[i].r;
      p.u_egr_base_pct = eb;
      p.u_vgt_base_pct = vb;
      p.cmd = {s[i].N, w, level(eb, kMoves[k][0], opt.egr_step_pct, env.u_egr_min_pct, env.u_egr_max_pct),
               level(vb, kMoves[k][1], opt.vgt_step_pct, env.u_vgt_min_pct, env.u_vgt_max_pct)};
      pts.push_back(p);
    }
  }
  return pts;
}

// ------------------------------------------------------------------------------------------- transient
void TransientProgram::add(double t, double N, double r, double de, double dv) { knots_.push_back({t, N, r, de, dv}); }

TransientProgram::TransientProgram(const Envelope& env, const TransientOptions& opt) : env_(env), opt_(opt) {
  if (!(opt.duration_s > 0)) throw std::invalid_argument("transient program: duration must be positive");
  if (!(opt.hold_min_s > 0 && opt.hold_max_s >= opt.hold_min_s))
    throw std::invalid_argument("transient program: need 0 < hold_min_s <= hold_max_s");
  const double n_lo = opt.speed_min_rpm > 0 ? std::max(opt.speed_min_rpm, env.N_e_min_rpm) : env.N_e_min_rpm;
  const double n_hi = opt.speed_max_rpm > 0 ? std::min(opt.speed_max_rpm, env.N_e_max_rpm) : env.N_e_max_rpm;
  // A speed ramp goes at least 150 rpm away, from anywhere in the band (or from idle below it).
  if (!(n_hi - n_lo >= kSpeedBandMin_rpm))
    throw std::invalid_argument("transient program: the speed band " + fmt("%.0f", n_lo) + "-" + fmt("%.0f", n_hi) +
                                " rpm (inside the envelope's " + fmt("%.0f", env.N_e_min_rpm) + "-" +
                                fmt("%.0f", env.N_e_max_rpm) + " rpm) must be at least " +
                                fmt("%.0f", kSpeedBandMin_rpm) + " rpm wide");
  Uniform u(derive_seed(opt.seed, 0x7472616e73ULL));
  double N = u.in(n_lo + 0.2 * (n_hi - n_lo), n_lo + 0.6 * (n_hi - n_lo));
  double r = u.in(0.2, 0.5), de = 0, dv = 0;
  double t = 0;
  add(t, N, r, de, dv);
  events_.push_back({0.0, "start at " + fmt("%.0f", N) + " rpm, " + fmt("%.0f", 100 * r) + " % load, baseline actuators"});
  t = std::min(opt.initial_hold_s, opt.duration_s);
  add(t, N, r, de, dv);
  bool end_stop = false;  // the current move sends an actuator to an end stop (stepped, not ramped)
  // One actuator's new offset from the baseline: reset, kept, near the baseline, anywhere in the travel, or
  // to an end stop (an offset of a whole travel past it, so it stays there through load and speed changes).
  auto move = [&](double cur, double span, double lo, double hi, double base) {
    const double q = u.next();
    if (q < 0.25) return 0.0;
    if (q < 0.4) return cur;
    if (u.next() < opt.end_stop_share) {
      end_stop = true;
      return u.next() < 0.5 ? lo - (hi - lo) - base : hi + (hi - lo) - base;
    }
    if (u.next() < opt.wide_move_share) return u.in(lo, hi) - base;  // as an offset, kept through load changes
    return u.in(-span, span);
  };
  while (t < opt.duration_s) {
    const double non_actuator = opt.tip_in_share + opt.tip_out_share + opt.speed_ramp_share + opt.idle_share;
    const double pick = opt.actuator_moves ? u.next() : u.next() * non_actuator;
    std::string what;
    double ramp = 0;
    // Load steps are fractions of the room left (up to full load, down to zero load), with a quarter of the
    // tip-ins to full load and a third of the tip-outs to overrun: the program's time spreads over the load
    // range like the steady-state sites' (a fixed step would pile the time up at full load).
    bool coupled = false;  // the actuators follow this load step (coupled_step_share)
    if (pick < opt.tip_in_share) {  // tip-in (from overrun or part load)
      const double r0 = std::max(r, 0.0);
      const double to = u.next() < 0.25 ? 1.0 : r0 + u.in(0.25, 0.8) * (1.0 - r0);
      ramp = u.in(0.1, 1.0);
      what = "tip-in to " + fmt("%.0f", 100 * to) + " % load in " + fmt("%.2f", ramp) + " s";
      r = to;
      coupled = opt.actuator_moves && opt.coupled_step_share > 0 && u.next() < opt.coupled_step_share;
    } else if (pick < opt.tip_in_share + opt.tip_out_share) {  // tip-out, a third of them to overrun (no fuel)
      const double to = u.next() < 0.33 ? -1.0 : std::max(r, 0.0) * (1.0 - u.in(0.25, 0.8));
      ramp = u.in(0.1, 1.0);
      what = (to < 0 ? std::string("tip-out to overrun") : "tip-out to " + fmt("%.0f", 100 * to) + " % load") +
             " in " + fmt("%.2f", ramp) + " s";
      r = to;
      coupled = opt.actuator_moves && opt.coupled_step_share > 0 && u.next() < opt.coupled_step_share;
    } else if (pick < opt.tip_in_share + opt.tip_out_share + opt.speed_ramp_share + opt.idle_share &&
               pick >= opt.tip_in_share + opt.tip_out_share + opt.speed_ramp_share) {  // to idle, actuators moved there
      const double n_top = std::clamp(env.N_e_idle_rpm, env.N_e_min_rpm, env.N_e_max_rpm);
      const double to = u.in(env.N_e_min_rpm, n_top);
      const double rate = u.in(50, 300);
      ramp = std::max(std::fabs(to - N) / rate, u.in(0.1, 1.0));
      N = to;
      r = env.idle_load_fraction(N);
      de = move(de, opt.egr_offset_max_pct, env.u_egr_min_pct, env.u_egr_max_pct, env.u_egr_base_pct(N, env.fuel_at(N, r)));
      dv = move(dv, opt.vgt_offset_max_pct, env.u_vgt_min_pct, env.u_vgt_max_pct, env.u_vgt_base_pct(N, env.fuel_at(N, r)));
      what = "to idle at " + fmt("%.0f", N) + " rpm in " + fmt("%.2f", ramp) + " s, actuators EGR " + fmt("%+.1f", de) +
             " / VGT " + fmt("%+.1f", dv) + " %-points from the baseline";
    } else if (pick < opt.tip_in_share + opt.tip_out_share + opt.speed_ramp_share) {  // speed ramp at a dyno rate, load kept or changed on the way
      double to = N;
      if (u.next() < opt.top_speed_share && n_hi - N >= 150) to = n_hi;
      while (std::fabs(to - N) < 150) to = u.in(n_lo, n_hi);
      const double rate = u.in(50, 300);
      ramp = std::fabs(to - N) / rate;
      if (u.next() < 0.5) r = u.in(0.05, 0.9);
      what = "speed ramp to " + fmt("%.0f", to) + " rpm at " + fmt("%.0f", rate) + " rpm/s, load " +
             fmt("%.0f", 100 * std::max(r, 0.0)) + " %";
      N = to;
    } else {  // actuator move: each kept, reset to the baseline, moved near it or anywhere in the travel
      const double fuel = env.fuel_at(N, r);
      end_stop = false;
      de = move(de, opt.egr_offset_max_pct, env.u_egr_min_pct, env.u_egr_max_pct, env.u_egr_base_pct(N, fuel));
      dv = move(dv, opt.vgt_offset_max_pct, env.u_vgt_min_pct, env.u_vgt_max_pct, env.u_vgt_base_pct(N, fuel));
      ramp = end_stop ? u.in(0.01, 0.05) : u.in(0.05, 0.5);
      what = "actuator move to EGR " + fmt("%+.1f", de) + " / VGT " + fmt("%+.1f", dv) + " %-points from the baseline" +
             (end_stop ? " (end stop, step)" : "");
    }
    // A coupled step moves the actuators `delay` s after the load step starts, over `move_s` (knots at every
    // break of the piecewise-linear channels, so each channel stays exactly linear between them).
    double delay = -1, move_s = 0;
    const double de0 = de, dv0 = dv;
    if (coupled) {
      // Towards the side of the travel an airpath controller takes on this load step (TransientOptions).
      const bool tip_in = pick < opt.tip_in_share;
      const double fuel = env.fuel_at(N, r);
      auto toward = [&](bool to_low, double lo, double hi, double base) {
        const double q = u.next(), span = hi - lo;
        if (q < 0.5) return to_low ? lo - span - base : hi + span - base;  // end stop, kept through what follows
        if (q < 0.75) return (to_low ? u.in(lo, lo + 0.3 * span) : u.in(hi - 0.3 * span, hi)) - base;
        return u.in(lo, hi) - base;
      };
      de = toward(tip_in, env.u_egr_min_pct, env.u_egr_max_pct, env.u_egr_base_pct(N, fuel));
      dv = toward(true, env.u_vgt_min_pct, env.u_vgt_max_pct, env.u_vgt_base_pct(N, fuel));
      // A controller answers the load step after its boost error has built up and its actuators take time:
      // the closed loop's VGT closes 0.5-1.5 s after a tip-in's fuel, while the fuel is already up and the
      // boost not (the boost-deficit states), so the actuators follow with a delay and a ramp of their own.
      delay = u.in(opt.coupled_delay_min_s, opt.coupled_delay_max_s);
      move_s = u.in(opt.coupled_move_min_s, opt.coupled_move_max_s);
      what += ", actuators moved " + fmt("%.2f", delay) + " s after it in " + fmt("%.2f", move_s) + " s to EGR " +
              fmt("%+.1f", de) + " / VGT " + fmt("%+.1f", dv) + " %-points from the baseline";
    }
    const double hold = u.in(opt.hold_min_s, opt.hold_max_s);
    if (t >= opt.duration_s) break;
    events_.push_back({t, what});
    if (coupled) {
      const Knot k0 = knots_.back();
      auto at = [&](double dt) {  // every channel at t + dt
        const double fl = std::clamp(dt / ramp, 0.0, 1.0);
        const double fa = std::clamp((dt - delay) / move_s, 0.0, 1.0);
        add(t + dt, k0.N + fl * (N - k0.N), k0.r + fl * (r - k0.r), de0 + fa * (de - de0), dv0 + fa * (dv - dv0));
      };
      std::vector<double> breaks{delay, delay + move_s, ramp};
      std::sort(breaks.begin(), breaks.end());
      for (double b : breaks)
        if (b > 0) at(b);
      const double end = std::max(ramp, delay + move_s);
      t += end + hold;
      add(t, N, r, de, dv);
      continue;
    }
    add(t + ramp, N, r, de, dv);
    t += ramp + hold;
    add(t, N, r, de, dv);
  }
}

Command TransientProgram::command(double t) const {
  std::size_t i = 1;
  while (i + 1 < knots_.size() && knots_[i].t < t) ++i;
  const Knot& a = knots_[i - 1];
  const Knot& b = knots_[i];
  const double f = b.t > a.t ? std::clamp((t - a.t) / (b.t - a.t), 0.0, 1.0) : 1.0;
  auto lerp = [f](double x, double y) { return x + f * (y - x); };
  const double N = lerp(a.N, b.N), r = lerp(a.r, b.r);
  Command c;
  c.N_e_rpm = N;
  c.w_inj_mg = env_.fuel_at(N, r);  // load below 0 is overrun, down to motoring at -1
  c.u_egr_pct = env_.clamp_egr(env_.u_egr_base_pct(N, c.w_inj_mg) + lerp(a.d_egr, b.d_egr));
  c.u_vgt_pct = env_.clamp_vgt(env_.u_vgt_base_pct(N, c.w_inj_mg) + lerp(a.d_vgt, b.d_vgt));
  return c;
}

const TransientEvent& TransientProgram::event_at(double t) const {
  std::size_t i = 0;
  while (i + 1 < events_.size() && events_[i + 1].t_s <= t) ++i;
  return events_[i];
}

}  // namespace dieselmpc::dyno
