#include "dieselmpc/plot/ticks.hpp"

#include <cmath>
#include <cstdio>
#include <tuple>

#include "dieselmpc/plot/image.hpp"

namespace dieselmpc::plot {
namespace {

std::pair<double, double> widen(double lo, double hi, int target) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) throw PlotError("nice_ticks: axis range is not finite");
  if (hi < lo) throw PlotError("nice_ticks: axis range [" + std::to_string(lo) + ", " + std::to_string(hi) + "] is reversed");
  if (target < 1) throw PlotError("nice_ticks: target tick count must be at least 1");
  if (hi == lo) {
    const double d = lo == 0 ? 1.0 : 0.1 * std::abs(lo);
    lo -= d, hi += d;
  }
  return {lo, hi};
}

double step_for(double span, int target) {
  const double raw = span / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;  // in [1, 10)
  // Boundaries are the geometric means of neighbouring candidates: sqrt(2), sqrt(10), sqrt(50).
  const double mult = m < std::sqrt(2.0) ? 1 : m < std::sqrt(10.0) ? 2 : m < std::sqrt(50.0) ? 5 : 10;
  return mult * p;
}

}  // namespace

Ticks nice_ticks(double lo, double hi, int target) {
  std::tie(lo, hi) = widen(lo, hi, target);
  Ticks t;
  t.step = step_for(hi - lo, target);
  const double eps = 1e-9;
  const long long k0 = static_cast<long long>(std::ceil(lo / t.step - eps));
  const long long k1 = static_cast<long long>(std::floor(hi / t.step + eps));
  for (long long k = k0; k <= k1; ++k) t.values.push_back(static_cast<double>(k) * t.step);
  return t;
}

std::pair<double, double> nice_range(double lo, double hi, int target) {
  std::tie(lo, hi) = widen(lo, hi, target);
  const double s = step_for(hi - lo, target);
  return {std::floor(lo / s + 1e-9) * s, std::ceil(hi / s - 1e-9) * s};
}

std::string tick_label(double value, double step) {
  int decimals = 0;
  if (step > 0 && step < 1) decimals = static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  if (std::abs(value) < 0.5 * step) value = 0;  // k * step rounding must not print "-0" or "1e-17"
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, value);
  std::string s(b);
  if (s.find_first_not_of("-0.") == std::string::npos && s[0] == '-') s.erase(0, 1);
  return s;
}

}  // namespace dieselmpc::plot
