#include "dieselmpc/identify/plant_mapping.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <stdexcept>

#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/system/ssp.hpp"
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
      !is_role(emissions_output_roles(), role) && !is_role(plant_applied_roles(), role) && role != plant_lambda_role())
    throw std::invalid_argument("--map '" + entry +
                                "': unknown role (N_e, w_inj, u_egr, u_vgt, p_im, chi_egr, NOx, soot, w_inj_used, "
                                "u_egr_eff, u_vgt_eff, lambda_O)");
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
std::string applied_signal(const master::System& sys, const SystemConfig& cfg, const std::string& role) {
  const auto c = sys.find_component(kPlant);
  if (!c) return {};
  const master::ScalarVariable* v = sys.components()[*c].fmu->model_description().find(mapped(cfg, role));
  return v && v->causality == "output" && v->type == master::VarType::Real ? plant_signal(cfg, role) : "";
}
std::string emissions_signal(const SystemConfig& cfg, const std::string& role) {
  return std::string(kEmissions) + "." + mapped(cfg, role);
}

namespace {
// The mapped variables exist with the right causality (errors name the FMU, the role and the variable);
// returns the two FMUs, loaded here only to resolve the mapping (build_system loads them again for the run).
std::pair<std::shared_ptr<master::Fmu>, std::shared_ptr<master::Fmu>> check_mapping(const SystemConfig& cfg) {
  for (const auto* p : {&cfg.plant_fmu, &cfg.emissions_fmu})
    if (!std::filesystem::exists(*p))
      throw master::SystemError("FMU '" + p->string() + "' does not exist (build the FMUs or pass --plant/--emissions)");
  auto plant = master::Fmu::load(cfg.plant_fmu);
  auto emis = master::Fmu::load(cfg.emissions_fmu);
  const std::string pl = cfg.plant_fmu.filename().string(), el = cfg.emissions_fmu.filename().string();
  for (const auto& r : plant_input_roles()) need(plant->model_description(), pl, mapped(cfg, r), "input", r);
  for (const auto& r : plant_output_roles()) need(plant->model_description(), pl, mapped(cfg, r), "output", r);
  for (const auto& r : emissions_output_roles()) need(emis->model_description(), el, mapped(cfg, r), "output", r);
  for (const auto& [in, src] : cfg.connect)
    if (!emis->model_description().find(in))
      throw master::SystemError(el + ": --connect names '" + in + "', which is not a variable");
  return {plant, emis};
}

// Where a plant-input role's command comes from: a system input named by the role (open loop), or in the
// closed loop the controller for the fuel and the two actuators.
std::pair<std::string, std::string> command_of(const std::string& role, bool closed) {
  if (closed && role == signals::w_inj) return {kController, signals::w_inj_adj};
  if (closed && (role == signals::u_egr || role == signals::u_vgt)) return {kController, role};
  return {"", role};
}

// The source of an emissions input in the identification system: an explicit --connect, the plant output
// of the same name, or - when its name is a plant-input role - the command the plant receives.
std::pair<std::string, std::string> emissions_source(const SystemConfig& cfg, const master::ModelDescription& pmd,
                                                     const std::string& emissions_label, const std::string& input,
                                                     bool closed) {
  std::string src;
  if (auto it = cfg.connect.find(input); it != cfg.connect.end()) src = it->second;
  else src = input;
  if (is_role(plant_input_roles(), src) &&
      !(cfg.connect.count(input) == 0 && pmd.find(src) && pmd.find(src)->causality == "output"))
    return command_of(src, closed);  // shares the command the plant gets
  const master::ScalarVariable* pv = pmd.find(src);
  if (!pv || (pv->causality != "output" && pv->causality != "calculatedParameter"))
    throw master::SystemError(emissions_label + ": input '" + input + "' has no source: the plant has no output '" + src +
                              "' (feed it with --connect " + input + "=<plant output or N_e|w_inj|u_egr|u_vgt>)");
  return {kPlant, src};
}

master::SspConnection connection(const std::string& se, const std::string& sc, const std::string& ee,
                                 const std::string& ec) {
  master::SspConnection c;
  c.start_element = se;
  c.start_connector = sc;
  c.end_element = ee;
  c.end_connector = ec;
  return c;
}
}  // namespace

