// Variable declarations: a unit declares each FMI variable once, bound to one of its members.
// The adapter reads and writes the members through these bindings; the modelDescription
// generator writes the XML from the same list, and the GUID is derived from it.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace dieselmpc::fmu {

enum class VarType { real, integer, boolean, string };
enum class Causality { parameter, calculated_parameter, input, output, local, independent };
enum class Variability { constant, fixed, tunable, discrete, continuous };
// `none` = the attribute is absent (required for inputs and independent variables).
enum class Initial { none, exact, approx, calculated };

const char* to_string(VarType t);
const char* to_string(Causality c);         // the XML spelling: "calculatedParameter", ...
const char* to_string(Variability v);
const char* to_string(Initial i);           // "" for none

// Thrown when a declaration breaks the FMI 2.0 rules (illegal combination, unknown dependency...).
class DeclarationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A pointer to the bound member. The unit owns the storage; it must outlive the instance.
using VariableRef = std::variant<double*, std::int32_t*, bool*, std::string*>;

// Everything the model description says about one ScalarVariable (no pointers).
struct VariableInfo {
  std::string name;
  std::string description;
  VarType type = VarType::real;
  Causality causality = Causality::local;
  Variability variability = Variability::continuous;
  Initial initial = Initial::none;
  unsigned value_reference = 0;  // assigned by Declaration, unique across all types
  std::string unit;              // Real only; must be in the generator's unit table
  std::string display_unit;      // Real only; optional
  std::string declared_type;     // name of a TypeDefinition declared with Declaration::real_type
  std::optional<double> min, max, nominal;  // Real and Integer (Integer uses integral values)
  bool has_start = false;        // true where FMI 2.0 requires or allows a start value
  double start_real = 0.0;
  std::int32_t start_integer = 0;
  bool start_boolean = false;
  std::string start_string;
  // Outputs: the inputs this output depends on directly (names). nullopt = "depends on all"
  // (the dependencies attribute is omitted); an empty list = depends on no input.
  std::optional<std::vector<std::string>> depends_on;
  // InitialUnknowns: what the value at the end of initialization depends on (inputs and
  // exact/approx parameters). nullopt = attribute omitted (= depends on all knowns).
  std::optional<std::vector<std::string>> initial_depends_on;
};

// A Real TypeDefinition, for quantities that share unit and limits (e.g. "Pressure_kPa").
struct RealTypeDefinition {
  std::string name;
  std::string quantity;
  std::string unit;
  std::string display_unit;
  std::optional<double> min, max, nominal;
};

struct BoundVariable {
  VariableInfo info;
  VariableRef ref;
};

class Declaration;

// Fluent setter for one declared variable, returned by Declaration::real() etc.
// The start value is the bound member's value at declaration time: initialise members with
// their start values in the unit's constructor.
class VariableBuilder {
 public:
  VariableBuilder(Declaration& d, std::size_t index) : decl_(&d), index_(index) {}

  // Shorthands that set causality, variability and initial together (the usual combinations).
  VariableBuilder& parameter();              // parameter, fixed, exact
  VariableBuilder& tunable_parameter();      // parameter, tunable, exact
  VariableBuilder& calculated_parameter();   // calculatedParameter, fixed, calculated
  VariableBuilder& input();                  // input, continuous (Real) / discrete, no initial
  VariableBuilder& output();                 // output, continuous (Real) / discrete, calculated
  VariableBuilder& local();                  // local, continuous (Real) / discrete, calculated

  VariableBuilder& causality(Causality c);
  VariableBuilder& variability(Variability v);
  VariableBuilder& initial(Initial i);
  VariableBuilder& description(std::string text);
  VariableBuilder& unit(std::string u);
  VariableBuilder& display_unit(std::string u);
  VariableBuilder& declared_type(std::string type_name);
  VariableBuilder& min(double v);
  VariableBuilder& max(double v);
  VariableBuilder& range(double lo, double hi) { return min(lo).max(hi); }
  VariableBuilder& nominal(double v);
  VariableBuilder& depends_on(std::vector<std::string> input_names);
  VariableBuilder& depends_on_nothing() { return depends_on({}); }
  VariableBuilder& initial_depends_on(std::vector<std::string> names);

 private:
  VariableInfo& info();
  Declaration* decl_;
  std::size_t index_;
};

// The list a unit fills in Unit::declare(). Value references are assigned in declaration
// order (0, 1, 2, ...), which is also the ScalarVariable order of the model description.
class Declaration {
 public:
  VariableBuilder real(std::string name, double& member);
  VariableBuilder integer(std::string name, std::int32_t& member);
  VariableBuilder boolean(std::string name, bool& member);
  VariableBuilder string(std::string name, std::string& member);
  void real_type(RealTypeDefinition type);

  // Checks every FMI 2.0 rule that can be checked on the declaration alone, resolves start
  // values from the members, and throws DeclarationError naming the variable otherwise.
  // Called by the adapter and the generator after Unit::declare().
  void finalize();

  const std::vector<BoundVariable>& variables() const { return vars_; }
  std::vector<BoundVariable>& variables() { return vars_; }
  const std::vector<RealTypeDefinition>& types() const { return types_; }
  // Index of the variable with that name, or npos.
  std::size_t find(const std::string& name) const;
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);

 private:
  friend class VariableBuilder;
  VariableBuilder add(std::string name, VarType t, VariableRef ref);
  std::vector<BoundVariable> vars_;
  std::vector<RealTypeDefinition> types_;
  bool finalized_ = false;
};

// True when FMI 2.0 allows this causality/variability/initial combination (spec table 2.2.7).
bool is_legal_combination(Causality c, Variability v, Initial i);
// The default `initial` FMI 2.0 assumes when the attribute is absent (Initial::none if none applies).
Initial default_initial(Causality c, Variability v);

}  // namespace dieselmpc::fmu
