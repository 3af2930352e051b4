#include "dieselmpc/sweep/sweep.hpp"

#include <algorithm>
#include <cstring>

#include "dieselmpc/sweep/hash.hpp"
#include "dieselmpc/system/ssp.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

std::uint64_t hash_doubles(const std::vector<double>& v, std::uint64_t h) {
  return fnv1a64(std::string_view(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double)), h);
}

// A component source is an .fmu archive or an unpacked folder: every file of it, in name order.
std::uint64_t hash_source(const fs::path& p, std::uint64_t h) {
  if (fs::is_directory(p)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::recursive_directory_iterator(p))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) h = fnv1a64_file(f, fnv1a64(fs::relative(f, p).generic_string(), h));
    return h;
  }
  return fnv1a64_file(p, h);
}

std::vector<std::pair<std::string, std::string>> controller_values(const paper::StudyPlan& plan, const fs::path& file) {
  if (!fs::is_regular_file(file)) throw SweepError("tuning parameter file " + file.string() + " does not exist");
  std::vector<std::pair<std::string, std::string>> out;
  const std::string& ctrl = plan.options.names.controller;
  for (const auto& v : master::parse_ssv(file)) {
    const std::string dotted = ctrl + "." + v.name;
    try {
      (void)plan.system->make_parameter(dotted, v.value, v.origin);
    } catch (const std::exception& e) {
      throw SweepError(v.origin + ": tuning parameter '" + v.name + "' for component '" + ctrl + "': " + e.what());
    }
    out.emplace_back(dotted, v.value);
  }
  return out;
}

}  // namespace

study::Scenario scenario_of(const std::string& key) { return paper::parse_scenarios(key).front(); }

// A KPI group added to study::RunResult gets its line here and in kpi_names' probe; then every sweep has
// it and collect's constraint applies (torque_deficit_rms_Nm comes with the drive KPIs).
std::vector<kpi::NamedValue> named_kpis(const study::RunResult& r) {
  std::vector<kpi::NamedValue> out;
  kpi::append_named(r.emissions, "", out);
  if (r.physics) kpi::append_named(*r.physics, "physics_", out);
  if (r.p_im_kPa) kpi::append_named(*r.p_im_kPa, signals::p_im, "kPa", out);
  if (r.chi_egr_pct) kpi::append_named(*r.chi_egr_pct, signals::chi_egr, "%", out);
  if (r.drive) kpi::append_named(*r.drive, out);
  return out;
}

std::vector<std::string> kpi_names(bool has_physics, bool has_drive) {
  study::RunResult probe{study::Scenario::StepRamp, study::Tuning::Baseline, {}, {}, kpi::TrackingKpi{}, kpi::TrackingKpi{}, std::nullopt,
                         std::nullopt};
  if (has_physics) probe.physics = kpi::EmissionsKpi{};
  if (has_drive) probe.drive = kpi::DriveKpi{};
  std::vector<std::string> names;
  for (const auto& v : named_kpis(probe)) names.push_back(v.name);
  return names;
}

const RunPoint* Sweep::find(const std::string& id) const {
  for (const auto& r : runs)
    if (r.id == id) return &r;
  return nullptr;
}

std::vector<std::pair<std::string, std::string>> Sweep::parameters(const RunPoint& r) const {
  std::vector<std::pair<std::string, std::string>> out;
  if (r.tuning == "sweep") {
    out = base_;
    for (const auto& [n, v] : r.values) out.emplace_back(n, v);
  } else {
    out = references_.at(r.tuning);
  }
  if (r.seed) out.emplace_back(spec.seed_parameter, std::to_string(*r.seed));
  return out;
}

