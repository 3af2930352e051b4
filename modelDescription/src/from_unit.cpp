#include "dieselmpc/md/from_unit.hpp"

#include <algorithm>
#include <cstdlib>
#include <ctime>
#include <map>
#include <stdexcept>

#include "dieselmpc/fmu/guid.hpp"
#include "dieselmpc/fmu/logger.hpp"
#include "dieselmpc/md/units.hpp"

namespace dieselmpc::md {

namespace {

std::string start_text(const fmu::VariableInfo& v) {
  switch (v.type) {
    case fmu::VarType::real: return fmu::format_real(v.start_real);
    case fmu::VarType::integer: return std::to_string(v.start_integer);
    case fmu::VarType::boolean: return v.start_boolean ? "true" : "false";
    case fmu::VarType::string: return v.start_string;
  }
  return {};
}

VarType var_type(fmu::VarType t) {
  switch (t) {
    case fmu::VarType::real: return VarType::Real;
    case fmu::VarType::integer: return VarType::Integer;
    case fmu::VarType::boolean: return VarType::Boolean;
    case fmu::VarType::string: return VarType::String;
  }
  return VarType::Real;
}

std::string unit_list_hint() {
  std::string s;
  for (auto n : known_unit_names()) {
    if (!s.empty()) s += ' ';
    s += n;
  }
  return s;
}

// Registers `unit` (and, when given, its display unit) in `units`; throws naming `who`.
void use_unit(std::map<std::string, UnitDefinition>& units, const std::string& unit,
              const std::string& display, const std::string& who) {
  if (unit.empty()) {
    if (!display.empty()) throw std::runtime_error(who + ": displayUnit without unit");
    return;
  }
  auto it = units.find(unit);
  if (it == units.end()) {
    auto def = known_unit(unit);
    if (!def)
      throw std::runtime_error(who + ": unit '" + unit +
                               "' is not in the unit table (modelDescription/src/units.cpp); "
                               "known units: " + unit_list_hint());
    it = units.emplace(unit, *def).first;
  }
  if (display.empty() || display == unit) return;
  const auto d = known_unit(display);
  if (!d)
    throw std::runtime_error(who + ": displayUnit '" + display + "' is not in the unit table");
  const auto& bu = *it->second.base_unit;
  const auto& bd = *d->base_unit;
  if (bu.kg != bd.kg || bu.m != bd.m || bu.s != bd.s || bu.A != bd.A || bu.K != bd.K ||
      bu.mol != bd.mol || bu.cd != bd.cd || bu.rad != bd.rad)
    throw std::runtime_error(who + ": displayUnit '" + display + "' has other dimensions than '" +
                             unit + "'");
  for (const auto& existing : it->second.display_units)
    if (existing.name == display) return;
  // SI = fu*u + ou = fd*d + od  =>  d = (fu/fd)*u + (ou-od)/fd
  DisplayUnit du;
  du.name = display;
  du.factor = bu.factor / bd.factor;
  du.offset = (bu.offset - bd.offset) / bd.factor;
  it->second.display_units.push_back(du);
}

std::vector<unsigned> indices_of(const fmu::Declaration& decl, const std::vector<std::string>& names) {
  std::vector<unsigned> out;
  for (const auto& n : names) out.push_back(static_cast<unsigned>(decl.find(n) + 1));
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

ModelDescription from_unit(const fmu::ModelInfo& info, const fmu::Declaration& decl,
                           const std::string& generation_date_and_time) {
  ModelDescription md;
  md.model_name = info.model_name;
  md.guid = fmu::interface_guid(info, decl);
  md.description = info.description;
  md.author = info.author;
  md.version = info.version;
  md.generation_tool = "dieselmpc modelDescription generator";
  md.generation_date_and_time = generation_date_and_time;
  md.variable_naming_convention = "structured";

  CoSimulation cs;
  cs.model_identifier = info.model_identifier;
  cs.needs_execution_tool = false;
  cs.can_handle_variable_communication_step_size = info.can_handle_variable_communication_step_size;
  cs.can_interpolate_inputs = false;
  cs.max_output_derivative_order = 0;
  cs.can_run_asynchronuously = false;
  cs.can_be_instantiated_only_once_per_process = false;
  cs.can_not_use_memory_management_functions = true;  // the adapter never calls them
  cs.can_get_and_set_fmu_state = info.can_get_and_set_fmu_state;
  cs.can_serialize_fmu_state = info.can_get_and_set_fmu_state;
  cs.provides_directional_derivative = false;
  md.co_simulation = cs;

  std::map<std::string, UnitDefinition> units;
  std::map<std::string, const fmu::RealTypeDefinition*> types;
  for (const auto& t : decl.types()) {
    use_unit(units, t.unit, t.display_unit, "TypeDefinition '" + t.name + "'");
    SimpleType st;
    st.name = t.name;
    st.type = VarType::Real;
    st.quantity = t.quantity;
    st.unit = t.unit;
    st.display_unit = t.display_unit;
    st.min = t.min;
    st.max = t.max;
    st.nominal = t.nominal;
    md.type_definitions.push_back(st);
    types[t.name] = &t;
  }

  for (std::size_t i = 0; i < fmu::kLogCategoryNames.size(); ++i)
    md.log_categories.emplace_back(fmu::kLogCategoryNames[i], fmu::kLogCategoryDescriptions[i]);

  const auto& de = info.default_experiment;
  if (de.start_time_s || de.stop_time_s || de.tolerance || de.step_size_s)
    md.default_experiment = DefaultExperiment{de.start_time_s, de.stop_time_s, de.tolerance,
                                              de.step_size_s};

  for (const auto& bv : decl.variables()) {
    const auto& v = bv.info;
    ScalarVariable sv;
    sv.name = v.name;
    sv.value_reference = v.value_reference;
    sv.description = v.description;
    sv.causality = fmu::to_string(v.causality);
    sv.variability = fmu::to_string(v.variability);
    sv.initial = fmu::to_string(v.initial);
    sv.type = var_type(v.type);
    sv.declared_type = v.declared_type;
    sv.unit = v.unit;
    sv.display_unit = v.display_unit;
    sv.min = v.min;
    sv.max = v.max;
    sv.nominal = v.nominal;
    if (v.has_start) sv.start = start_text(v);
    // The unit a variable really has: its own, else its declared type's.
    std::string effective_unit = v.unit;
    std::string effective_display = v.display_unit;
    if (effective_unit.empty() && !v.declared_type.empty()) {
      effective_unit = types.at(v.declared_type)->unit;
      if (effective_display.empty()) effective_display = types.at(v.declared_type)->display_unit;
    }
    use_unit(units, effective_unit, effective_display, "variable '" + v.name + "'");
    sv.index = md.variables.size() + 1;
    md.by_name.emplace(sv.name, md.variables.size());
    md.variables.push_back(std::move(sv));
  }
  for (auto& [name, def] : units) md.unit_definitions.push_back(def);

  const auto& vars = decl.variables();
  for (std::size_t i = 0; i < vars.size(); ++i) {
    const auto& v = vars[i].info;
    const unsigned index = static_cast<unsigned>(i + 1);
    if (v.causality == fmu::Causality::output) {
      Unknown u;
      u.index = index;
      if (v.depends_on) {
        u.dependencies = indices_of(decl, *v.depends_on);
        if (!u.dependencies->empty())
          u.dependencies_kind = std::vector<std::string>(u.dependencies->size(), "dependent");
      }
      md.outputs.push_back(u);
    }
    const bool initial_unknown =
        (v.causality == fmu::Causality::output &&
         (v.initial == fmu::Initial::approx || v.initial == fmu::Initial::calculated)) ||
        v.causality == fmu::Causality::calculated_parameter;
    if (initial_unknown) {
      Unknown u;
      u.index = index;
      if (v.initial_depends_on) {
        u.dependencies = indices_of(decl, *v.initial_depends_on);
        if (!u.dependencies->empty())
          u.dependencies_kind = std::vector<std::string>(u.dependencies->size(), "dependent");
      }
      md.initial_unknowns.push_back(u);
    }
  }
  return md;
}

std::string utc_now_xs() {
  std::time_t t = std::time(nullptr);
  if (const char* sde = std::getenv("SOURCE_DATE_EPOCH")) {
    char* end = nullptr;
    const long long v = std::strtoll(sde, &end, 10);
    if (end != sde && *end == '\0' && v >= 0) t = static_cast<std::time_t>(v);
  }
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace dieselmpc::md
