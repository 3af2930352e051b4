#include "dieselmpc/cycles/characteristic_speeds.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace dieselmpc::cycles {

void validate(const EngineCurves& e) {
  if (!e.M_max_Nm) throw std::invalid_argument("engine curves: no full-load torque curve");
  if (!e.M_motoring_Nm) throw std::invalid_argument("engine curves: no motoring torque curve");
  if (!(std::isfinite(e.n_min_rpm) && std::isfinite(e.n_max_rpm) && e.n_min_rpm > 0 && e.n_max_rpm > e.n_min_rpm))
    throw std::invalid_argument("engine curves: speed range [" + std::to_string(e.n_min_rpm) + ", " +
                                std::to_string(e.n_max_rpm) + "] rpm is empty or not positive");
  if (!(e.n_idle_rpm >= e.n_min_rpm && e.n_idle_rpm < e.n_max_rpm))
    throw std::invalid_argument("engine curves: idle speed " + std::to_string(e.n_idle_rpm) +
                                " rpm outside the speed range");
}

void validate(const FuelMap& m) {
  if (!m.fuel_for_torque_mg) throw std::invalid_argument("fuel map: no torque -> fuel function");
  if (!m.torque_Nm) throw std::invalid_argument("fuel map: no fuel -> torque function");
}

