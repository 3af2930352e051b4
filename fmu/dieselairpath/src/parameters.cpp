#include "dieselmpc/airpath/parameters.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "dieselmpc/airpath/errors.hpp"
#include "resource_text.hpp"
#include "dieselmpc/text/bounded_read.hpp"

namespace dieselmpc::airpath {
namespace {

enum class Sign { kAny, kPositive, kNonNegative };

struct Field {
  const char* name;
  const char* unit;
  double Parameters::*member;
  Sign sign;
};

#define DMPC_FIELD(name, unit, sign) Field{#name, unit, &Parameters::name, Sign::sign}
const std::vector<Field>& fields() {
  static const std::vector<Field> kFields = {
      DMPC_FIELD(c_pa, "J/(kg.K)", kPositive), DMPC_FIELD(c_va, "J/(kg.K)", kPositive),
      DMPC_FIELD(c_pe, "J/(kg.K)", kPositive), DMPC_FIELD(c_ve, "J/(kg.K)", kPositive),
      DMPC_FIELD(R_a, "J/(kg.K)", kPositive), DMPC_FIELD(R_e, "J/(kg.K)", kPositive),
      DMPC_FIELD(gamma_a, "1", kPositive), DMPC_FIELD(gamma_e, "1", kPositive),
      DMPC_FIELD(gamma_c, "1", kPositive),
      DMPC_FIELD(p_amb, "Pa", kPositive), DMPC_FIELD(T_amb, "K", kPositive),
      DMPC_FIELD(T_w, "K", kPositive), DMPC_FIELD(T_im, "K", kPositive),
      DMPC_FIELD(V_im, "m3", kPositive), DMPC_FIELD(V_em, "m3", kPositive),
      DMPC_FIELD(V_d, "m3", kPositive), DMPC_FIELD(n_cyl, "1", kPositive),
      DMPC_FIELD(r_c, "1", kPositive),
      DMPC_FIELD(q_HV, "J/kg", kPositive), DMPC_FIELD(AFs, "1", kPositive),
      DMPC_FIELD(X_Oc, "1", kPositive), DMPC_FIELD(rho_fuel, "kg/m3", kPositive),
      DMPC_FIELD(c_vol1, "Pa^-0.5", kAny), DMPC_FIELD(c_vol2, "rpm^-0.5", kAny),
      DMPC_FIELD(c_vol3, "1", kAny), DMPC_FIELD(eta_igch, "1", kPositive),
      DMPC_FIELD(c_fr1, "bar", kAny), DMPC_FIELD(c_fr2, "bar", kAny), DMPC_FIELD(c_fr3, "bar", kAny),
      DMPC_FIELD(eta_sc, "1", kPositive), DMPC_FIELD(x_cv, "1", kNonNegative),
      DMPC_FIELD(h_tot, "W/(m2.K)", kNonNegative), DMPC_FIELD(d_pipe, "m", kPositive),
      DMPC_FIELD(l_pipe, "m", kPositive), DMPC_FIELD(n_pipe, "1", kPositive),
      DMPC_FIELD(A_egrmax, "m2", kPositive), DMPC_FIELD(c_egr1, "%^-2", kAny),
      DMPC_FIELD(c_egr2, "%^-1", kAny), DMPC_FIELD(c_egr3, "1", kAny),
      DMPC_FIELD(Pi_egropt, "1", kPositive), DMPC_FIELD(tau_egr1, "s", kPositive),
      DMPC_FIELD(tau_egr2, "s", kPositive), DMPC_FIELD(K_egr, "1", kAny),
      DMPC_FIELD(tau_degr, "s", kNonNegative),
      DMPC_FIELD(A_vgtmax, "m2", kPositive), DMPC_FIELD(K_t, "1", kPositive),
      DMPC_FIELD(c_f1, "1", kAny), DMPC_FIELD(c_f2, "1", kAny), DMPC_FIELD(c_vgt1, "%", kPositive),
      DMPC_FIELD(c_vgt2, "%", kAny), DMPC_FIELD(tau_vgt, "s", kPositive),
      DMPC_FIELD(tau_dvgt, "s", kNonNegative), DMPC_FIELD(R_t, "m", kPositive),
      DMPC_FIELD(BSR_opt, "1", kPositive), DMPC_FIELD(eta_tmmax, "1", kPositive),
      DMPC_FIELD(c_m1, "1", kAny), DMPC_FIELD(c_m2, "rad/s", kAny), DMPC_FIELD(c_m3, "1", kAny),
      DMPC_FIELD(omega_tlin, "rad/s", kPositive), DMPC_FIELD(c_mlin, "1", kAny),
      DMPC_FIELD(J_t, "kg.m2", kPositive),
      DMPC_FIELD(R_c, "m", kPositive), DMPC_FIELD(c_Psi2, "1", kAny), DMPC_FIELD(c_Phi2, "1", kAny),
      DMPC_FIELD(c_wPsi1, "s2/rad2", kAny), DMPC_FIELD(c_wPsi2, "s/rad", kAny),
      DMPC_FIELD(c_wPsi3, "1", kAny), DMPC_FIELD(c_wPhi1, "s2/rad2", kAny),
      DMPC_FIELD(c_wPhi2, "s/rad", kAny), DMPC_FIELD(c_wPhi3, "1", kAny),
      DMPC_FIELD(Q_c11, "s2/kg2", kAny), DMPC_FIELD(Q_c12, "s/kg", kAny), DMPC_FIELD(Q_c22, "1", kAny),
      DMPC_FIELD(eta_cmax, "1", kPositive), DMPC_FIELD(W_copt, "kg/s", kPositive),
      DMPC_FIELD(pi_copt, "1", kPositive), DMPC_FIELD(c_pi, "1", kPositive),
      Field{"N_e_min", "rpm", &Parameters::N_e_min_rpm, Sign::kPositive},
      Field{"N_e_max", "rpm", &Parameters::N_e_max_rpm, Sign::kPositive},
      Field{"w_inj_min", "mg", &Parameters::w_inj_min_mg, Sign::kPositive},
      Field{"w_inj_max", "mg", &Parameters::w_inj_max_mg, Sign::kPositive},
      Field{"u_egr_min", "%", &Parameters::u_egr_min_pct, Sign::kNonNegative},
      Field{"u_egr_max", "%", &Parameters::u_egr_max_pct, Sign::kPositive},
      Field{"u_vgt_min", "%", &Parameters::u_vgt_min_pct, Sign::kNonNegative},
      Field{"u_vgt_max", "%", &Parameters::u_vgt_max_pct, Sign::kPositive},
      DMPC_FIELD(x_egr_max, "1", kPositive), DMPC_FIELD(T_e_max, "K", kPositive),
      DMPC_FIELD(T_1_min, "K", kPositive), DMPC_FIELD(W_c_min, "kg/s", kPositive),
      DMPC_FIELD(c_Phi1_min, "1", kPositive), DMPC_FIELD(eta_c_min, "1", kPositive),
      DMPC_FIELD(eta_tm_min, "1", kPositive), DMPC_FIELD(eta_tm_max, "1", kPositive),
      DMPC_FIELD(Pi_t_max, "1", kPositive),
  };
  return kFields;
}
#undef DMPC_FIELD

using detail::fail;

void check_ranges(const Parameters& p, const std::string& source) {
  auto require = [&](bool ok, const char* what) {
    if (!ok) fail(source, 0, std::string("inconsistent parameter set: ") + what);
  };
  require(p.N_e_min_rpm < p.N_e_max_rpm, "N_e_min must be below N_e_max");
  require(p.w_inj_min_mg < p.w_inj_max_mg, "w_inj_min must be below w_inj_max");
  require(p.u_egr_min_pct < p.u_egr_max_pct, "u_egr_min must be below u_egr_max");
  require(p.u_vgt_min_pct < p.u_vgt_max_pct, "u_vgt_min must be below u_vgt_max");
  require(p.gamma_a > 1 && p.gamma_e > 1 && p.gamma_c > 1, "heat capacity ratios must exceed 1");
  require(p.r_c > 1, "compression ratio r_c must exceed 1");
  require(p.Pi_egropt < 1, "Pi_egropt must be below 1");
  require(p.c_egr1 < 0, "c_egr1 must be negative (f_egr is a downward parabola)");
  require(p.X_Oc <= 1, "X_Oc must be a mass fraction (<= 1)");
  require(p.eta_tm_min <= p.eta_tm_max, "eta_tm_min must not exceed eta_tm_max");
  require(p.Pi_t_max < 1, "Pi_t_max must be below 1");
  require(p.x_egr_max <= 1, "x_egr_max must not exceed 1");
  require(p.omega_tlin > p.c_m2, "omega_tlin must exceed c_m2");
}

}  // namespace

Parameters parse_parameters(const std::string& text, const std::string& source) {
  std::map<std::string, const Field*> by_name;
  for (const Field& f : fields()) by_name[f.name] = &f;
  std::map<std::string, int> seen;  // name -> line
  Parameters p{};
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::istringstream ls(line);
    std::string name, value_text, unit, extra;
    if (!(ls >> name)) continue;
    if (!(ls >> value_text >> unit)) fail(source, line_no, "expected '<name> <value> <unit>' for '" + name + "'");
    if (ls >> extra) fail(source, line_no, "unexpected text '" + extra + "' after the unit of '" + name + "'");
    auto it = by_name.find(name);
    if (it == by_name.end()) fail(source, line_no, "unknown parameter '" + name + "'");
    if (auto prev = seen.find(name); prev != seen.end())
      fail(source, line_no, "parameter '" + name + "' given twice (first on line " + std::to_string(prev->second) + ")");
    const Field& f = *it->second;
    if (unit != f.unit)
      fail(source, line_no, "parameter '" + name + "' has unit '" + unit + "', expected '" + f.unit + "'");
    const char* begin = value_text.c_str();
    char* end = nullptr;
    const double v = std::strtod(begin, &end);
    if (end == begin || *end != '\0') fail(source, line_no, "value '" + value_text + "' of '" + name + "' is not a number");
    if (!std::isfinite(v)) fail(source, line_no, "value of '" + name + "' is not finite");
    if (f.sign == Sign::kPositive && !(v > 0)) fail(source, line_no, "'" + name + "' must be positive, got " + value_text);
    if (f.sign == Sign::kNonNegative && !(v >= 0))
      fail(source, line_no, "'" + name + "' must not be negative, got " + value_text);
    p.*(f.member) = v;
    seen[name] = line_no;
  }
  std::string missing;
  for (const Field& f : fields())
    if (!seen.count(f.name)) missing += (missing.empty() ? "" : ", ") + std::string(f.name);
  if (!missing.empty()) fail(source, 0, "missing parameters: " + missing);
  check_ranges(p, source);
  return p;
}

Parameters load_parameters(const std::string& path) {
  // A key = value text of a few kB; 16 MB is far beyond any real one.
  return parse_parameters(text::read_bounded<ResourceFileError>(path, 16u << 20, "engine parameter file"), path);
}

}  // namespace dieselmpc::airpath
