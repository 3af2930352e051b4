#include "dieselmpc/kpi/kpi.hpp"
#include "dieselmpc/kpi/idle.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::kpi {

namespace {

void check(const Signal& s) {
  if (s.t.size() != s.v.size())
    throw std::invalid_argument(s.name + ": " + std::to_string(s.t.size()) + " times but " +
                                std::to_string(s.v.size()) + " values");
  if (s.t.empty()) throw std::invalid_argument(s.name + ": no samples");
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    if (!std::isfinite(s.t[i])) throw std::invalid_argument(s.name + ": time of sample " + std::to_string(i) + " is not finite");
    if (!std::isfinite(s.v[i]))
      throw std::invalid_argument(s.name + ": sample " + std::to_string(i) + " (t = " + text::general(s.t[i]) + " s) is not finite");
    if (i > 0 && s.t[i] < s.t[i - 1])
      throw std::invalid_argument(s.name + ": time goes back at sample " + std::to_string(i) + " (" + text::general(s.t[i]) +
                                  " s after " + text::general(s.t[i - 1]) + " s)");
  }
}

void check_window(const Window& w) {
  if (std::isnan(w.t_begin) || std::isnan(w.t_end) || w.t_end < w.t_begin)
    throw std::invalid_argument("KPI window [" + text::general(w.t_begin) + ", " + text::general(w.t_end) + "] s is empty or NaN");
}

// Calls f(i, lo, hi, v_lo, v_hi) for every interval [t_i, t_i+1] of positive length, clipped to the window,
// with the values linearly interpolated at the clipped ends.
template <class F>
void for_each_segment(const Signal& s, const Window& w, F f) {
  for (std::size_t i = 0; i + 1 < s.t.size(); ++i) {
    const double t0 = s.t[i], t1 = s.t[i + 1];
    if (!(t1 > t0)) continue;
    const double lo = std::max(t0, w.t_begin), hi = std::min(t1, w.t_end);
    if (!(hi > lo)) continue;
    const double slope = (s.v[i + 1] - s.v[i]) / (t1 - t0);
    const double v_lo = lo == t0 ? s.v[i] : s.v[i] + slope * (lo - t0);
    const double v_hi = hi == t1 ? s.v[i + 1] : s.v[i] + slope * (hi - t0);
    f(i, lo, hi, v_lo, v_hi);
  }
}

double covered(const Signal& s, const Window& w) {
  double d = 0;
  for_each_segment(s, w, [&](std::size_t, double lo, double hi, double, double) { d += hi - lo; });
  return d;
}

double require_covered(const Signal& s, const Window& w) {
  double d = covered(s, w);
  if (!(d > 0))
    throw std::invalid_argument(s.name + ": no samples span the window [" + text::general(w.t_begin) + ", " + text::general(w.t_end) +
                                "] s (samples " + text::general(s.t.front()) + ".." + text::general(s.t.back()) + " s)");
  return d;
}

}  // namespace

double covered_duration(const Signal& s, Window w) {
  check(s);
  check_window(w);
  return covered(s, w);
}

double integral(const Signal& s, Window w) {
  check(s);
  check_window(w);
  require_covered(s, w);
  double a = 0;
  for_each_segment(s, w, [&](std::size_t, double lo, double hi, double v0, double v1) { a += 0.5 * (hi - lo) * (v0 + v1); });
  return a;
}

double time_average(const Signal& s, Window w) {
  check(s);
  check_window(w);
  const double d = require_covered(s, w);
  return integral(s, w) / d;
}

Peak peak(const Signal& s, Window w) {
  check(s);
  check_window(w);
  require_covered(s, w);
  Peak p{-std::numeric_limits<double>::infinity(), 0};
  for_each_segment(s, w, [&](std::size_t, double lo, double hi, double v0, double v1) {
    if (v0 > p.value) p = {v0, lo};
    if (v1 > p.value) p = {v1, hi};
  });
  return p;
}

Peak trough(const Signal& s, Window w) {
  check(s);
  check_window(w);
  require_covered(s, w);
  Peak p{std::numeric_limits<double>::infinity(), 0};
  for_each_segment(s, w, [&](std::size_t, double lo, double hi, double v0, double v1) {
    if (v0 < p.value) p = {v0, lo};
    if (v1 < p.value) p = {v1, hi};
  });
  return p;
}

double time_above(const Signal& s, double thr, Window w) {
  check(s);
  check_window(w);
  require_covered(s, w);
  double d = 0;
  for_each_segment(s, w, [&](std::size_t, double lo, double hi, double v0, double v1) {
    const bool a0 = v0 > thr, a1 = v1 > thr;
    if (a0 && a1) {
      d += hi - lo;
    } else if (a0 != a1) {
      const double x = (thr - v0) / (v1 - v0) * (hi - lo);  // crossing, from lo
      d += a0 ? x : (hi - lo) - x;
    }
  });
  return d;
}

