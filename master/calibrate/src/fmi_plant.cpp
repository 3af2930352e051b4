#include "dieselmpc/calibrate/fmi_plant.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <vector>
#include <optional>

#include "dieselmpc/import/fmu.hpp"

namespace dieselmpc::calibrate {
namespace {

std::string num(double x) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

// The interface variables the calibration reads (../shared/DESIGN.md), in this order.
enum Out { M_e, lambda_O, p_im, p_em, n_t, chi_egr, W_f, W_eo, T_1, x_r, x_O_im, X_Oe, p_rail, soi_main,
           T_em, N_e_used, w_inj_used, kOutputs };
struct VarSpec {
  const char* name;
  const char* unit;
  bool required;
};
constexpr std::array<VarSpec, 4> kInputs{{{"N_e", "rpm", true}, {"w_inj", "mg/stroke", true},
                                          {"u_egr", "%", true}, {"u_vgt", "%", true}}};
constexpr std::array<VarSpec, kOutputs> kOutputSpecs{{
    {"M_e", "N.m", true}, {"lambda_O", "1", true}, {"p_im", "kPa", true}, {"p_em", "kPa", true},
    {"n_t", "rpm", true}, {"chi_egr", "%", true}, {"W_f", "g/s", true}, {"W_eo", "g/s", true},
    {"T_1", "K", true}, {"x_r", "1", true}, {"x_O_im", "1", true}, {"X_Oe", "1", true},
    {"p_rail", "MPa", true}, {"soi_main", "deg", true},
    {"T_em", "K", false}, {"N_e_used", "rpm", false}, {"w_inj_used", "mg/stroke", false}}};
// The outputs the settling check compares, with the scale under which a change is measured absolutely.
constexpr std::array<std::pair<Out, double>, 6> kSettled{{{p_im, 100.0}, {p_em, 100.0}, {n_t, 1e4},
                                                          {M_e, 100.0}, {lambda_O, 1.0}, {chi_egr, 1.0}}};

}  // namespace

struct FmiPlant::Impl {
  std::shared_ptr<const master::Fmu> fmu;
  std::array<fmi2ValueReference, 4> in_vr{};
  std::array<fmi2ValueReference, kOutputs> out_vr{};
  std::array<bool, kOutputs> has{};
  std::mutex mutex;
  struct Slot {
    std::unique_ptr<master::Instance> instance;
    bool initialised = false;  // fmi2Reset before the next initialisation
    std::optional<std::array<double, 4>> last_ok;  // the inputs of its last successful point
  };
  std::vector<Slot> idle;
  unsigned created = 0;
  std::vector<std::array<double, 4>> probes;  // inputs where the FMU's own start worked (constructor)
  long points = 0, continued = 0;
  double simulated_s = 0;

