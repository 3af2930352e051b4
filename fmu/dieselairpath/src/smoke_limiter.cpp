#include "dieselmpc/airpath/smoke_limiter.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "dieselmpc/airpath/errors.hpp"
#include "resource_text.hpp"
#include "dieselmpc/airpath/model.hpp"
#include "dieselmpc/text/bounded_read.hpp"

namespace dieselmpc::airpath {
namespace {

using detail::fail;
using detail::trim;

double number(const std::string& cell, const std::string& source, int line, const char* what) {
  const std::string c = trim(cell);
  char* end = nullptr;
  const double v = std::strtod(c.c_str(), &end);
  if (c.empty() || *end != '\0') fail(source, line, std::string(what) + ": '" + c + "' is not a number");
  if (!std::isfinite(v)) fail(source, line, std::string(what) + " is not finite");
  return v;
}

// Fuel mass flow [kg/s] <-> mg per cylinder and cycle (4-stroke: N_e/120 cycles per second per cylinder).
double fuel_flow_kg_s(const Parameters& p, double w_mg, double N_e_rpm) { return 1e-6 * w_mg * N_e_rpm * p.n_cyl / 120.0; }

}  // namespace

SmokeLimiterMap SmokeLimiterMap::parse(const std::string& text, const std::string& source) {
  static const char* kHeader = "N_e_rpm,lambda_min";
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  bool header_seen = false;
  SmokeLimiterMap m;
  while (std::getline(in, line)) {
    ++line_no;
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    if (!header_seen) {
      if (line != kHeader) fail(source, line_no, std::string("expected the column header '") + kHeader + "'");
      header_seen = true;
      continue;
    }
    const auto comma = line.find(',');
    if (comma == std::string::npos || line.find(',', comma + 1) != std::string::npos)
      fail(source, line_no, "expected 2 columns (N_e_rpm,lambda_min)");
    const double n = number(line.substr(0, comma), source, line_no, "N_e_rpm");
    const double l = number(line.substr(comma + 1), source, line_no, "lambda_min");
    if (!m.speeds_.empty() && !(n > m.speeds_.back())) fail(source, line_no, "N_e_rpm must be ascending");
    if (!(n > 0)) fail(source, line_no, "N_e_rpm must be positive");
    if (!(l > 1.0 && l <= 3.0)) fail(source, line_no, "lambda_min must be in (1, 3] (a smoke limit is lean of stoichiometric)");
    m.speeds_.push_back(n);
    m.lambda_.push_back(l);
  }
  if (!header_seen) fail(source, 0, "no column header found");
  if (m.speeds_.empty()) fail(source, 0, "no data rows");
  return m;
}

SmokeLimiterMap SmokeLimiterMap::load(const std::string& path) {
  // A file-valued FMU parameter (smoke_limiter_file): bounded like every other resource file.
  return parse(text::read_bounded<ResourceFileError>(path, 1u << 20, "smoke-limiter map file"), path);
}

double SmokeLimiterMap::lambda_min(double N_e_rpm) const {
  if (!std::isfinite(N_e_rpm)) throw InvalidInputError("smoke-limiter map: non-finite N_e_rpm");
  if (N_e_rpm <= speeds_.front()) return lambda_.front();
  if (N_e_rpm >= speeds_.back()) return lambda_.back();
  const std::size_t i = static_cast<std::size_t>(std::upper_bound(speeds_.begin(), speeds_.end(), N_e_rpm) - speeds_.begin()) - 1;
  const double w = (N_e_rpm - speeds_[i]) / (speeds_[i + 1] - speeds_[i]);
  return (1 - w) * lambda_[i] + w * lambda_[i + 1];
}

namespace {
double charge_flow_kg_s(const Parameters& p, const EcuMeasurement& m) {
  return eta_vol(p, m.p_im_Pa, m.N_e_rpm) * m.p_im_Pa * m.N_e_rpm * p.V_d / (120.0 * p.R_a * p.T_im);
}
void check(const EcuMeasurement& m) {
  if (!std::isfinite(m.maf_kg_s) || !std::isfinite(m.p_im_Pa) || !std::isfinite(m.N_e_rpm) || !std::isfinite(m.dp_im_dt_Pa_s))
    throw InvalidInputError("smoke limiter: non-finite measurement (maf, p_im or N_e)");
  if (!(m.maf_kg_s > 0) || !(m.p_im_Pa > 0) || !(m.N_e_rpm > 0))
    throw InvalidInputError("smoke limiter: maf, p_im and N_e must be positive");
}
double egr_flow_kg_s(const Parameters& p, const EcuMeasurement& m, double W_ei) {
  return std::max(0.0, W_ei - m.maf_kg_s + p.V_im / (p.R_a * p.T_im) * m.dp_im_dt_Pa_s);
}
}  // namespace

EcuAirEstimate estimate_in_cylinder_lambda(const Parameters& p, const EcuMeasurement& m, double w_inj_mg) {
  check(m);
  EcuAirEstimate e;
  e.W_ei_kg_s = charge_flow_kg_s(p, m);
  e.W_egr_kg_s = egr_flow_kg_s(p, m, e.W_ei_kg_s);
  const double W_f = fuel_flow_kg_s(p, w_inj_mg, m.N_e_rpm);
  if (!(W_f > 0)) throw InvalidInputError("smoke limiter: the fuel must be positive to define lambda");
  const double egr_O2_share = (m.maf_kg_s - p.AFs * W_f) / (m.maf_kg_s + W_f);  // X_Oegr / X_Oc
  e.lambda_O = (m.maf_kg_s + e.W_egr_kg_s * egr_O2_share) / (p.AFs * W_f);
  return e;
}

double smoke_limited_fuel_mg(const Parameters& p, const EcuMeasurement& m, double lambda_min) {
  check(m);
  if (!(lambda_min > 1.0) || !std::isfinite(lambda_min)) throw InvalidInputError("smoke limiter: lambda_min must be > 1");
  const double W_c = m.maf_kg_s, W_egr = egr_flow_kg_s(p, m, charge_flow_kg_s(p, m));
  // lambda_min AFs W_f (W_c + W_f) = W_c (W_c + W_f) + W_egr (W_c - AFs W_f), i.e. a W_f^2 + b W_f - c = 0.
  const double a = lambda_min * p.AFs;
  const double b = (a - 1.0) * W_c + W_egr * p.AFs;
  const double c = W_c * (W_c + W_egr);
  const double W_f = 2.0 * c / (b + std::sqrt(b * b + 4.0 * a * c));  // the positive root, without cancellation
  return W_f * 120.0 / (1e-6 * m.N_e_rpm * p.n_cyl);
}

double smoke_limited_fuel_mg(const Parameters& p, const EcuMeasurement& m, double X, double lambda_min) {
  check(m);
  if (!(lambda_min > 1.0) || !std::isfinite(lambda_min)) throw InvalidInputError("smoke limiter: lambda_min must be > 1");
  if (!std::isfinite(X) || X < 0) throw InvalidInputError("smoke limiter: intake O2 estimate must be finite and >= 0");
  const double W_f = charge_flow_kg_s(p, m) * X / (lambda_min * p.AFs * p.X_Oc);
  return W_f * 120.0 / (1e-6 * m.N_e_rpm * p.n_cyl);
}

namespace {
// The mixing balance dX/dt = k (X_in - X) with X_Oe linear in X: dX/dt = -a X + c.
void mixing_coefficients(const Parameters& p, const EcuMeasurement& m, double w_inj_mg, double& a, double& c) {
  check(m);
  const double W_ei = charge_flow_kg_s(p, m), W_egr = egr_flow_kg_s(p, m, W_ei);
  const double W_f = fuel_flow_kg_s(p, std::max(w_inj_mg, 0.0), m.N_e_rpm);
  const double k = p.R_a * p.T_im / (m.p_im_Pa * p.V_im);
  // X_Oe = (W_ei X - AFs X_Oc W_f)/(W_ei + W_f) (not below 0: at lambda >= 1 it is not).
  const double e1 = W_ei / (W_ei + W_f), e0 = -p.AFs * p.X_Oc * W_f / (W_ei + W_f);
  a = k * (m.maf_kg_s + W_egr * (1.0 - e1));
  c = k * (m.maf_kg_s * p.X_Oc + W_egr * e0);
}
}  // namespace

double ecu_intake_o2_step(const Parameters& p, const EcuMeasurement& m, double X, double w_inj_mg, double h_s) {
  double a = 0, c = 0;
  mixing_coefficients(p, m, w_inj_mg, a, c);
  if (!(a > 0)) return X;
  const double X_eq = c / a;
  return std::max(0.0, X_eq + (X - X_eq) * std::exp(-a * h_s));
}

double ecu_intake_o2_steady(const Parameters& p, const EcuMeasurement& m, double w_inj_mg) {
  double a = 0, c = 0;
  mixing_coefficients(p, m, w_inj_mg, a, c);
  return std::max(0.0, c / a);
}

SmokeLimiterResult apply_smoke_limiter(const Parameters& p, const SmokeLimiterMap& map, const EcuMeasurement& m,
                                       double requested_mg, double X_Oim_est) {
  if (!std::isfinite(requested_mg)) throw InvalidInputError("smoke limiter: non-finite fuel request");
  SmokeLimiterResult r;
  r.requested_mg = requested_mg;
  const double lambda_min = map.lambda_min(m.N_e_rpm);
  r.limit_mg = X_Oim_est < 0 ? smoke_limited_fuel_mg(p, m, lambda_min) : smoke_limited_fuel_mg(p, m, X_Oim_est, lambda_min);
  r.active = requested_mg > r.limit_mg;
  r.injected_mg = std::max(std::min(requested_mg, r.limit_mg), p.w_inj_min_mg);
  return r;
}

SmokeLimitedSteadyState solve_smoke_limited_steady_state(const Parameters& p, const SmokeLimiterMap& map,
                                                         const Inputs& requested_raw, const SteadyStateOptions& opt) {
  const Inputs requested = saturate(p, requested_raw);
  SmokeLimitedSteadyState r;
  r.injected = requested;
  SteadyStateOptions o = opt;
  for (int it = 0; it < 60; ++it) {
    r.steady = solve_steady_state(p, r.injected, o);
    o.initial_guess = r.steady.x;
    const Signals& s = r.steady.signals;
    r.limiter = apply_smoke_limiter(p, map, EcuMeasurement{s.W_c, s.p_im_Pa, requested.N_e_rpm}, requested.w_inj_mg);
    if (std::fabs(r.limiter.injected_mg - r.injected.w_inj_mg) <= 1e-9 * std::max(1.0, requested.w_inj_mg)) return r;
    r.injected.w_inj_mg = r.limiter.injected_mg;
  }
  std::ostringstream os;
  os << "smoke-limited steady state: no fixed point of the injected fuel in 60 iterations at N_e=" << requested.N_e_rpm
     << " rpm, requested w_inj=" << requested.w_inj_mg << " mg, u_egr=" << requested.u_egr_pct << " %, u_vgt="
     << requested.u_vgt_pct << " % (last " << r.injected.w_inj_mg << " mg, limit " << r.limiter.limit_mg << " mg)";
  throw SteadyStateError(os.str());
}

}  // namespace dieselmpc::airpath