namespace {

// The full-load power sampled on an even grid over the engine's range.
struct Sampled {
  std::vector<double> n, P;  // rpm, kW
};

Sampled sample(const EngineCurves& e, double grid_rpm) {
  validate(e);
  if (!(grid_rpm > 0)) throw std::invalid_argument("characteristic speeds: grid step must be positive");
  auto cells = static_cast<std::size_t>(std::ceil((e.n_max_rpm - e.n_min_rpm) / grid_rpm - 1e-9));
  if (cells < 2) cells = 2;
  Sampled s;
  s.n.resize(cells + 1);
  s.P.resize(cells + 1);
  for (std::size_t i = 0; i <= cells; ++i) {
    double n = i == cells ? e.n_max_rpm : e.n_min_rpm + (e.n_max_rpm - e.n_min_rpm) * double(i) / double(cells);
    double M = e.M_max_Nm(n);
    if (!std::isfinite(M))
      throw std::runtime_error("full-load curve: torque at " + std::to_string(n) + " rpm is not finite");
    s.n[i] = n;
    s.P[i] = power_kW(M, n);
  }
  return s;
}

template <class F>
double bisect(F f, double a, double b) {
  double fa = f(a);
  for (int it = 0; it < 200 && b - a > 1e-9; ++it) {
    double m = 0.5 * (a + b);
    double fm = f(m);
    if ((fm >= 0) == (fa >= 0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

// Golden-section refinement of a maximum bracketed by [a, b].
template <class F>
double golden_max(F f, double a, double b) {
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double c = b - g * (b - a), d = a + g * (b - a);
  double fc = f(c), fd = f(d);
  for (int it = 0; it < 200 && b - a > 1e-9; ++it) {
    if (fc >= fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = f(d);
    }
  }
  return 0.5 * (a + b);
}

PowerPeak peak(const EngineCurves& e, const Sampled& s) {
  std::size_t k = 0;
  for (std::size_t i = 1; i < s.n.size(); ++i)
    if (s.P[i] > s.P[k]) k = i;
  auto P = [&](double n) { return power_kW(e.M_max_Nm(n), n); };
  double a = s.n[k == 0 ? 0 : k - 1], b = s.n[k + 1 < s.n.size() ? k + 1 : k];
  double n = golden_max(P, a, b);
  // A kink exactly on the grid is already the maximum; keep whichever is higher.
  if (P(s.n[k]) >= P(n)) n = s.n[k];
  if (!(P(n) > 0)) throw std::runtime_error("full-load curve: maximum power is not positive");
  return {n, P(n)};
}

// Lowest (from_low) or highest speed where g(n) = level, g sampled as gs; sets at_edge when g is
// above the level at that end of the range (the edge is returned then, as the calibration does).
template <class G>
double crossing(G g, const std::vector<double>& n, const std::vector<double>& gs, double level, bool from_low,
                bool& at_edge, const char* what) {
  at_edge = false;
  const std::size_t N = n.size();
  if (from_low) {
    if (gs[0] >= level) {
      at_edge = true;
      return n[0];
    }
    for (std::size_t i = 1; i < N; ++i)
      if (gs[i] >= level) return bisect([&](double x) { return g(x) - level; }, n[i - 1], n[i]);
  } else {
    if (gs[N - 1] >= level) {
      at_edge = true;
      return n[N - 1];
    }
    for (std::size_t i = N - 1; i-- > 0;)
      if (gs[i] >= level) return bisect([&](double x) { return g(x) - level; }, n[i], n[i + 1]);
  }
  throw std::runtime_error(std::string("full-load curve: ") + what + " never reached in the speed range");
}

}  // namespace

double power_kW(double M_Nm, double n_rpm) { return M_Nm * n_rpm * std::numbers::pi / 30.0 / 1000.0; }

PowerPeak power_peak(const EngineCurves& engine, double grid_rpm) {
  return peak(engine, sample(engine, grid_rpm));
}

double whtc_reference_speed_rpm(double pct, double n_idle, double n_lo, double n_pref, double n_hi) {
  return pct / 100.0 * (0.45 * n_lo + 0.45 * n_pref + 0.10 * n_hi - n_idle) * 2.0327 + n_idle;
}

double ftp_reference_speed_rpm(double pct, double f_ntest, double f_nidle) {
  return pct / 100.0 * (f_ntest - f_nidle) + f_nidle;
}

double WhtcSpeeds::reference_speed_rpm(double pct) const {
  return whtc_reference_speed_rpm(pct, n_idle_rpm, n_lo_rpm, n_pref_rpm, n_hi_rpm);
}

double FtpSpeeds::reference_speed_rpm(double pct) const {
  return ftp_reference_speed_rpm(pct, f_ntest_rpm, f_nidle_rpm);
}

WhtcSpeeds whtc_speeds(const EngineCurves& e, double grid_rpm) {
  Sampled s = sample(e, grid_rpm);
  PowerPeak pk = peak(e, s);
  auto P = [&](double n) { return power_kW(e.M_max_Nm(n), n); };
  WhtcSpeeds w{};
  w.n_idle_rpm = e.n_idle_rpm;
  w.P_max_kW = pk.P_max_kW;
  w.n_Pmax_rpm = pk.n_Pmax_rpm;
  w.n_lo_rpm = crossing(P, s.n, s.P, 0.55 * pk.P_max_kW, true, w.n_lo_at_range_end, "55 % of P_max");
  w.n_hi_rpm = crossing(P, s.n, s.P, 0.70 * pk.P_max_kW, false, w.n_hi_at_range_end, "70 % of P_max");
  w.n_95h_rpm = crossing(P, s.n, s.P, 0.95 * pk.P_max_kW, false, w.n_95h_at_range_end, "95 % of P_max");
  if (!(w.n_95h_rpm > w.n_idle_rpm))
    throw std::runtime_error("full-load curve: n_95h (" + std::to_string(w.n_95h_rpm) + " rpm) is not above n_idle");

  // Area under M_max from n_idle to n_95h on a grid through both ends, then the 51 % point solved in its
  // cell with M linear across the cell: A(x) = A_i + M_i x + (M_i1 - M_i) x^2 / (2 h).
  auto cells = static_cast<std::size_t>(std::ceil((w.n_95h_rpm - w.n_idle_rpm) / grid_rpm - 1e-9));
  if (cells < 2) cells = 2;
  const double h = (w.n_95h_rpm - w.n_idle_rpm) / double(cells);
  std::vector<double> M(cells + 1), A(cells + 1, 0.0);
  for (std::size_t i = 0; i <= cells; ++i) M[i] = e.M_max_Nm(i == cells ? w.n_95h_rpm : w.n_idle_rpm + h * double(i));
  for (std::size_t i = 1; i <= cells; ++i) A[i] = A[i - 1] + 0.5 * h * (M[i - 1] + M[i]);
  w.area_idle_95h_Nm_rpm = A[cells];
  const double target = 0.51 * A[cells];
  std::size_t i = 0;
  while (i + 1 < cells && A[i + 1] < target) ++i;
  const double r = target - A[i], a = (M[i + 1] - M[i]) / (2.0 * h), b = M[i];
  double x;
  if (std::abs(a) < 1e-14 * std::max(1.0, std::abs(b))) {
    x = r / b;
  } else {
    // Root of a x^2 + b x - r = 0 in [0, h], in the form that does not cancel.
    const double disc = std::sqrt(std::max(0.0, b * b + 4.0 * a * r));
    x = 2.0 * r / (b + disc);
  }
  w.n_pref_rpm = w.n_idle_rpm + h * double(i) + std::clamp(x, 0.0, h);
  return w;
}

FtpSpeeds ftp_speeds(const EngineCurves& e, double grid_rpm) {
  Sampled s = sample(e, grid_rpm);
  PowerPeak pk = peak(e, s);
  auto S = [&](double n) {
    double a = n / pk.n_Pmax_rpm, b = power_kW(e.M_max_Nm(n), n) / pk.P_max_kW;
    return a * a + b * b;
  };
  std::vector<double> Ss(s.n.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < s.n.size(); ++i) {
    Ss[i] = S(s.n[i]);
    if (Ss[i] > Ss[k]) k = i;
  }
  double n_max = golden_max(S, s.n[k == 0 ? 0 : k - 1], s.n[k + 1 < s.n.size() ? k + 1 : k]);
  if (S(s.n[k]) >= S(n_max)) n_max = s.n[k];
  FtpSpeeds f{};
  f.f_nidle_rpm = e.n_idle_rpm;
  f.P_max_kW = pk.P_max_kW;
  f.n_Pmax_rpm = pk.n_Pmax_rpm;
  f.sum_max = S(n_max);
  f.n_sum_max_rpm = n_max;
  const double level = 0.98 * f.sum_max;
  f.f_nlow98_rpm = crossing(S, s.n, Ss, level, true, f.low98_at_range_end, "98 % of max(n^2 + P^2)");
  f.f_nhigh98_rpm = crossing(S, s.n, Ss, level, false, f.high98_at_range_end, "98 % of max(n^2 + P^2)");
  f.f_ntest_rpm = 0.5 * (f.f_nlow98_rpm + f.f_nhigh98_rpm);
  return f;
}

}  // namespace dieselmpc::cycles
