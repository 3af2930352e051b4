#include <cstdio>
#include <sstream>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::md {

namespace {

std::string esc(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\n': o += "&#10;"; break;
      case '\t': o += "&#9;"; break;
      case '\r': o += "&#13;"; break;
      default: o += c;
    }
  }
  return o;
}

const char* b(bool v) { return v ? "true" : "false"; }

void attr(std::ostringstream& os, const char* name, const std::string& value) {
  if (!value.empty()) os << ' ' << name << "=\"" << esc(value) << '"';
}
void attr(std::ostringstream& os, const char* name, const std::optional<double>& value) {
  if (value) os << ' ' << name << "=\"" << text::general(*value, 17) << '"';
}

std::string index_list(const std::vector<unsigned>& v) {
  std::string s;
  for (auto i : v) {
    if (!s.empty()) s += ' ';
    s += std::to_string(i);
  }
  return s;
}

void unknowns(std::ostringstream& os, const char* element, const std::vector<Unknown>& list) {
  if (list.empty()) return;
  os << "    <" << element << ">\n";
  for (const auto& u : list) {
    os << "      <Unknown index=\"" << u.index << '"';
    if (u.dependencies) os << " dependencies=\"" << index_list(*u.dependencies) << '"';
    if (!u.dependencies_kind.empty()) {
      std::string k;
      for (const auto& s : u.dependencies_kind) {
        if (!k.empty()) k += ' ';
        k += s;
      }
      os << " dependenciesKind=\"" << k << '"';
    }
    os << "/>\n";
  }
  os << "    </" << element << ">\n";
}

}  // namespace

