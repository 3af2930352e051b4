// "Nice" axis ticks: a step of 1, 2 or 5 times a power of ten, chosen as the one nearest (on a log
// scale) to span / target, and the multiples of that step inside [lo, hi].
#pragma once

#include <string>
#include <vector>

namespace dieselmpc::plot {

struct Ticks {
  double step = 0;
  std::vector<double> values;  // k * step for every integer k with lo <= k * step <= hi (1e-9 step slack)
};

// Throws PlotError when lo or hi is not finite, hi < lo or target < 1. A zero span is widened by
// one unit (or 10 % of |lo|) each side so that a constant signal still gets an axis.
Ticks nice_ticks(double lo, double hi, int target = 6);
// The range [floor(lo / step) * step, ceil(hi / step) * step] of nice_ticks(lo, hi, target): an
// axis that starts and ends on a tick.
std::pair<double, double> nice_range(double lo, double hi, int target = 6);
// A tick's label with as many decimals as the step needs ("0.25" for step 0.05, "1500" for 500);
// never "-0".
std::string tick_label(double value, double step);

}  // namespace dieselmpc::plot
