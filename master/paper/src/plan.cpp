#include "dieselmpc/paper/plan.hpp"

#include <algorithm>
#include <cctype>
#include <set>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/system/fmu_dir.hpp"
#include "dieselmpc/cycles/shipped_scenario.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::paper {

namespace {

std::vector<std::string> split(std::string_view list) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i <= list.size()) {
    const std::size_t j = std::min(list.find(',', i), list.size());
    std::string item(list.substr(i, j - i));
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (!item.empty()) out.push_back(item);
    i = j + 1;
  }
  return out;
}

template <class E, std::size_t N>
std::vector<E> parse_list(std::string_view list, const E (&all)[N], const char* what) {
  std::vector<E> out;
  std::string known;
  for (E e : all) known += (known.empty() ? "" : ", ") + std::string(file_key(e));
  for (const auto& item : split(list)) {
    std::string lower = item;
    std::replace(lower.begin(), lower.end(), '-', '_');
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
    auto it = std::find_if(std::begin(all), std::end(all), [&](E e) { return file_key(e) == lower; });
    if (it == std::end(all)) throw PaperError(std::string("unknown ") + what + " '" + item + "' (known: " + known + ")");
    if (std::find(out.begin(), out.end(), *it) != out.end())
      throw PaperError(std::string(what) + " '" + item + "' given twice");
    out.push_back(*it);
  }
  if (out.empty()) throw PaperError(std::string("no ") + what + " given (known: " + known + ")");
  return out;
}

cycles::ShippedScenario shipped(study::Scenario s) {
  switch (s) {
    case study::Scenario::StepRamp: return cycles::ShippedScenario::StepRamp;
    case study::Scenario::Ftp: return cycles::ShippedScenario::Ftp;
    case study::Scenario::Whtc: return cycles::ShippedScenario::Whtc;
  }
  return cycles::ShippedScenario::StepRamp;
}

bool has_output(const master::System& sys, const std::string& component, const std::string& var) {
  const auto c = sys.find_component(component);
  if (!c) return false;
  const auto* v = sys.components()[*c].fmu->model_description().find(var);
  return v && v->causality == "output";
}

}  // namespace

std::string_view file_key(study::Scenario s) { return cycles::file_key(shipped(s)); }

std::string_view file_key(study::Tuning t) {
  switch (t) {
    case study::Tuning::Baseline: return "baseline";
    case study::Tuning::A: return "empc_a";
    case study::Tuning::B: return "empc_b";
    case study::Tuning::C: return "empc_c";
    case study::Tuning::D: return "empc_d";
  }
  return "?";
}

std::vector<study::Scenario> parse_scenarios(std::string_view list) {
  return parse_list(list, study::kScenarios, "scenario");
}
std::vector<study::Tuning> parse_tunings(std::string_view list) { return parse_list(list, study::kTunings, "tuning"); }

const TuningFile& StudyPlan::tuning(study::Tuning t) const {
  for (const auto& f : tunings)
    if (f.tuning == t) return f;
  throw PaperError("tuning " + std::string(file_key(t)) + " is not in the plan");
}

const ScenarioInputs& StudyPlan::scenario(study::Scenario s) const {
  for (const auto& i : scenarios)
    if (i.scenario == s) return i;
  throw PaperError("scenario " + std::string(file_key(s)) + " is not in the plan");
}