std::string write_xml(const ModelDescription& md) {
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  os << "<fmiModelDescription";
  attr(os, "fmiVersion", md.fmi_version);
  attr(os, "modelName", md.model_name);
  attr(os, "guid", md.guid);
  attr(os, "description", md.description);
  attr(os, "author", md.author);
  attr(os, "version", md.version);
  attr(os, "generationTool", md.generation_tool);
  attr(os, "generationDateAndTime", md.generation_date_and_time);
  attr(os, "variableNamingConvention", md.variable_naming_convention);
  os << " numberOfEventIndicators=\"0\">\n";

  if (md.co_simulation) {
    const auto& cs = *md.co_simulation;
    os << "  <CoSimulation";
    attr(os, "modelIdentifier", cs.model_identifier);
    os << " needsExecutionTool=\"" << b(cs.needs_execution_tool) << '"'
       << " canHandleVariableCommunicationStepSize=\""
       << b(cs.can_handle_variable_communication_step_size) << '"'
       << " canInterpolateInputs=\"" << b(cs.can_interpolate_inputs) << '"'
       << " maxOutputDerivativeOrder=\"" << cs.max_output_derivative_order << '"'
       << " canRunAsynchronuously=\"" << b(cs.can_run_asynchronuously) << '"'
       << " canBeInstantiatedOnlyOncePerProcess=\""
       << b(cs.can_be_instantiated_only_once_per_process) << '"'
       << " canNotUseMemoryManagementFunctions=\"" << b(cs.can_not_use_memory_management_functions)
       << '"' << " canGetAndSetFMUstate=\"" << b(cs.can_get_and_set_fmu_state) << '"'
       << " canSerializeFMUstate=\"" << b(cs.can_serialize_fmu_state) << '"'
       << " providesDirectionalDerivative=\"" << b(cs.provides_directional_derivative) << "\"/>\n";
  }

  if (!md.unit_definitions.empty()) {
    os << "  <UnitDefinitions>\n";
    for (const auto& u : md.unit_definitions) {
      os << "    <Unit name=\"" << esc(u.name) << '"';
      if (!u.base_unit && u.display_units.empty()) {
        os << "/>\n";
        continue;
      }
      os << ">\n";
      if (u.base_unit) {
        const auto& bu = *u.base_unit;
        os << "      <BaseUnit";
        const std::pair<const char*, int> exps[] = {{"kg", bu.kg}, {"m", bu.m},   {"s", bu.s},
                                                    {"A", bu.A},   {"K", bu.K},   {"mol", bu.mol},
                                                    {"cd", bu.cd}, {"rad", bu.rad}};
        for (const auto& [n, e] : exps)
          if (e != 0) os << ' ' << n << "=\"" << e << '"';
        if (bu.factor != 1.0) os << " factor=\"" << text::general(bu.factor, 17) << '"';
        if (bu.offset != 0.0) os << " offset=\"" << text::general(bu.offset, 17) << '"';
        os << "/>\n";
      }
      for (const auto& d : u.display_units) {
        os << "      <DisplayUnit name=\"" << esc(d.name) << '"';
        if (d.factor != 1.0) os << " factor=\"" << text::general(d.factor, 17) << '"';
        if (d.offset != 0.0) os << " offset=\"" << text::general(d.offset, 17) << '"';
        os << "/>\n";
      }
      os << "    </Unit>\n";
    }
    os << "  </UnitDefinitions>\n";
  }

  if (!md.type_definitions.empty()) {
    os << "  <TypeDefinitions>\n";
    for (const auto& t : md.type_definitions) {
      os << "    <SimpleType name=\"" << esc(t.name) << '"';
      attr(os, "description", t.description);
      os << ">\n      <" << to_string(t.type);
      attr(os, "quantity", t.quantity);
      attr(os, "unit", t.unit);
      attr(os, "displayUnit", t.display_unit);
      attr(os, "min", t.min);
      attr(os, "max", t.max);
      attr(os, "nominal", t.nominal);
      os << "/>\n    </SimpleType>\n";
    }
    os << "  </TypeDefinitions>\n";
  }

  if (!md.log_categories.empty()) {
    os << "  <LogCategories>\n";
    for (const auto& [n, d] : md.log_categories) {
      os << "    <Category name=\"" << esc(n) << '"';
      attr(os, "description", d);
      os << "/>\n";
    }
    os << "  </LogCategories>\n";
  }

  if (md.default_experiment) {
    const auto& de = *md.default_experiment;
    os << "  <DefaultExperiment";
    attr(os, "startTime", de.start_time);
    attr(os, "stopTime", de.stop_time);
    attr(os, "tolerance", de.tolerance);
    attr(os, "stepSize", de.step_size);
    os << "/>\n";
  }

  os << "  <ModelVariables>\n";
  std::size_t index = 0;
  for (const auto& v : md.variables) {
    ++index;
    os << "    <!-- index " << index << " -->\n";
    os << "    <ScalarVariable name=\"" << esc(v.name) << "\" valueReference=\""
       << v.value_reference << '"';
    attr(os, "description", v.description);
    attr(os, "causality", v.causality);
    attr(os, "variability", v.variability);
    attr(os, "initial", v.initial);
    os << ">\n      <" << to_string(v.type);
    attr(os, "declaredType", v.declared_type);
    attr(os, "quantity", v.quantity);
    attr(os, "unit", v.unit);
    attr(os, "displayUnit", v.display_unit);
    attr(os, "min", v.min);
    attr(os, "max", v.max);
    attr(os, "nominal", v.nominal);
    if (v.start) os << " start=\"" << esc(*v.start) << '"';
    if (v.derivative) os << " derivative=\"" << *v.derivative << '"';
    os << "/>\n    </ScalarVariable>\n";
  }
  os << "  </ModelVariables>\n";

  os << "  <ModelStructure>\n";
  unknowns(os, "Outputs", md.outputs);
  unknowns(os, "Derivatives", md.derivatives);
  unknowns(os, "InitialUnknowns", md.initial_unknowns);
  os << "  </ModelStructure>\n";
  os << "</fmiModelDescription>\n";
  return os.str();
}

}  // namespace dieselmpc::md
