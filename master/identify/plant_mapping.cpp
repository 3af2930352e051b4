#include "identify/plant_mapping.hpp"

#include <algorithm>
#include <stdexcept>

#include "import/fmu.hpp"
#include "system/ssp.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::identify {

namespace {
bool is_role(const std::vector<std::string>& roles, const std::string& r) {
  return std::find(roles.begin(), roles.end(), r) != roles.end();
}

std::pair<std::string, std::string> split_entry(const std::string& entry, const char* what) {
  const auto eq = entry.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == entry.size())
    throw std::invalid_argument(std::string(what) + " '" + entry + "': expected key=value");
  return {entry.substr(0, eq), entry.substr(eq + 1)};
}

const master::ScalarVariable& need(const master::ModelDescription& md, const std::string& fmu_label,
                                   const std::string& name, const std::string& causality, const std::string& role) {
  const master::ScalarVariable* v = md.find(name);
  if (!v)
    throw master::SystemError(fmu_label + ": no variable '" + name + "' for the role '" + role +
                              "' (map it with --map " + role + "=<name>)");
  if (v->causality != causality)
    throw master::SystemError(fmu_label + ": variable '" + name + "' (role '" + role + "') has causality " +
                              v->causality + ", the identification needs " + causality);
  if (v->type != master::VarType::Real)
    throw master::SystemError(fmu_label + ": variable '" + name + "' (role '" + role + "') is not a Real");
  return *v;
}
}  // namespace

void add_name_mapping(SystemConfig& cfg, const std::string& entry) {
  auto [role, name] = split_entry(entry, "--map");
  if (!is_role(plant_input_roles(), role) && !is_role(plant_output_roles(), role) &&
      !is_role(emissions_output_roles(), role))
    throw std::invalid_argument("--map '" + entry +
                                "': unknown role (N_e, w_inj, u_egr, u_vgt, p_im, chi_egr, NOx, soot)");
  cfg.names[role] = name;
}

void add_connection(SystemConfig& cfg, const std::string& entry) {
  auto [in, src] = split_entry(entry, "--connect");
  cfg.connect[in] = src;
}

std::string mapped(const SystemConfig& cfg, const std::string& role) {
  auto it = cfg.names.find(role);
  return it == cfg.names.end() ? role : it->second;
}

std::string plant_signal(const SystemConfig& cfg, const std::string& role) {
  return std::string(kPlant) + "." + mapped(cfg, role);
}
std::string emissions_signal(const SystemConfig& cfg, const std::string& role) {
  return std::string(kEmissions) + "." + mapped(cfg, role);
}