double percent_change(double value, double baseline) {
  if (baseline == 0.0 || !std::isfinite(baseline) || !std::isfinite(value))
    throw std::invalid_argument("percent change against a baseline of " + text::general(baseline) + " (value " + text::general(value) + ")");
  return 100.0 * (value - baseline) / std::abs(baseline);
}

EmissionsKpi emissions_kpi(std::span<const double> t, std::span<const double> nox, std::span<const double> soot,
                           const EmissionsOptions& o) {
  const Signal N{t, nox, "NOx"}, S{t, soot, "soot"};
  EmissionsKpi k;
  k.cumulative_NOx_ppm_s = integral(N, o.window);
  const Peak pn = peak(N, o.window);
  k.peak_NOx_ppm = pn.value;
  k.t_peak_NOx_s = pn.t_s;
  k.average_soot_pct = time_average(S, o.window);
  const Peak ps = peak(S, o.window);
  k.peak_soot_pct = ps.value;
  k.t_peak_soot_s = ps.t_s;
  k.soot_violation_s = std::isfinite(o.soot_max_pct) ? time_above(S, o.soot_max_pct, o.window) : 0.0;
  k.duration_s = covered(N, o.window);
  return k;
}

EmissionsChange change_against(const EmissionsKpi& run, const EmissionsKpi& base) {
  return {percent_change(run.cumulative_NOx_ppm_s, base.cumulative_NOx_ppm_s),
          percent_change(run.peak_NOx_ppm, base.peak_NOx_ppm),
          percent_change(run.average_soot_pct, base.average_soot_pct),
          percent_change(run.peak_soot_pct, base.peak_soot_pct)};
}

std::vector<bool> steady_state_mask(std::span<const double> t, std::span<const double> target, double band,
                                    double min_s) {
  check({t, target, "target"});
  if (!(band >= 0) || !(min_s >= 0) || !std::isfinite(min_s))
    throw std::invalid_argument("steady state: band and duration must be >= 0 and finite");
  const std::size_t n = t.size();
  std::vector<bool> mask(n, false);
  std::deque<std::size_t> mx, mn;  // indices of samples in [start, t_k], values monotone
  std::size_t lo = 0;              // first sample with t >= start
  for (std::size_t k = 0; k < n; ++k) {
    while (!mx.empty() && target[mx.back()] <= target[k]) mx.pop_back();
    mx.push_back(k);
    while (!mn.empty() && target[mn.back()] >= target[k]) mn.pop_back();
    mn.push_back(k);
    const double start = t[k] - min_s;
    if (start < t[0]) continue;  // not enough history to know
    while (t[lo] < start) ++lo;
    while (mx.front() < lo) mx.pop_front();
    while (mn.front() < lo) mn.pop_front();
    double hi_v = target[mx.front()], lo_v = target[mn.front()];
    if (t[lo] > start) {  // the target at `start`, between samples lo-1 and lo
      const double w = (start - t[lo - 1]) / (t[lo] - t[lo - 1]);
      const double v = target[lo - 1] + w * (target[lo] - target[lo - 1]);
      hi_v = std::max(hi_v, v);
      lo_v = std::min(lo_v, v);
    }
    mask[k] = hi_v - lo_v <= band;
  }
  return mask;
}

TrackingKpi tracking_kpi(std::span<const double> t, std::span<const double> target, std::span<const double> actual,
                         const TrackingOptions& o) {
  check({t, target, "target"});
  check({t, actual, "actual"});
  check_window(o.window);
  std::vector<double> e(t.size()), e2(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    e[i] = actual[i] - target[i];
    e2[i] = e[i] * e[i];
  }
  const Signal E{t, e, "tracking error"}, E2{t, e2, "tracking error^2"};
  TrackingKpi k;
  k.duration_s = require_covered(E, o.window);
  k.rms = std::sqrt(integral(E2, o.window) / k.duration_s);
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= o.window.t_begin && t[i] <= o.window.t_end) k.max_abs = std::max(k.max_abs, std::abs(e[i]));
  const auto mask = steady_state_mask(t, target, o.steady_band, o.steady_min_s);
  double sum_e = 0, sum_e2 = 0, T = 0;
  for_each_segment(E, o.window, [&](std::size_t i, double lo, double hi, double v0, double v1) {
    if (!(mask[i] && mask[i + 1])) return;
    T += hi - lo;
    sum_e += 0.5 * (hi - lo) * (v0 + v1);
  });
  for_each_segment(E2, o.window, [&](std::size_t i, double lo, double hi, double v0, double v1) {
    if (mask[i] && mask[i + 1]) sum_e2 += 0.5 * (hi - lo) * (v0 + v1);
  });
  k.steady_time_s = T;
  if (T > 0) {
    k.steady_rms = std::sqrt(sum_e2 / T);
    k.steady_mean = sum_e / T;
  }
  return k;
}

