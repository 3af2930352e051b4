// A simple in-memory form of an FMI 2.0 modelDescription.xml: what the generator writes,
// what parse_model_description() reads back (from any FMU, not only ours), and what the
// semantic checker inspects. Attribute values keep their XML spelling.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace dieselmpc::md {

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
};

struct SimpleType {
  std::string name;
  std::string type;  // "Real", "Integer", "Boolean", "String", "Enumeration"
  std::string description;
  std::string quantity, unit, display_unit;
  std::optional<double> min, max, nominal;
};

struct ScalarVariable {
  std::string name;
  unsigned value_reference = 0;
  std::string description;
  std::string causality;    // empty = absent (default "local")
  std::string variability;  // empty = absent (default "continuous")
  std::string initial;      // empty = absent
  std::string type;         // element name: Real, Integer, Boolean, String, Enumeration
  std::string declared_type, quantity, unit, display_unit;
  std::optional<double> min, max, nominal;
  std::optional<std::string> start;  // text as written in the XML
  std::optional<unsigned> derivative;
  int line = 0;  // source line when parsed (0 = generated)
};

struct Unknown {
  unsigned index = 0;  // 1-based ScalarVariable index
  std::optional<std::vector<unsigned>> dependencies;  // nullopt = attribute absent
  std::optional<std::vector<std::string>> dependencies_kind;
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
};

struct DefaultExperiment {
  std::optional<double> start_time, stop_time, tolerance, step_size;
};

struct ModelDescription {
  std::string fmi_version = "2.0";
  std::string model_name;
  std::string guid;
  std::string description;
  std::string author;
  std::string version;
  std::string generation_tool;
  std::string generation_date_and_time;
  std::string variable_naming_convention;  // empty = absent (flat)
  std::optional<CoSimulation> co_simulation;
  bool has_model_exchange = false;
  std::vector<UnitDefinition> unit_definitions;
  std::vector<SimpleType> type_definitions;
  std::vector<std::pair<std::string, std::string>> log_categories;  // name, description
  std::optional<DefaultExperiment> default_experiment;
  std::vector<ScalarVariable> variables;
  std::vector<Unknown> outputs, derivatives, initial_unknowns;
};

// One problem found by check_semantics().
struct Finding {
  enum class Severity { error, warning };
  Severity severity = Severity::error;
  std::string where;    // "ScalarVariable 'p_im' (index 3, line 41)", "ModelStructure/Outputs", ...
  std::string message;
};

// The FMI 2.0 rules a strict importer (FMPy's validation, the FMU Compliance Checker) enforces
// beyond the XML schema: causality/variability/initial combinations, start-value rules,
// units, declared types, ModelStructure completeness and order, capability flag consistency.
std::vector<Finding> check_semantics(const ModelDescription& md);
bool has_errors(const std::vector<Finding>& findings);
std::string format_findings(const std::vector<Finding>& findings);

// The XML text (UTF-8, 2-space indentation).
std::string write_xml(const ModelDescription& md);

}  // namespace dieselmpc::md