namespace {
master::System build(const SystemConfig& cfg, const ControllerConfig* ctrl) {
  for (const auto* p : {&cfg.plant_fmu, &cfg.emissions_fmu})
    if (!std::filesystem::exists(*p))
      throw master::SystemError("FMU '" + p->string() + "' does not exist (build the FMUs or pass --plant/--emissions)");
  if (ctrl && !std::filesystem::exists(ctrl->fmu))
    throw master::SystemError("controller FMU '" + ctrl->fmu.string() + "' does not exist (build HierarchicalMPC_fmu)");
  // Loaded here only to resolve the mapping; build_system loads them again for the run.
  const auto plant = master::Fmu::load(cfg.plant_fmu);
  const auto emis = master::Fmu::load(cfg.emissions_fmu);
  const auto& pmd = plant->model_description();
  const auto& emd = emis->model_description();
  const std::string pl = cfg.plant_fmu.filename().string(), el = cfg.emissions_fmu.filename().string();
  for (const auto& r : plant_input_roles()) need(pmd, pl, mapped(cfg, r), "input", r);
  for (const auto& r : plant_output_roles()) need(pmd, pl, mapped(cfg, r), "output", r);
  for (const auto& r : emissions_output_roles()) need(emd, el, mapped(cfg, r), "output", r);

  master::SystemSpec spec;
  spec.name = spec.system_name = ctrl ? "identify_closed_loop" : "identify";
  spec.file = ctrl ? "identify closed loop (built in code)" : "identify (built in code)";
  // Where each plant command comes from: a system input named by its role, or in closed loop the controller.
  std::map<std::string, std::pair<std::string, std::string>> command;
  for (const auto& r : plant_input_roles()) command[r] = {"", r};
  if (ctrl) {
    command[signals::w_inj] = {kController, signals::w_inj_adj};
    command[signals::u_egr] = {kController, signals::u_egr};
    command[signals::u_vgt] = {kController, signals::u_vgt};
  }
  for (const auto& [role, src] : command)
    if (src.first.empty()) {
      master::SspConnector c;
      c.name = src.second;
      c.kind = "input";
      c.type = master::VarType::Real;
      spec.connectors.push_back(c);
    }
  if (ctrl) {
    master::SspConnector c;
    c.name = signals::w_inj_trg;
    c.kind = "input";
    c.type = master::VarType::Real;
    spec.connectors.push_back(c);
  }
  master::SspComponent p, e;
  p.name = kPlant;
  p.source = cfg.plant_fmu;
  p.source_text = cfg.plant_fmu.string();
  e.name = kEmissions;
  e.source = cfg.emissions_fmu;
  e.source_text = cfg.emissions_fmu.string();
  spec.components = {p, e};
  if (ctrl) {
    master::SspComponent c;
    c.name = kController;
    c.source = ctrl->fmu;
    c.source_text = ctrl->fmu.string();
    if (!ctrl->ssv.empty()) c.parameters = master::parse_ssv(ctrl->ssv);
    spec.components.push_back(c);
  }
  auto connect = [&](const std::string& se, const std::string& sc, const std::string& ee, const std::string& ec) {
    master::SspConnection c;
    c.start_element = se;
    c.start_connector = sc;
    c.end_element = ee;
    c.end_connector = ec;
    spec.connections.push_back(c);
  };
  for (const auto& r : plant_input_roles()) connect(command[r].first, command[r].second, kPlant, mapped(cfg, r));
  for (const auto& [in, src] : cfg.connect)
    if (!emd.find(in)) throw master::SystemError(el + ": --connect names '" + in + "', which is not a variable");
  for (const auto& v : emd.variables) {
    if (v.causality != "input") continue;
    std::string src;
    if (auto it = cfg.connect.find(v.name); it != cfg.connect.end()) src = it->second;
    else src = v.name;
    if (is_role(plant_input_roles(), src) && !(cfg.connect.count(v.name) == 0 && pmd.find(src) &&
                                               pmd.find(src)->causality == "output")) {
      connect(command[src].first, command[src].second, kEmissions, v.name);  // shares the command the plant gets
      continue;
    }
    const master::ScalarVariable* pv = pmd.find(src);
    if (!pv || (pv->causality != "output" && pv->causality != "calculatedParameter"))
      throw master::SystemError(el + ": input '" + v.name + "' has no source: the plant has no output '" + src +
                                "' (feed it with --connect " + v.name + "=<plant output or N_e|w_inj|u_egr|u_vgt>)");
    connect(kPlant, src, kEmissions, v.name);
  }
  std::vector<std::string> params = cfg.params;
  if (ctrl) {
    // The controller's interface is the project's own (DESIGN.md), so its names are not mapped.
    connect("", signals::N_e, kController, signals::N_e);
    connect("", signals::w_inj_trg, kController, signals::w_inj_trg);
    connect(kPlant, mapped(cfg, signals::p_im), kController, signals::p_im);
    connect(kPlant, mapped(cfg, signals::chi_egr), kController, signals::chi_egr);
    connect(kEmissions, mapped(cfg, signals::NOx), kController, signals::NOx);
    connect(kEmissions, mapped(cfg, signals::soot), kController, signals::soot);
    params.insert(params.end(), ctrl->params.begin(), ctrl->params.end());
  }
  return master::build_system(std::move(spec), params);
}
}  // namespace

master::System build_identification_system(const SystemConfig& cfg) { return build(cfg, nullptr); }

master::System build_closed_loop_system(const SystemConfig& cfg, const ControllerConfig& controller) {
  return build(cfg, &controller);
}

}  // namespace dieselmpc::identify