StudyPlan make_plan(StudyOptions o) {
  StudyPlan plan;
  if (o.duration_s && !(*o.duration_s > 0)) throw PaperError("--duration must be positive");
  if (o.record_every == 0) throw PaperError("--every must be at least 1");
  const LoopNames& n = o.names;

  // The system, loaded once; the controller's own bindings are the driver's to make (one per run).
  master::SystemSpec spec = master::parse_ssd(o.system_file);
  if (o.fmu_dir) master::resolve_fmu_sources(spec, *o.fmu_dir);
  auto ctrl = std::find_if(spec.components.begin(), spec.components.end(),
                           [&](const master::SspComponent& c) { return c.name == n.controller; });
  if (ctrl == spec.components.end())
    throw PaperError(o.system_file.string() + ": no component '" + n.controller + "' (the controller the tunings bind to)");
  ctrl->parameters.clear();
  try {
    plan.system = std::make_unique<master::System>(master::build_system(std::move(spec), o.params));
  } catch (const master::SystemError& e) {
    if (o.params.empty()) throw;
    throw PaperError(std::string(e.what()) + " (a --param names a component and variable of " + o.system_file.string() + ")");
  }
  const master::System& sys = *plan.system;
  for (const auto& p : sys.parameters())
    if (p.origin.rfind("--param ", 0) == 0)
      plan.param_overrides.emplace_back(sys.components()[p.component].name + "." + p.variable->name, p.value);

  const std::vector<std::pair<std::string, std::string>> required{
      {n.plant, signals::p_im},           {n.plant, signals::chi_egr},          {n.emissions, signals::NOx},       {n.emissions, signals::soot},
      {n.controller, signals::p_im_trg},  {n.controller, signals::p_im_adj},    {n.controller, signals::chi_egr_trg},
      {n.controller, signals::chi_egr_adj}, {n.controller, signals::w_inj_adj}};
  for (const auto& [c, v] : required)
    if (!has_output(sys, c, v))
      throw PaperError(o.system_file.string() + ": the study reads '" + c + "." + v + "', which is not an output in the system");
  for (const char* port : {signals::N_e, signals::w_inj_trg})
    if (std::none_of(sys.inputs().begin(), sys.inputs().end(), [&](const master::SystemPort& p) { return p.name == port; }))
      throw PaperError(o.system_file.string() + ": no system input connector '" + port + "' (the scenarios drive N_e and w_inj_trg)");
  // The FMU files as loaded (several components may share one), each listed once.
  std::vector<fs::path> fmu_files;
  for (const auto& c : sys.spec().components)
    if (std::find(fmu_files.begin(), fmu_files.end(), c.source) == fmu_files.end()) fmu_files.push_back(c.source);
  plan.fmu_resources = fmu_resource_provenance(fmu_files, o.resources_dir);
  plan.has_physics = has_output(sys, n.physics, signals::NOx) && has_output(sys, n.physics, signals::soot);
  plan.step_s = sys.spec().step_size.value_or(cycles::kDefaultStep);

  // Tunings: <tuning_dir>/<name>.ssv, every value checked against the controller's variables.
  for (study::Tuning t : o.tunings) {
    TuningFile f{t, o.tuning_dir / (std::string(file_key(t)) + ".ssv"), {}};
    if (!fs::is_regular_file(f.file))
      throw PaperError("tuning " + std::string(file_key(t)) + ": no parameter file " + f.file.string());
    f.values = master::parse_ssv(f.file);
    for (const auto& v : f.values) {
      try {
        (void)sys.make_parameter(n.controller + "." + v.name, v.value, v.origin);
      } catch (const std::exception& e) {
        throw PaperError(v.origin + ": tuning parameter '" + v.name + "' for component '" + n.controller + "': " + e.what());
      }
    }
    plan.tunings.push_back(std::move(f));
  }

  // Scenarios on the system's communication step.
  for (study::Scenario s : o.scenarios) {
    cycles::ShippedScenarioOptions so;
    so.calibration_dir = o.calibration_dir;
    if (s == study::Scenario::StepRamp) so.file = o.step_ramp_file;
    so.step_s = plan.step_s;
    ScenarioInputs in{s, cycles::make_shipped_scenario(shipped(s), so), 0};
    in.stop_s = o.duration_s ? std::min(in.inputs.end_s(), in.inputs.warmup_s + *o.duration_s) : in.inputs.end_s();
    plan.scenarios.push_back(std::move(in));
  }

  // Recorded: every connected signal and system port, plus every output of the emissions models and the
  // controller (look-up targets, diagnostics and the physics model's second opinion feed nothing).
  master::Execution probe(sys);
  const std::set<std::string> whole{n.emissions, n.physics, n.controller};
  for (const auto& s : probe.signals()) {
    const bool own = s.component != master::kSystemSide && whole.count(sys.components()[s.component].name);
    // The plant's smoke limiter (flag, request) feeds nothing but is what the drive KPIs need.
    const bool limiter = s.component != master::kSystemSide && sys.components()[s.component].name == n.plant &&
                         (s.name == n.plant + ".smoke_limiter_active" || s.name == n.plant + ".w_inj_requested" ||
                          s.name == n.plant + ".w_inj_smoke_max");
    if (s.connected || own || limiter) plan.recorded.push_back(s.name);
  }
  plan.has_drive = std::find(plan.recorded.begin(), plan.recorded.end(), n.plant + "." + signals::M_e) != plan.recorded.end() &&
                   std::all_of(plan.scenarios.begin(), plan.scenarios.end(),
                               [](const ScenarioInputs& in) {
                                 return !in.inputs.t_s.empty() && in.inputs.M_ref_Nm.size() == in.inputs.t_s.size();
                               });
  plan.options = std::move(o);
  return plan;
}

}  // namespace dieselmpc::paper