master::System build_identification_system(const SystemConfig& cfg) {
  const auto [plant, emis] = check_mapping(cfg);
  const auto& pmd = plant->model_description();
  const auto& emd = emis->model_description();
  master::SystemSpec spec;
  spec.name = spec.system_name = "identify";
  spec.file = "identify (built in code)";
  std::vector<std::string> inputs = plant_input_roles();
  std::sort(inputs.begin(), inputs.end());  // the system inputs in the order they always had
  for (const auto& r : inputs) {
    master::SspConnector c;
    c.name = r;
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
  for (const auto& r : plant_input_roles()) spec.connections.push_back(connection("", r, kPlant, mapped(cfg, r)));
  const std::string el = cfg.emissions_fmu.filename().string();
  for (const auto& v : emd.variables) {
    if (v.causality != "input") continue;
    const auto [se, sc] = emissions_source(cfg, pmd, el, v.name, false);
    spec.connections.push_back(connection(se, sc, kEmissions, v.name));
  }
  return master::build_system(std::move(spec), cfg.params);
}

std::filesystem::path default_closed_loop_system() {
  return datadir::resources_dir() / "systems" / "closed_loop.ssd";
}

master::System build_closed_loop_system(const SystemConfig& cfg, const ControllerConfig& ctrl) {
  const auto [plant, emis] = check_mapping(cfg);
  if (!std::filesystem::exists(ctrl.fmu))
    throw master::SystemError("controller FMU '" + ctrl.fmu.string() + "' does not exist (build HierarchicalMPC_fmu)");
  const std::filesystem::path file = ctrl.system.empty() ? default_closed_loop_system() : ctrl.system;
  master::SystemSpec spec = master::parse_ssd(file);
  // The file's components in their roles here; the others (the physics model's second opinion) must feed none
  // of them and are left out of the validation.
  const std::map<std::string, std::string> role{{ctrl.plant_component, kPlant},
                                                 {ctrl.emissions_component, kEmissions},
                                                 {ctrl.controller_component, kController}};
  for (const auto& [name, r] : role) {
    bool found = false;
    for (const auto& c : spec.components) found = found || c.name == name;
    if (!found) throw master::SystemError(file.string() + ": no component '" + name + "' (the " + r + " of the loop)");
  }
  std::vector<master::SspComponent> kept;
  for (auto& c : spec.components) {
    const auto it = role.find(c.name);
    if (it == role.end()) continue;
    c.name = it->second;
    if (c.name == kPlant) c.source = cfg.plant_fmu;
    else if (c.name == kEmissions) c.source = cfg.emissions_fmu;
    else {
      c.source = ctrl.fmu;
      c.parameters = ctrl.ssv.empty() ? std::vector<master::ParameterValue>{} : master::parse_ssv(ctrl.ssv);
    }
    c.source_text = c.source.string();
    kept.push_back(std::move(c));
  }
  spec.components = std::move(kept);
  std::vector<master::SspConnection> connections;
  for (auto c : spec.connections) {
    auto rename = [&](std::string& element) {
      if (element.empty()) return true;
      const auto it = role.find(element);
      if (it == role.end()) return false;
      element = it->second;
      return true;
    };
    const bool from_loop = rename(c.start_element), to_loop = rename(c.end_element);
    if (!to_loop) continue;  // into a component left out
    if (!from_loop)
      throw master::SystemError(file.string() + ":" + std::to_string(c.line) + ": " + c.start_name() +
                                " feeds the loop from a component that is not the plant, emissions or controller");
    // The plant's variables under the mapped names; the other FMUs' interfaces are the project's own.
    if (c.start_element == kPlant && (is_role(plant_output_roles(), c.start_connector)))
      c.start_connector = mapped(cfg, c.start_connector);
    if (c.end_element == kPlant && is_role(plant_input_roles(), c.end_connector)) c.end_connector = mapped(cfg, c.end_connector);
    if (c.start_element == kEmissions && is_role(emissions_output_roles(), c.start_connector))
      c.start_connector = mapped(cfg, c.start_connector);
    // An explicit --connect replaces the file's source of that emissions input; an emissions FMU other than the
    // file's keeps only the file's connections into inputs it has.
    if (c.end_element == kEmissions &&
        (cfg.connect.count(c.end_connector) || !emis->model_description().find(c.end_connector)))
      continue;
    connections.push_back(std::move(c));
  }
  // Every emissions input the file does not feed (or --connect names): by the identification system's rule.
  for (const auto& v : emis->model_description().variables) {
    if (v.causality != "input") continue;
    bool fed = false;
    for (const auto& c : connections) fed = fed || (c.end_element == kEmissions && c.end_connector == v.name);
    if (fed) continue;
    const auto [se, sc] =
        emissions_source(cfg, plant->model_description(), cfg.emissions_fmu.filename().string(), v.name, true);
    connections.push_back(connection(se, sc, kEmissions, v.name));
  }
  spec.connections = std::move(connections);
  std::vector<std::string> params = cfg.params;
  params.insert(params.end(), ctrl.params.begin(), ctrl.params.end());
  return master::build_system(std::move(spec), params);
}

}  // namespace dieselmpc::identify
