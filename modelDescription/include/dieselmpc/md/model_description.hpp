// The one in-memory form of an FMI 2.0 modelDescription.xml: what the generator writes, what
// parse_model_description_*() reads back (from any FMU, not only ours: the master's importer and
// `dieselmpc check` use it too), and what the semantic checker inspects. Attribute values keep
// their XML spelling; every parsed element keeps its source line so problems can be located.
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace dieselmpc::md {

enum class VarType { Real, Integer, Boolean, String, Enumeration };
const char* to_string(VarType t);

struct BaseUnit {
  int kg = 0, m = 0, s = 0, A = 0, K = 0, mol = 0, cd = 0, rad = 0;
  double factor = 1.0;
  double offset = 0.0;
};

struct DisplayUnit {
  std::string name;
  double factor = 1.0;
  double offset = 0.0;
};

struct UnitDefinition {
  std::string name;
  std::optional<BaseUnit> base_unit;
  std::vector<DisplayUnit> display_units;
  int line = 0;  // source line when parsed (0 = generated)
};

struct SimpleType {
  std::string name;
  VarType type = VarType::Real;
  std::string description;
  std::string quantity, unit, display_unit;
  std::optional<double> min, max, nominal;
  int line = 0;
};

struct ScalarVariable {
  std::string name;
  unsigned value_reference = 0;
  std::string description;
  // As written; the parser fills in the FMI defaults when the attribute is absent. An empty
  // string (only in hand-built descriptions) also means "absent" to the checker.
  std::string causality = "local";
  std::string variability = "continuous";
  std::string initial;      // empty = absent
  VarType type = VarType::Real;
  std::string declared_type, quantity, unit, display_unit;  // own attributes ("" = absent)
  std::optional<double> min, max, nominal;
  std::optional<std::string> start;  // text as written in the XML
  std::optional<unsigned> derivative;  // 1-based index of the state variable
  int line = 0;  // source line when parsed (0 = generated)
  std::size_t index = 0;  // 1-based position in ModelVariables (set by the parser)
};

struct Unknown {
  std::size_t index = 0;  // 1-based ScalarVariable index
  std::optional<std::vector<unsigned>> dependencies;  // nullopt = absent: depends on everything
  std::vector<std::string> dependencies_kind;          // empty = absent
  int line = 0;
};

struct CoSimulation {
  std::string model_identifier;
  bool needs_execution_tool = false;
  bool can_handle_variable_communication_step_size = false;
  bool can_interpolate_inputs = false;
  int max_output_derivative_order = 0;
  bool can_run_asynchronuously = false;
  bool can_be_instantiated_only_once_per_process = false;
  bool can_not_use_memory_management_functions = false;
  bool can_get_and_set_fmu_state = false;
  bool can_serialize_fmu_state = false;
  bool provides_directional_derivative = false;
  int line = 0;
};

struct DefaultExperiment {
  std::optional<double> start_time, stop_time, tolerance, step_size;
};

struct ModelDescription {
  std::string source;  // file name used in messages ("" = generated)
  std::string fmi_version = "2.0";
  std::string model_name;
  std::string guid;
  std::string description;
  std::string author;
  std::string version;
  std::string generation_tool;
  std::string generation_date_and_time;
  std::string variable_naming_convention;  // empty = absent (flat)
  int number_of_event_indicators = 0;
  std::optional<CoSimulation> co_simulation;
  bool has_model_exchange = false;
  std::vector<UnitDefinition> unit_definitions;
  std::vector<SimpleType> type_definitions;
  std::vector<std::pair<std::string, std::string>> log_categories;  // name, description
  std::optional<DefaultExperiment> default_experiment;
  std::vector<ScalarVariable> variables;
  std::vector<Unknown> outputs, derivatives, initial_unknowns;
  bool has_model_structure = true;  // false only when a parsed file lacks <ModelStructure>

  // Lookups by exact name; nullptr when absent. find() uses by_name when the parser filled it.
  const ScalarVariable* find(const std::string& name) const;
  const UnitDefinition* find_unit(const std::string& name) const;
  const SimpleType* find_type(const std::string& name) const;
  // The variable's unit, or the one of its declared type; "" when none.
  std::string effective_unit(const ScalarVariable& v) const;
  // The variable's initial attribute, or the FMI 2.0 default for its causality/variability.
  std::string effective_initial(const ScalarVariable& v) const;

  std::map<std::string, std::size_t> by_name;  // name -> position in variables (first of duplicates)
};

// The FMI 2.0 default for `initial` (table of section 2.2.7); "" when no initial is allowed.
std::string default_initial(const std::string& causality, const std::string& variability);

// One problem found by check_semantics().
struct Finding {
  enum class Severity { error, warning };
  Severity severity = Severity::error;
  std::string where;    // "ScalarVariable 'p_im' (index 3, line 41)", "ModelStructure/Outputs", ...
  std::string message;
  std::string rule;     // short rule id, e.g. "causality-variability", "start-required"
  int line = 0;         // line in the XML; 0 = not tied to one parsed element
};

// The FMI 2.0 rules a strict importer (FMPy's validation, the FMU Compliance Checker) enforces
// beyond the XML schema (FMI 2.0.x sections 2.2.3-2.2.9): header, capability flags,
// causality/variability/initial combinations, start-value rules, units, declared types,
// ModelStructure completeness and order. No third-party dependency: linked by the generator.
std::vector<Finding> check_semantics(const ModelDescription& md);
// [A-Za-z_][A-Za-z0-9_]*: what a modelIdentifier (the library's file name) must be.
bool is_c_identifier(const std::string& s);
bool has_errors(const std::vector<Finding>& findings);
// "error: <where>: <message>" per line.
std::string format_findings(const std::vector<Finding>& findings);
// "<file>:<line>: error [<rule>]: <where>: <message>" (":<line>" only when known).
std::string format_finding(const std::string& file, const Finding& f);

// The XML text (UTF-8, 2-space indentation).
std::string write_xml(const ModelDescription& md);

}  // namespace dieselmpc::md
