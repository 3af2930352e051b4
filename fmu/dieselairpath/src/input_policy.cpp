#include "dieselmpc/dieselairpath/input_policy.hpp"

#include <cmath>
#include <sstream>

#include "dieselmpc/dieselairpath/errors.hpp"

namespace dieselmpc::airpath {
namespace {
constexpr const char* kNames[4] = {"N_e", "w_inj", "u_egr", "u_vgt"};
constexpr const char* kUnits[4] = {"rpm", "mg/stroke", "%", "%"};
}  // namespace

InputPolicy::InputPolicy(const Parameters& p)
    : lo_{p.N_e_min_rpm, p.w_inj_min_mg, p.u_egr_min_pct, p.u_vgt_min_pct},
      hi_{p.N_e_max_rpm, p.w_inj_max_mg, p.u_egr_max_pct, p.u_vgt_max_pct} {}

InputPolicy::Result InputPolicy::apply(const Inputs& raw, double time_s) {
  std::array<double, 4> v{raw.N_e_rpm, raw.w_inj_mg, raw.u_egr_pct, raw.u_vgt_pct};
  for (int i = 0; i < 4; ++i)
    if (!std::isfinite(v[i])) {
      std::ostringstream os;
      os << "input " << kNames[i] << " is " << (std::isnan(v[i]) ? "NaN" : "infinite") << " at t = " << time_s << " s";
      throw InvalidInputError(os.str());
    }
  Result r;
  for (int i = 0; i < 4; ++i) {
    const int side = v[i] < lo_[i] ? -1 : (v[i] > hi_[i] ? 1 : 0);
    if (side != 0 && side != excursion_[i]) {
      std::ostringstream os;
      os.precision(10);
      os << "input " << kNames[i] << " = " << v[i] << " " << kUnits[i] << " at t = " << time_s
         << " s is outside the model range [" << lo_[i] << ", " << hi_[i] << "] " << kUnits[i] << "; clamped to "
         << (side < 0 ? lo_[i] : hi_[i]) << " (warned once per excursion)";
      r.warnings.push_back(os.str());
    }
    excursion_[i] = side;
    if (side < 0) v[i] = lo_[i];
    if (side > 0) v[i] = hi_[i];
  }
  r.clamped = Inputs{v[0], v[1], v[2], v[3]};
  return r;
}

}  // namespace dieselmpc::airpath
