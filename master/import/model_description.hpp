// The FMI 2.0 modelDescription.xml as the master needs it, parsed with libxml2 (no network, no
// external entities, no DTD). The structures keep the attribute text as written and the source line
// of each element, so that the semantic checker (semantic_rules.hpp) can name where a problem is.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "import/archive.hpp"

namespace dieselmpc::master {

enum class VarType { Real, Integer, Boolean, String, Enumeration };
const char* to_string(VarType t);

struct BaseUnit {
  int kg = 0, m = 0, s = 0, A = 0, K = 0, mol = 0, cd = 0, rad = 0;
  double factor = 1.0, offset = 0.0;
};
struct DisplayUnit {
  std::string name;
  double factor = 1.0, offset = 0.0;
};
struct Unit {
  std::string name;
  std::optional<BaseUnit> base_unit;
  std::vector<DisplayUnit> display_units;
  int line = 0;
};

struct SimpleType {
  std::string name;
  VarType type = VarType::Real;
  std::string unit, display_unit;
  int line = 0;
};

struct ScalarVariable {
  std::string name;
  std::uint32_t value_reference = 0;
  std::string description;
  std::string causality = "local";        // as written (default "local")
  std::string variability = "continuous"; // as written (default "continuous")
  std::string initial;                    // as written; "" when absent
  VarType type = VarType::Real;
  std::string declared_type;
  std::string unit, display_unit;         // own attribute, or "" (see effective_unit)
  std::optional<std::string> start;       // attribute text
  std::optional<double> min, max, nominal;
  std::optional<std::uint32_t> derivative;  // 1-based index of the state variable
  int line = 0;
  std::size_t index = 0;  // 1-based position in ModelVariables
};

struct Unknown {
  std::size_t index = 0;  // 1-based ScalarVariable index
  std::optional<std::vector<std::size_t>> dependencies;  // absent = depends on everything
  std::vector<std::string> dependencies_kind;
  int line = 0;
};

struct CoSimulationCaps {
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
  std::string source;  // file name used in messages
  std::string fmi_version, model_name, guid, description, generation_tool, generation_date_and_time;
  std::string variable_naming_convention = "flat";
  int number_of_event_indicators = 0;
  bool has_model_exchange = false;
  std::optional<CoSimulationCaps> co_simulation;
  std::vector<Unit> units;
  std::vector<SimpleType> types;
  std::vector<std::string> log_categories;
  std::optional<DefaultExperiment> default_experiment;
  std::vector<ScalarVariable> variables;
  std::vector<Unknown> outputs, derivatives, initial_unknowns;
  bool has_model_structure = false;

  // Lookups (by exact name); nullptr when absent.
  const ScalarVariable* find(const std::string& name) const;
  const Unit* find_unit(const std::string& name) const;
  const SimpleType* find_type(const std::string& name) const;
  // The variable's unit, or the one of its declared type; "" when none.
  std::string effective_unit(const ScalarVariable& v) const;
  // The variable's initial attribute, or the FMI 2.0 default for its causality/variability.
  std::string effective_initial(const ScalarVariable& v) const;

  std::map<std::string, std::size_t> by_name;  // name -> position in variables
};

// The FMI 2.0 default for `initial` (table of section 2.2.7); "" when no initial is allowed.
std::string default_initial(const std::string& causality, const std::string& variability);

// Parses modelDescription.xml. Throws ImportError naming file and line for malformed XML, a DTD,
// entity declarations, a wrong root element, an fmiVersion other than 2.0, missing required
// attributes or unreadable values. Structural rules beyond what parsing needs are left to
// check_semantics() so that `dieselmpc check` can report all of them at once.
ModelDescription parse_model_description(const std::filesystem::path& file);
ModelDescription parse_model_description_text(const std::string& xml, const std::string& source);

}  // namespace dieselmpc::master