DriveKpi drive_kpi(std::span<const double> t, std::span<const double> M_req, std::span<const double> M_del,
                   std::span<const double> active, Window w) {
  check({t, M_req, "requested torque"});
  check({t, M_del, "delivered torque"});
  check_window(w);
  std::vector<double> e2(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) e2[i] = (M_req[i] - M_del[i]) * (M_req[i] - M_del[i]);
  const Signal E2{t, e2, "torque deficit^2"};
  DriveKpi k;
  k.duration_s = require_covered(E2, w);
  k.torque_deficit_rms_Nm = std::sqrt(integral(E2, w) / k.duration_s);
  if (!active.empty()) k.smoke_limiter_active_s = time_above({t, active, "smoke limiter active"}, 0.5, w);
  return k;
}

EmissionsKpi emissions_kpi(const csv::Table& r, const std::string& tc, const std::string& nc, const std::string& sc,
                           const EmissionsOptions& o) {
  return emissions_kpi(r.column(tc), r.column(nc), r.column(sc), o);
}

TrackingKpi tracking_kpi(const csv::Table& r, const std::string& tc, const std::string& target, const std::string& actual,
                         const TrackingOptions& o) {
  return tracking_kpi(r.column(tc), r.column(target), r.column(actual), o);
}

IdleOscillationKpi idle_oscillation(std::span<const double> t, std::span<const double> N_e, std::span<const double> u,
                                    const IdleOscillationOptions& o) {
  check({t, N_e, "engine speed"});
  check({t, u, "actuator command"});
  check_window(o.window);
  if (!(o.idle_speed_quantile >= 0 && o.idle_speed_quantile < 0.5))
    throw std::invalid_argument("idle oscillation: idle_speed_quantile must be in [0, 0.5), not " +
                                std::to_string(o.idle_speed_quantile));
  auto in_window = [&](std::size_t i) { return t[i] >= o.window.t_begin && t[i] <= o.window.t_end; };
  std::vector<double> speeds;
  std::size_t first = t.size(), last = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (in_window(i)) speeds.push_back(N_e[i]), first = std::min(first, i), last = i;
  if (first == t.size()) throw std::invalid_argument("idle oscillation: no samples in the window");
  // The idle speed: a low quantile of the window's speeds, not their least value, so that a short dip below idle
  // (the FTP's 571 rpm for a fraction of a second) does not move the idle band away from the cycle's idle.
  const auto rank = speeds.begin() + static_cast<std::ptrdiff_t>(o.idle_speed_quantile * static_cast<double>(speeds.size() - 1));
  std::nth_element(speeds.begin(), rank, speeds.end());
  const double n_idle = *rank;
  IdleOscillationKpi r;
  long oscillating = 0, samples = 0;
  auto phase_done = [&](std::size_t begin, std::size_t end) {  // [begin, end) of consecutive idle samples
    if (end - begin < o.min_phase_samples) return;
    begin += std::min(o.skip_samples, end - begin);
    samples += static_cast<long>(end - begin);
    int run = 0;
    for (std::size_t k = begin; k + 2 < end; ++k) {
      const double d0 = u[k + 1] - u[k], d1 = u[k + 2] - u[k + 1];
      if (d0 * d1 < 0 && std::abs(d0) > o.min_move && std::abs(d1) > o.min_move) {
        ++run;
        continue;
      }
      if (run >= o.min_reversals) oscillating += run;
      run = 0;
    }
    if (run >= o.min_reversals) oscillating += run;
  };
  std::size_t begin = 0;
  bool inside = false;
  for (std::size_t i = first; i <= last; ++i) {
    const bool idle = in_window(i) && std::abs(N_e[i] - n_idle) <= o.idle_band_rpm;
    if (idle && !inside) begin = i, inside = true;
    if (!idle && inside) phase_done(begin, i), inside = false;
  }
  if (inside) phase_done(begin, last + 1);
  const double dt = last > first ? (t[last] - t[first]) / static_cast<double>(last - first) : 0.0;
  r.idle_s = static_cast<double>(samples) * dt;
  r.oscillating_pct = samples ? 100.0 * static_cast<double>(oscillating) / static_cast<double>(samples) : 0.0;
  return r;
}

}  // namespace dieselmpc::kpi