  Slot acquire() {
    std::lock_guard<std::mutex> lk(mutex);
    if (!idle.empty()) {
      Slot s = std::move(idle.back());
      idle.pop_back();
      return s;
    }
    return {std::make_unique<master::Instance>(fmu, "calibrate_plant_" + std::to_string(created++)), false, std::nullopt};
  }
  void release(Slot s, long pts, double sim_s) {
    std::lock_guard<std::mutex> lk(mutex);
    points += pts;
    simulated_s += sim_s;
    if (s.instance) idle.push_back(std::move(s));
  }
};

namespace {

// One run of the FMU at constant inputs: initialised there (or at `start`, then the inputs set to u and
// settled), then stepped until settled (settle), or for hold_s (not settle; 0: not at all). Returns the
// outputs and the simulated time; throws CalibrationError naming the point and the FMU's log.
std::array<double, kOutputs> run_point(FmiPlant::Impl::Slot& slot, const FmiPlant::Impl& im, const FmiPlantOptions& o,
                                       const std::array<double, 4>& u, bool settle, double hold_s, double& simulated_s,
                                       const std::string& where, const std::array<double, 4>* start = nullptr) {
  master::Instance& inst = *slot.instance;
  std::array<double, kOutputs> y{};
  auto read = [&] {
    for (std::size_t k = 0; k < kOutputs; ++k)
      if (im.has[k]) inst.get_real(&im.out_vr[k], 1, &y[k]);
  };
  if (slot.initialised) inst.reset();
  slot.initialised = true;
  for (const auto& [name, value] : o.parameters) inst.set_from_text(name, value);
  inst.setup_experiment(0.0, std::nullopt, std::nullopt);
  const std::array<double, 4>& u0 = start ? *start : u;
  inst.set_real(im.in_vr.data(), 4, u0.data());
  inst.enter_initialization_mode();
  inst.set_real(im.in_vr.data(), 4, u0.data());
  inst.exit_initialization_mode();
  if (start) {
    inst.set_real(im.in_vr.data(), 4, u.data());
    settle = true;
  }
  read();
  simulated_s = 0;
  if (!settle && !(hold_s > 0)) return y;
  const long per_window = std::max(1L, std::lround((settle ? o.settle_window_s : hold_s) / o.step_s));
  double t = 0;
  std::array<double, kOutputs> prev = y;
  for (;;) {
    for (long k = 0; k < per_window; ++k) {
      const fmi2Status s = inst.do_step(t, o.step_s);
      if (s != fmi2OK && s != fmi2Warning) {
        std::string log;
        for (const auto& l : inst.recent_log()) log += "; " + l;
        throw CalibrationError("plant FMU: fmi2DoStep at t = " + num(t) + " s returned " + master::to_string(s) + " at " +
                               where + log);
      }
      t += o.step_s;
    }
    read();
    simulated_s = t;
    if (!settle) return y;
    bool settled = true;
    for (const auto& [k, scale] : kSettled)
      if (std::abs(y[k] - prev[k]) > o.settle_tol_rel * std::max(std::abs(y[k]), scale)) settled = false;
    if (settled) return y;
    if (t >= o.settle_max_s)
      throw CalibrationError("plant FMU did not settle within " + num(o.settle_max_s) + " s at " + where +
                             " (relative change over the last " + num(o.settle_window_s) + " s above " +
                             num(o.settle_tol_rel) + ")");
    prev = y;
  }
}

}  // namespace

FmiPlant::FmiPlant(std::shared_ptr<const master::Fmu> fmu, FmiPlantOptions options)
    : impl_(std::make_unique<Impl>()), options_(std::move(options)) {
  if (!fmu) throw CalibrationError("plant FMU: none given");
  impl_->fmu = std::move(fmu);
  const master::ModelDescription& md = impl_->fmu->model_description();
  if (!(options_.step_s > 0) || !(options_.settle_window_s >= options_.step_s) || !(options_.settle_tol_rel > 0) ||
      !(options_.settle_max_s >= options_.settle_window_s))
    throw CalibrationError("plant FMU settling: step > 0, window >= step, tolerance > 0 and maximum >= window required");
  // Every problem with the variables at once, so a user fixes the FMU (or the mapping) in one go.
  std::vector<std::string> problems;
  auto resolve = [&](const VarSpec& v, const char* causality, fmi2ValueReference& vr) -> const master::ScalarVariable* {
    const master::ScalarVariable* sv = md.find(v.name);
    if (!sv) {
      if (v.required) problems.push_back(std::string("no variable '") + v.name + "' (" + causality + ", " + v.unit + ")");
      return nullptr;
    }
    if (sv->causality != causality) {
      problems.push_back(std::string("'") + v.name + "' has causality " + sv->causality + ", calibrate needs " + causality);
      return nullptr;
    }
    if (sv->type != master::VarType::Real) {
      problems.push_back(std::string("'") + v.name + "' is not a Real");
      return nullptr;
    }
    if (!sv->unit.empty() && sv->unit != v.unit) {
      problems.push_back(std::string("'") + v.name + "' declares unit '" + sv->unit + "', the interface's is '" + v.unit + "'");
      return nullptr;
    }
    vr = sv->value_reference;
    return sv;
  };
  std::array<const master::ScalarVariable*, 4> in{};
  for (std::size_t k = 0; k < 4; ++k) in[k] = resolve(kInputs[k], "input", impl_->in_vr[k]);
  for (std::size_t k = 0; k < kOutputs; ++k) impl_->has[k] = resolve(kOutputSpecs[k], "output", impl_->out_vr[k]) != nullptr;
  for (const auto& [name, value] : options_.parameters)
    if (!md.find(name)) problems.push_back("--plant-param " + name + "=" + value + ": no such variable");
  if (!problems.empty()) {
    std::string msg = label() + " cannot be calibrated: ";
    for (std::size_t k = 0; k < problems.size(); ++k) msg += (k ? "; " : "") + problems[k];
    throw CalibrationError(msg + " (the plant interface: docs/dieselairpath.md, \"The FMU\")");
  }

  // Ranges: declared [min, max]; the actuators' 0..100 % travel where not declared. Speed and fuel must be
  // declared: the calibration's grid spans them, and a plant that clamps silently would be mis-calibrated.
  auto range = [&](std::size_t k, std::optional<std::pair<double, double>> assumed) {
    const master::ScalarVariable& v = *in[k];
    InputRange r;
    if (v.min && v.max) {
      r = {*v.min, *v.max, "declared in modelDescription.xml"};
    } else if (assumed) {
      r = {v.min.value_or(assumed->first), v.max.value_or(assumed->second),
           "min/max not declared: the interface's " + num(assumed->first) + ".." + num(assumed->second) + " assumed"};
    } else {
      throw CalibrationError(label() + ": input '" + v.name + "' declares no min and max; calibrate spans the plant's range "
                             "and needs both (declare them in modelDescription.xml)");
    }
    if (!(r.max > r.min) || !std::isfinite(r.min) || !std::isfinite(r.max))
      throw CalibrationError(label() + ": input '" + v.name + "' has the empty range [" + num(r.min) + ", " + num(r.max) + "]");
    return r;
  };
  speed_ = range(0, std::nullopt);
  fuel_ = range(1, std::nullopt);
  egr_ = range(2, std::pair{0.0, 100.0});
  vgt_ = range(3, std::pair{0.0, 100.0});
  if (!(speed_.min > 0)) throw CalibrationError(label() + ": the speed range must start above 0 rpm");
  if (!(fuel_.min > 0)) {
    // A plant whose fuel starts at 0: the smallest fuel the calibration evaluates is 1 % of the range (the
    // motoring row of the torque map is extrapolated to 0 from there).
    fuel_.source += "; calibrated from " + num(0.01 * fuel_.max) + " mg (1 % of the range) up";
    fuel_.min = 0.01 * fuel_.max;
  }

  // Probe at three points inside the ranges: how the FMU starts, and its cylinder count from the fuel flow.
  const std::array<std::array<double, 4>, 3> probes{{
      {speed_.min + 0.3 * (speed_.max - speed_.min), fuel_.min + 0.3 * (fuel_.max - fuel_.min), egr_.min, vgt_.min + 0.5 * (vgt_.max - vgt_.min)},
      {speed_.min + 0.6 * (speed_.max - speed_.min), fuel_.min + 0.5 * (fuel_.max - fuel_.min), egr_.min + 0.2 * (egr_.max - egr_.min), vgt_.min + 0.4 * (vgt_.max - vgt_.min)},
      {speed_.min + 0.9 * (speed_.max - speed_.min), fuel_.min + 0.2 * (fuel_.max - fuel_.min), egr_.min, vgt_.min + 0.8 * (vgt_.max - vgt_.min)}}};
  Impl::Slot slot = impl_->acquire();
  double largest_drift = 0;
  std::vector<double> cylinders;
  try {
    for (const auto& u : probes) {
      const std::string where = describe_point(u[0], u[1], u[2], u[3]);
      double sim = 0;
      const auto y0 = run_point(slot, *impl_, options_, u, false, 0.0, sim, where);
      impl_->probes.push_back(u);
      // The outputs after 2 s at the same inputs against those at the start.
      const auto y1 = run_point(slot, *impl_, options_, u, false, 2.0, sim, where);
      for (const auto& [k, scale] : kSettled)
        largest_drift = std::max(largest_drift, std::abs(y1[k] - y0[k]) / std::max(std::abs(y0[k]), scale));
      const double w_used = impl_->has[w_inj_used] ? y0[w_inj_used] : u[1];
      const double n_used = impl_->has[N_e_used] ? y0[N_e_used] : u[0];
      if (w_used > 0 && n_used > 0) cylinders.push_back(120.0 * y0[W_f] / (w_used * 1e-3 * n_used));
    }
  } catch (const master::FmuError& e) {
    throw CalibrationError(label() + ": probing the plant failed: " + e.what());
  }
  impl_->release(std::move(slot), 0, 0);
  if (cylinders.empty()) throw CalibrationError(label() + ": no fuel flow W_f at the probe points");
  n_cyl_ = std::round(cylinders.front());
  for (double c : cylinders)
    if (!(n_cyl_ >= 1) || std::abs(c - n_cyl_) > 0.01 * n_cyl_)
      throw CalibrationError(label() + ": W_f = w_inj * n_cyl * N_e / 120 gives " + num(c) +
                             " cylinders, not a whole number: W_f is not the fuel flow of w_inj (units?)");
  options_.emissions.n_cyl = n_cyl_;
  emissionsphysics::validate(options_.emissions);
  starts_steady_ = largest_drift <= options_.settle_tol_rel;
  method_ = starts_steady_
                ? "the FMU starts at the steady state of its inputs (probed at 3 points: outputs moved by at most " +
                      num(largest_drift) + " relative over 2 s): each point is one initialisation"
                : "each point is the FMU initialised at its inputs and simulated in steps of " + num(options_.step_s) +
                      " s until p_im, p_em, n_t, M_e, lambda_O, chi_egr change by less than " + num(options_.settle_tol_rel) +
                      " relative over " + num(options_.settle_window_s) + " s (at most " + num(options_.settle_max_s) +
                      " s; probed: the outputs moved by up to " + num(largest_drift) + " relative over 2 s after the start)";
}

FmiPlant::~FmiPlant() = default;

std::string FmiPlant::label() const {
  const auto& md = impl_->fmu->model_description();
  return impl_->fmu->file().filename().string() + " (model '" + md.model_name + "')";
}

PointResult FmiPlant::evaluate(double n, double w, double egr, double vgt, const std::optional<airpath::State>&) const {
  const std::string where = describe_point(n, w, egr, vgt);
  if (!std::isfinite(n) || !std::isfinite(w) || !std::isfinite(egr) || !std::isfinite(vgt))
    throw CalibrationError("operating point not finite: " + where);
  Impl::Slot slot = impl_->acquire();
  double sim = 0;
  std::array<double, kOutputs> y{};
  const std::array<double, 4> u{n, w, egr, vgt};
  try {
    try {
      y = run_point(slot, *impl_, options_, u, !starts_steady_, 0.0, sim, where);
    } catch (const master::FmuError&) {
      // The FMU's own start failed here (e.g. its steady-state solver from a generic guess): continue from
      // the last point this instance reached, in a fresh instance, and simulate until settled.
      // Starts: the instance's last point, then the probe points nearest first.
      std::vector<std::array<double, 4>> starts;
      if (slot.last_ok && *slot.last_ok != u) starts.push_back(*slot.last_ok);
      std::vector<std::array<double, 4>> probes = impl_->probes;
      auto distance = [&](const std::array<double, 4>& a) {
        return std::abs(a[0] - n) / (speed_.max - speed_.min) + std::abs(a[1] - w) / (fuel_.max - fuel_.min);
      };
      std::sort(probes.begin(), probes.end(), [&](const auto& a, const auto& b) { return distance(a) < distance(b); });
      starts.insert(starts.end(), probes.begin(), probes.end());
      bool done = false;
      for (std::size_t k = 0; k < starts.size() && !done; ++k) {
        slot = Impl::Slot{std::make_unique<master::Instance>(impl_->fmu, "calibrate_plant_retry"), false, std::nullopt};
        try {
          y = run_point(slot, *impl_, options_, u, true, 0.0, sim, where, &starts[k]);
          done = true;
        } catch (const master::FmuError&) {
          if (k + 1 == starts.size()) throw;
        }
      }
      if (!done) throw;
      std::lock_guard<std::mutex> lk(impl_->mutex);
      ++impl_->continued;
    }
  } catch (const master::FmuError& e) {
    impl_->release({}, 1, sim);  // an instance after an error is not reused
    throw CalibrationError("plant FMU failed at " + where + ": " + e.what());
  } catch (const CalibrationError&) {
    impl_->release({}, 1, sim);
    throw;
  }
  slot.last_ok = u;
  impl_->release(std::move(slot), 1, sim);
  PlantOutputs o;
  o.N_e_rpm = impl_->has[N_e_used] ? y[N_e_used] : n;
  // The injected fuel: w_inj_used, or (a plant without it) the fuel flow W_f per stroke, so that a plant's own
  // smoke limiter or fuel cap shows up either way.
  o.w_inj_mg = impl_->has[w_inj_used] ? y[w_inj_used] : 120.0 * y[W_f] / (n_cyl_ * 1e-3 * o.N_e_rpm);
  o.M_e_Nm = y[M_e];
  o.lambda_O = y[lambda_O];
  o.p_im_Pa = y[p_im] * 1e3;
  o.p_em_kPa = y[p_em];
  o.n_t_rpm = y[n_t];
  o.chi_egr_pct = y[chi_egr];
  o.T_em_K = impl_->has[T_em] ? y[T_em] : std::nan("");
  o.W_f_g_s = y[W_f];
  o.W_eo_kg_s = y[W_eo] * 1e-3;
  o.T_1_K = y[T_1];
  o.x_r = y[x_r];
  o.X_Oim = y[x_O_im];
  o.X_Oe = y[X_Oe];
  o.soi_main_deg_btdc = y[soi_main];
  o.p_rail_MPa = y[p_rail];
  PointResult r{};
  complete_point(options_.emissions, o, where, r);
  return r;
}

double FmiPlant::motoring_torque_Nm(double n, double egr, double vgt, const PointResult& at_min) const {
  const double w1 = w_inj_min_mg(), w2 = 2.0 * w1;
  const PointResult r2 = evaluate(n, w2, egr, vgt, std::nullopt);
  return at_min.M_e_Nm - w1 * (r2.M_e_Nm - at_min.M_e_Nm) / (w2 - w1);
}

std::vector<std::pair<std::string, std::string>> FmiPlant::header_entries() const {
  auto range = [](const InputRange& r, const char* unit) {
    return num(r.min) + ".." + num(r.max) + " " + unit + " (" + r.source + ")";
  };
  std::string params;
  for (const auto& [k, v] : options_.parameters) params += (params.empty() ? "" : ", ") + k + "=" + v;
  return {{"plant FMU", label() + ", guid " + impl_->fmu->model_description().guid},
          {"plant parameters set", params.empty() ? "none (the FMU's start values)" : params},
          {"speed range", range(speed_, "rpm")},
          {"fuel range", range(fuel_, "mg/stroke")},
          {"EGR range", range(egr_, "%")},
          {"VGT range", range(vgt_, "%")},
          {"steady state", method_},
          {"cylinders", num(n_cyl_) + " (from W_f = w_inj n_cyl N_e / 120 at the probe points)"},
          {"injected fuel", impl_->has[w_inj_used] ? "the plant's w_inj_used (after its own clamps and smoke limiter)"
                                                   : "W_f 120 / (n_cyl N_e) (the plant has no w_inj_used)"},
          {"emissions model", "EmissionsPhysics (fmu/emissionsphysics) on the FMU's outputs, its constants (r_c " +
                                  num(options_.emissions.r_c) + ", q_HV " + num(options_.emissions.q_HV_J_kg) + " J/kg, AFs " +
                                  num(options_.emissions.AFs) + ", X_Oc " + num(options_.emissions.X_Oc) +
                                  ") calibrated for the DieselAirpath engine"},
          {"motoring torque", "brake torque extrapolated linearly to 0 mg from " + num(fuel_.min) + " and " +
                                  num(2 * fuel_.min) + " mg at the baseline positions of the smallest fuel"}};
}

FmiPlant::Effort FmiPlant::effort() const {
  std::lock_guard<std::mutex> lk(impl_->mutex);
  return {impl_->points, impl_->continued, impl_->simulated_s};
}

}  // namespace dieselmpc::calibrate