Sweep prepare(Spec spec, PrepareOptions options) {
  Sweep s;
  paper::StudyOptions o;
  o.system_file = spec.system;
  o.fmu_dir = options.fmu_dir;
  o.calibration_dir = options.calibration_dir;
  o.tunings.clear();  // the sweep binds its own parameters per run
  o.scenarios.clear();
  for (const auto& sc : spec.scenarios) o.scenarios.push_back(scenario_of(sc));
  o.duration_s = spec.duration_s;
  o.figures = false;
  o.names = options.names;
  o.jobs = 1;
  s.plan = paper::make_plan(o);
  const master::System& sys = *s.plan.system;

  s.base_ = controller_values(s.plan, spec.tuning);
  for (const auto& ref : spec.references) s.references_[ref] = controller_values(s.plan, spec.reference_dir / (ref + ".ssv"));
  for (const auto& p : spec.parameters) {
    std::vector<std::string> probe = p.texts;
    if (probe.empty())
      for (double v : p.levels.empty() ? std::vector<double>{p.lo, p.hi} : p.levels) probe.push_back(value_text(v));
    for (const auto& v : p.texts)
      if (!fs::is_regular_file(v)) throw SweepError(p.origin + ": parameter '" + p.name + "': no file " + v);
    for (const auto& v : probe) {
      try {
        (void)sys.make_parameter(p.name, v, p.origin);
      } catch (const std::exception& e) {
        throw SweepError(p.origin + ": parameter '" + p.name + "' = " + v + ": " + e.what());
      }
    }
  }
  if (!spec.seed_parameter.empty())
    for (auto seed : spec.seeds) {
      try {
        (void)sys.make_parameter(spec.seed_parameter, std::to_string(seed), spec.file.string());
      } catch (const std::exception& e) {
        throw SweepError(spec.file.string() + ": seed_parameter '" + spec.seed_parameter + "' = " + std::to_string(seed) +
                         ": " + e.what());
      }
    }

  const auto known = kpi_names(s.plan.has_physics, s.plan.has_drive);
  std::string known_list;
  for (const auto& k : known) known_list += (known_list.empty() ? "" : ", ") + k;
  s.outputs = spec.outputs.empty() ? known : spec.outputs;
  for (const auto& name : s.outputs)
    if (std::find(known.begin(), known.end(), name) == known.end())
      throw SweepError(spec.file.string() + ": outputs: unknown KPI '" + name + "' (this build's KPIs: " + known_list + ")");
  for (const auto* axis : {&spec.pareto_x, &spec.pareto_y})
    if (std::find(s.outputs.begin(), s.outputs.end(), *axis) == s.outputs.end())
      throw SweepError(spec.file.string() + ": pareto: KPI '" + *axis + "' is not among the outputs (" + known_list + ")");

  s.runs = expand(spec);

  // What makes a result: the spec, the tunings, the system and the scenario inputs ...
  std::uint64_t h = fnv1a64(spec.text);
  h = fnv1a64_file(spec.tuning, h);
  for (const auto& ref : spec.references) h = fnv1a64_file(spec.reference_dir / (ref + ".ssv"), h);
  h = fnv1a64_file(spec.system, h);
  for (const auto& p : spec.parameters)
    for (const auto& f : p.texts) h = fnv1a64_file(f, h);  // a file-valued parameter: what the file says
  for (const auto& c : sys.spec().components)
    for (const auto& p : c.parameters) h = fnv1a64(c.name + "." + p.name + "=" + p.value + "\n", h);
  for (const auto& in : s.plan.scenarios) {
    h = hash_doubles(in.inputs.t_s, h);
    h = hash_doubles(in.inputs.N_e_rpm, h);
    h = hash_doubles(in.inputs.w_inj_trg_mg, h);
    h = fnv1a64(std::to_string(in.stop_s) + "/" + std::to_string(in.inputs.warmup_s), h);
  }
  s.spec_hash = hex64(h);
  // ... and the code that computes it: this binary and the FMUs.
  std::uint64_t b = fnv1a64_file(options.binary);
  for (const auto& c : sys.spec().components) b = hash_source(c.source, fnv1a64(c.name, b));
  s.binary_hash = hex64(b);

  s.spec = std::move(spec);
  s.options = std::move(options);
  return s;
}

}  // namespace dieselmpc::sweep
