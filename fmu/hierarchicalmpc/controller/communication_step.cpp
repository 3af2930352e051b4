#include "controller/communication_step.hpp"

#include <cmath>
#include <sstream>
#include <utility>

namespace dieselmpc::hierarchicalmpc {
namespace {
bool is_integer_ratio(double a, double b) {  // a / b is a positive integer
  const double r = a / b;
  const double n = std::round(r);
  return n >= 1 && std::abs(r - n) <= 1e-6 * n;
}
bool divides_or_multiple(double h, double Ts) { return is_integer_ratio(Ts, h) || is_integer_ratio(h, Ts); }
}  // namespace

StepCheck check_communication_step(double h, double Ts_air, double Ts_empc) {
  StepCheck c;
  if (!(std::isfinite(h) && h > 0)) {
    c.message = "communication step " + std::to_string(h) + " s is not positive and finite";
    return c;
  }
  for (const auto& [Ts, name] : {std::pair{Ts_air, "Ts_airpath"}, std::pair{Ts_empc, "Ts_empc"}}) {
    if (!divides_or_multiple(h, Ts)) {
      std::ostringstream os;
      os.precision(12);
      os << "communication step " << h << " s is neither a divisor nor a multiple of " << name << " = " << Ts
         << " s (use e.g. " << Ts_air / 5 << ", " << Ts_air << " or " << Ts_empc << " s)";
      c.message = os.str();
      return c;
    }
  }
  c.ok = true;
  c.coarser_than_airpath = h > Ts_air * (1 + 1e-6);
  return c;
}

}  // namespace dieselmpc::hierarchicalmpc
