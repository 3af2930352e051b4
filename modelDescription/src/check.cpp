#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>
#include <string_view>

#include "dieselmpc/fmu/variable.hpp"
#include "dieselmpc/md/model_description.hpp"

namespace dieselmpc::md {

namespace {

using fmu::Causality;
using fmu::Initial;
using fmu::Variability;

// Every finding carries a short rule id (what `dieselmpc check` prints in brackets and what the
// importer's leniency decides on) and the XML line of the element it is about, when known.
struct Sink {
  std::vector<Finding>& out;
  void error(const char* rule, int line, std::string where, std::string msg) {
    out.push_back({Finding::Severity::error, std::move(where), std::move(msg), rule, line});
  }
  void warning(const char* rule, int line, std::string where, std::string msg) {
    out.push_back({Finding::Severity::warning, std::move(where), std::move(msg), rule, line});
  }
};

// FMI 2.0 section 2.2.7: the causality/variability pairs that are legal whatever `initial` is.
bool legal_pair(Causality c, Variability v) {
  switch (v) {
    case Variability::constant: return c == Causality::output || c == Causality::local;
    case Variability::fixed:
    case Variability::tunable:
      return c == Causality::parameter || c == Causality::calculated_parameter || c == Causality::local;
    case Variability::discrete: return c == Causality::input || c == Causality::output || c == Causality::local;
    case Variability::continuous:
      return c == Causality::input || c == Causality::output || c == Causality::local ||
             c == Causality::independent;
  }
  return false;
}

bool parse_causality(const std::string& s, Causality& c) {
  static const std::pair<const char*, Causality> t[] = {
      {"parameter", Causality::parameter}, {"calculatedParameter", Causality::calculated_parameter},
      {"input", Causality::input},         {"output", Causality::output},
      {"local", Causality::local},         {"independent", Causality::independent}};
  for (const auto& [n, v] : t)
    if (s == n) { c = v; return true; }
  return false;
}
bool parse_variability(const std::string& s, Variability& v) {
  static const std::pair<const char*, Variability> t[] = {
      {"constant", Variability::constant}, {"fixed", Variability::fixed},
      {"tunable", Variability::tunable},   {"discrete", Variability::discrete},
      {"continuous", Variability::continuous}};
  for (const auto& [n, x] : t)
    if (s == n) { v = x; return true; }
  return false;
}
bool parse_initial(const std::string& s, Initial& i) {
  if (s.empty()) { i = Initial::none; return true; }
  if (s == "exact") { i = Initial::exact; return true; }
  if (s == "approx") { i = Initial::approx; return true; }
  if (s == "calculated") { i = Initial::calculated; return true; }
  return false;
}

bool parse_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  while (end && *end && std::isspace(static_cast<unsigned char>(*end))) ++end;
  return end && *end == '\0';
}


// Hand-written scanners instead of std::regex: libstdc++'s regex executor recurses once per
// character, so a 30 000-character attribute overflowed the stack (SIGSEGV). Both run in linear
// time with constant stack.
bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_ident_start(char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; }

// FMI 2.0 structured naming (section 2.2.9), without the quoted-identifier alternative's
// escapes: name := identifier ["[" unsignedInteger {"," unsignedInteger} "]"] {"." ...}
// or der(name[,unsignedInteger]).
bool is_structured_name_body(std::string_view n) {
  std::size_t i = 0;
  for (;;) {
    if (i < n.size() && n[i] == '\'') {  // quoted identifier: anything but ' and backslash
      ++i;
      while (i < n.size() && n[i] != '\'' && n[i] != '\\') ++i;
      if (i >= n.size() || n[i] != '\'') return false;
      ++i;
    } else if (i < n.size() && is_ident_start(n[i])) {
      while (i < n.size() && (is_ident_start(n[i]) || is_digit(n[i]))) ++i;
    } else {
      return false;
    }
    if (i < n.size() && n[i] == '[') {
      do {
        ++i;
        const std::size_t digits_from = i;
        while (i < n.size() && is_digit(n[i])) ++i;
        if (i == digits_from) return false;
      } while (i < n.size() && n[i] == ',');
      if (i >= n.size() || n[i] != ']') return false;
      ++i;
    }
    if (i == n.size()) return true;
    if (n[i] != '.') return false;
    ++i;
  }
}

bool is_structured_name(const std::string& n) {
  std::string_view v(n);
  if (v.size() >= 5 && v.substr(0, 4) == "der(" && v.back() == ')') {
    std::string_view inner = v.substr(4, v.size() - 5);
    // der(name,order): the order is the digits after the last comma, when the rest is a name.
    const std::size_t comma = inner.rfind(',');
    if (comma != std::string_view::npos && comma + 1 < inner.size() &&
        std::all_of(inner.begin() + static_cast<std::ptrdiff_t>(comma) + 1, inner.end(), is_digit) &&
        is_structured_name_body(inner.substr(0, comma)))
      return true;
    if (!inner.empty() && is_structured_name_body(inner)) return true;
  }
  return is_structured_name_body(v);
}

// xs:dateTime: -?YYYY+-MM-DDThh:mm:ss(.s+)?(Z|(+|-)hh:mm)?
bool is_xs_datetime(const std::string& s) {
  std::size_t i = 0;
  auto digits = [&](std::size_t count, int max_value) {
    if (i + count > s.size()) return false;
    int value = 0;
    for (std::size_t k = 0; k < count; ++k) {
      if (!is_digit(s[i + k])) return false;
      value = value * 10 + (s[i + k] - '0');
    }
    i += count;
    return value <= max_value;
  };
  auto literal = [&](char c) { return i < s.size() && s[i++] == c; };
  if (i < s.size() && s[i] == '-') ++i;
  const std::size_t year_from = i;
  while (i < s.size() && is_digit(s[i])) ++i;
  if (i - year_from < 4 || !literal('-')) return false;
  const std::size_t month_at = i;
  if (!digits(2, 12) || s.compare(month_at, 2, "00") == 0 || !literal('-')) return false;
  const std::size_t day_at = i;
  if (!digits(2, 31) || s.compare(day_at, 2, "00") == 0 || !literal('T')) return false;
  if (!digits(2, 23) || !literal(':') || !digits(2, 59) || !literal(':') || !digits(2, 59)) return false;
  if (i < s.size() && s[i] == '.') {
    const std::size_t fraction_from = ++i;
    while (i < s.size() && is_digit(s[i])) ++i;
    if (i == fraction_from) return false;
  }
  if (i == s.size()) return true;
  if (s[i] == 'Z') return i + 1 == s.size();
  if (s[i] != '+' && s[i] != '-') return false;
  ++i;
  return digits(2, 23) && literal(':') && digits(2, 59) && i == s.size();
}

// Attribute text quoted in a message: at most 80 characters, so a hostile 100 MB attribute does
// not become a 100 MB message.
std::string quoted(const std::string& s) {
  constexpr std::size_t kShown = 80;
  if (s.size() <= kShown) return "'" + s + "'";
  return "'" + s.substr(0, kShown) + "...' (" + std::to_string(s.size()) + " characters)";
}

std::string var_where(const ScalarVariable& v, std::size_t index) {
  std::string w = "ScalarVariable " + quoted(v.name) + " (index " + std::to_string(index);
  if (v.line > 0) w += ", line " + std::to_string(v.line);
  return w + ")";
}

}  // namespace

bool is_c_identifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  return std::all_of(s.begin(), s.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

std::vector<Finding> check_semantics(const ModelDescription& md) {
  std::vector<Finding> findings;
  Sink sink{findings};
  const char* const kRoot = "fmiModelDescription";

  if (md.fmi_version != "2.0")
    sink.error("fmi-version", 0, kRoot, "fmiVersion is '" + md.fmi_version + "', expected '2.0'");
  if (md.model_name.empty()) sink.error("model-name", 0, kRoot, "modelName is empty");
  if (md.guid.empty()) sink.error("guid", 0, kRoot, "guid is empty");
  if (!md.generation_date_and_time.empty() && !is_xs_datetime(md.generation_date_and_time))
    sink.error("date-time", 0, kRoot, "generationDateAndTime " + quoted(md.generation_date_and_time) +
                                          " is not an xs:dateTime (e.g. 2024-01-31T12:00:00Z)");
  const bool structured = md.variable_naming_convention == "structured";
  if (!md.variable_naming_convention.empty() && !structured && md.variable_naming_convention != "flat")
    sink.error("naming-convention", 0, kRoot,
               "variableNamingConvention must be flat or structured, not '" + md.variable_naming_convention + "'");
  if (md.number_of_event_indicators < 0)
    sink.error("event-indicators", 0, kRoot, "numberOfEventIndicators is negative");

  if (!md.co_simulation)
    sink.error("co-simulation", 0, kRoot,
               md.has_model_exchange ? "no <CoSimulation> element (Model Exchange only)"
                                     : "no <CoSimulation> element (neither <CoSimulation> nor <ModelExchange> is present)");
  if (md.co_simulation) {
    const auto& cs = *md.co_simulation;
    if (!is_c_identifier(cs.model_identifier))
      sink.error("model-identifier", cs.line, "CoSimulation", "modelIdentifier " + quoted(cs.model_identifier) +
                                     " is not a C identifier (it is the library's file name)");
    if (cs.can_serialize_fmu_state && !cs.can_get_and_set_fmu_state)
      sink.error("capabilities", cs.line, "CoSimulation", "canSerializeFMUstate=true requires canGetAndSetFMUstate=true");
    if (cs.max_output_derivative_order < 0)
      sink.error("capabilities", cs.line, "CoSimulation", "maxOutputDerivativeOrder is negative");
    if (cs.needs_execution_tool)
      sink.warning("capabilities", cs.line, "CoSimulation", "needsExecutionTool=true: most importers cannot provide a tool");
    if (cs.can_be_instantiated_only_once_per_process)
      sink.warning("capabilities", cs.line, "CoSimulation", "canBeInstantiatedOnlyOncePerProcess=true: masters that "
                                   "instantiate several copies will refuse this FMU");
  }

  // Units and types.
  std::map<std::string, const UnitDefinition*> units;
  for (const auto& u : md.unit_definitions) {
    if (!units.emplace(u.name, &u).second)
      sink.error("unit-unique", u.line, "UnitDefinitions", "unit '" + u.name + "' is defined twice");
    if (!u.base_unit)
      sink.warning("unit-base", u.line, "UnitDefinitions", "unit '" + u.name + "' has no BaseUnit (importers cannot "
                                      "convert it)");
    std::set<std::string> dnames;
    for (const auto& d : u.display_units) {
      if (!dnames.insert(d.name).second)
        sink.error("display-unit", u.line, "UnitDefinitions", "unit '" + u.name + "': displayUnit '" + d.name + "' twice");
      if (d.factor == 0.0)
        sink.error("display-unit", u.line, "UnitDefinitions", "unit '" + u.name + "': displayUnit '" + d.name +
                                          "' has factor 0");
    }
  }
  auto check_unit = [&](int line, const std::string& where, const std::string& unit, const std::string& display) {
    if (unit.empty()) {
      if (!display.empty()) sink.error("display-unit", line, where, "displayUnit '" + display + "' without a unit");
      return;
    }
    const auto it = units.find(unit);
    if (it == units.end()) {
      sink.error("unit-defined", line, where, "unit '" + unit + "' is not defined in UnitDefinitions");
      return;
    }
    if (!display.empty() && display != unit) {
      const auto& dus = it->second->display_units;
      if (std::none_of(dus.begin(), dus.end(), [&](const DisplayUnit& d) { return d.name == display; }))
        sink.error("display-unit", line, where, "displayUnit '" + display + "' is not a DisplayUnit of unit '" + unit + "'");
    }
  };
  std::map<std::string, const SimpleType*> types;
  for (const auto& t : md.type_definitions) {
    const std::string where = "TypeDefinitions/SimpleType '" + t.name + "'";
    if (!types.emplace(t.name, &t).second) sink.error("type-unique", t.line, where, "defined twice");
    if (t.type == VarType::Real) check_unit(t.line, where, t.unit, t.display_unit);
    if (t.min && t.max && *t.min > *t.max) sink.error("min-max", t.line, where, "min > max");
  }

  // Log categories.
  std::set<std::string> cats;
  for (const auto& [n, d] : md.log_categories)
    if (!cats.insert(n).second) sink.error("log-categories", 0, "LogCategories", "category '" + n + "' listed twice");

  if (md.default_experiment) {
    const auto& de = *md.default_experiment;
    if (de.start_time && de.stop_time && *de.stop_time < *de.start_time)
      sink.error("default-experiment", 0, "DefaultExperiment", "stopTime < startTime");
    if (de.tolerance && !(*de.tolerance > 0)) sink.error("default-experiment", 0, "DefaultExperiment", "tolerance <= 0");
    if (de.step_size && !(*de.step_size > 0)) sink.error("default-experiment", 0, "DefaultExperiment", "stepSize <= 0");
  }

  // Variables.
  const std::size_t n = md.variables.size();
  std::set<std::string> names;
  std::map<std::pair<VarType, unsigned>, std::size_t> vr_by_type;
  std::vector<Causality> caus(n, Causality::local);
  std::vector<Variability> vari(n, Variability::continuous);
  std::vector<Initial> init(n, Initial::none);
  std::set<unsigned> state_indices;  // targets of derivative=
  int independents = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& v = md.variables[i];
    const std::size_t index = i + 1;
    const int line = v.line;
    const std::string where = var_where(v, index);
    const std::string type = to_string(v.type);
    if (v.name.empty()) sink.error("name", line, where, "empty name");
    if (!names.insert(v.name).second) sink.error("name-unique", line, where, "name is not unique");
    if (structured && !is_structured_name(v.name))
      sink.error("naming-convention", line, where, "name does not follow the structured naming convention");
    const VarType base_type = v.type == VarType::Enumeration ? VarType::Integer : v.type;
    const auto [it, fresh] = vr_by_type.emplace(std::make_pair(base_type, v.value_reference), index);
    if (!fresh) {
      // Aliases share a value reference; FMI 2.0 allows at most one of them to be settable.
      const auto& other = md.variables[it->second - 1];
      if (other.causality == "input" || v.causality == "input" || other.causality == "parameter" ||
          v.causality == "parameter")
        sink.error("value-reference", line, where, "value reference " + std::to_string(v.value_reference) +
                              " is also used by '" + other.name +
                              "' and one of them is an input or parameter");
    }

    // An empty causality/variability (hand-built descriptions) is the attribute's default.
    Causality c = Causality::local;
    Variability var = Variability::continuous;
    if (!v.causality.empty() && !parse_causality(v.causality, c)) {
      sink.error("causality", line, where, "unknown causality '" + v.causality + "'");
      continue;
    }
    if (!v.variability.empty() && !parse_variability(v.variability, var)) {
      sink.error("variability", line, where, "unknown variability '" + v.variability + "'");
      continue;
    }
    Initial in = Initial::none;
    if (!parse_initial(v.initial, in)) {
      sink.error("initial", line, where, "unknown initial '" + v.initial + "'");
      continue;
    }
    const bool initial_given = in != Initial::none;
    if (!initial_given) in = fmu::default_initial(c, var);
    caus[i] = c;
    vari[i] = var;
    init[i] = in;

    if (v.type != VarType::Real && var == Variability::continuous)
      sink.error("continuous-real", line, where, "only Real variables may be continuous (this is " + type +
                            (v.variability.empty() ? ", and variability defaults to continuous" : "") + ")");
    if (!fmu::is_legal_combination(c, var, in))
      sink.error(legal_pair(c, var) ? "initial" : "causality-variability", line, where,
                 "causality=" + std::string(fmu::to_string(c)) + " variability=" + fmu::to_string(var) +
                     " initial=" + (in == Initial::none ? std::string("(none)") : fmu::to_string(in)) +
                     (initial_given ? "" : " (default)") + " is not a legal FMI 2.0 combination");
    if (c == Causality::independent) {
      ++independents;
      if (v.type != VarType::Real) sink.error("independent", line, where, "the independent variable must be Real");
    }

    // Start values.
    const bool needs_start = c == Causality::input || in == Initial::exact || in == Initial::approx;
    const bool forbids_start = in == Initial::calculated || c == Causality::independent;
    if (needs_start && !v.start)
      sink.error("start-required", line, where, std::string("a start value is required (") +
                            (c == Causality::input ? "causality=input" : "initial=" +
                             std::string(fmu::to_string(in))) + ")");
    if (forbids_start && v.start)
      sink.error("start-forbidden", line, where, std::string("a start value is not allowed (") +
                            (c == Causality::independent ? "causality=independent"
                                                         : "initial=calculated") + ")");

    // Type-specific attributes.
    if (v.type == VarType::Real || v.type == VarType::Integer || v.type == VarType::Enumeration) {
      if (v.min && v.max && *v.min > *v.max) sink.error("min-max", line, where, "min > max");
      if (v.start) {
        double s = 0;
        if (!parse_double(*v.start, s)) {
          sink.error("start-type", line, where, "start '" + *v.start + "' is not a number");
        } else {
          if (v.type == VarType::Real && !std::isfinite(s))
            sink.warning("start-type", line, where, "start value is not finite");
          if (v.type != VarType::Real && s != std::floor(s))
            sink.error("start-type", line, where, "start '" + *v.start + "' is not an integer");
          if ((v.min && s < *v.min) || (v.max && s > *v.max))
            sink.error("start-range", line, where, "start " + *v.start + " is outside [min, max]");
        }
      }
    } else if (v.type == VarType::Boolean) {
      if (v.start && *v.start != "true" && *v.start != "false" && *v.start != "1" && *v.start != "0")
        sink.error("start-type", line, where, "Boolean start '" + *v.start + "' is not true/false/1/0");
    }
    if (v.type == VarType::Enumeration && v.declared_type.empty())
      sink.error("declared-type", line, where, "an Enumeration needs declaredType");

    std::string unit = v.unit, display = v.display_unit;
    if (!v.declared_type.empty()) {
      const auto t = types.find(v.declared_type);
      if (t == types.end()) {
        sink.error("declared-type", line, where, "declaredType '" + v.declared_type + "' is not in TypeDefinitions");
      } else {
        if (t->second->type != v.type)
          sink.error("declared-type", line, where, "declaredType '" + v.declared_type + "' is a " +
                                                       to_string(t->second->type) + " type, the variable is " + type);
        if (unit.empty()) unit = t->second->unit;
        if (display.empty() && unit == t->second->unit) display = t->second->display_unit;
      }
    }
    if (v.type == VarType::Real) check_unit(line, where, unit, display);

    if (v.derivative) {
      if (v.type != VarType::Real) sink.error("derivative", line, where, "derivative= on a non-Real variable");
      if (*v.derivative < 1 || *v.derivative > n)
        sink.error("derivative", line, where, "derivative=" + std::to_string(*v.derivative) + " is not a variable index");
      else if (md.variables[*v.derivative - 1].type != VarType::Real)
        sink.error("derivative", line, where, "derivative=" + std::to_string(*v.derivative) +
                                                  " refers to a non-Real variable");
      else
        state_indices.insert(*v.derivative);
    }
  }
  if (independents > 1)
    sink.error("independent", 0, "ModelVariables", "more than one variable has causality=\"independent\"");

  // ModelStructure.
  if (!md.has_model_structure) sink.error("model-structure", 0, kRoot, "missing <ModelStructure>");
  auto check_list = [&](const char* element, const std::vector<Unknown>& list,
                        const std::vector<std::size_t>& expected, bool deps_for_outputs) {
    const std::string where_base = std::string("ModelStructure/") + element;
    std::vector<std::size_t> got;
    for (const auto& u : list) {
      std::string where = where_base + " Unknown index=" + std::to_string(u.index);
      if (u.line > 0) where += " (line " + std::to_string(u.line) + ")";
      got.push_back(u.index);
      if (u.index < 1 || u.index > n) {
        sink.error("model-structure", u.line, where, "index is not a ScalarVariable index (1.." + std::to_string(n) + ")");
        continue;
      }
      if (!u.dependencies_kind.empty() && !u.dependencies)
        sink.error("dependencies", u.line, where, "dependenciesKind without dependencies");
      if (u.dependencies && !u.dependencies_kind.empty() && u.dependencies->size() != u.dependencies_kind.size())
        sink.error("dependencies", u.line, where, "dependencies has " + std::to_string(u.dependencies->size()) +
                              " entries but dependenciesKind has " + std::to_string(u.dependencies_kind.size()));
      if (u.dependencies) {
        std::set<unsigned> seen;
        for (auto d : *u.dependencies) {
          if (d < 1 || d > n) {
            sink.error("dependencies", u.line, where, "dependency " + std::to_string(d) + " is not a variable index");
            continue;
          }
          if (!seen.insert(d).second)
            sink.error("dependencies", u.line, where, "dependency " + std::to_string(d) + " listed twice");
          const auto dc = caus[d - 1];
          const bool is_state = state_indices.count(d) > 0;
          if (deps_for_outputs) {
            // FMI 2.0.4 section 2.2.8 lists the Knowns (inputs, states, independent variable) but does not
            // forbid naming a parameter (the Reference FMUs do; importers accept it): a warning.
            const bool parameter = dc == Causality::parameter || dc == Causality::calculated_parameter;
            if (parameter)
              sink.warning("dependencies", u.line, where, "depends on parameter '" + md.variables[d - 1].name +
                                      "', which is not a Known at communication points (FMI 2.0 lists inputs, "
                                      "states and the independent variable)");
            else if (!(dc == Causality::input || dc == Causality::independent || is_state))
              sink.error("dependencies", u.line, where, "depends on '" + md.variables[d - 1].name +
                                    "', which is neither an input, a state nor the independent variable");
          } else {
            // fmi2ModelDescription.xsd: in Initialization Mode the Knowns are the inputs, the
            // variables with initial="exact" and the independent variable.
            const bool known = dc == Causality::input || dc == Causality::independent ||
                               init[d - 1] == Initial::exact;
            if (!known)
              sink.error("dependencies", u.line, where, "depends on '" + md.variables[d - 1].name +
                                    "', which is not a Known of Initialization Mode (input, "
                                    "initial=\"exact\" variable or the independent variable)");
          }
        }
        if (!std::is_sorted(u.dependencies->begin(), u.dependencies->end()))
          sink.warning("dependencies", u.line, where, "dependencies are not in ascending order");
      }
      static const std::set<std::string> kinds = {"dependent", "constant", "fixed", "tunable", "discrete"};
      for (const auto& k : u.dependencies_kind)
        if (!kinds.count(k)) sink.error("dependencies", u.line, where, "unknown dependenciesKind '" + k + "'");
        else if (!deps_for_outputs && k != "dependent" && k != "constant")
          sink.error("dependencies", u.line, where, "InitialUnknowns allow only dependenciesKind \"dependent\" or "
                            "\"constant\", not \"" + k + "\"");
    }
    for (std::size_t k = 1; k < got.size(); ++k) {
      if (got[k] == got[k - 1])
        sink.error("model-structure", list[k].line, where_base, "index " + std::to_string(got[k]) + " listed twice");
      else if (got[k] < got[k - 1])
        sink.error("model-structure", list[k].line, where_base, "not in ascending index order (" +
                                   std::to_string(got[k - 1]) + " before " + std::to_string(got[k]) + ")");
    }
    std::set<std::size_t> gs(got.begin(), got.end()), es(expected.begin(), expected.end());
    for (auto e : es)
      if (!gs.count(e))
        sink.error("model-structure", 0, where_base, "missing Unknown for '" + md.variables[e - 1].name + "' (index " +
                                   std::to_string(e) + ")");
    for (auto g : gs)
      if (g >= 1 && g <= n && !es.count(g))
        sink.error("model-structure", 0, where_base, "'" + md.variables[g - 1].name + "' (index " + std::to_string(g) +
                                   ") must not be listed here");
  };

  std::set<std::size_t> listed_derivatives;
  for (const auto& u : md.derivatives) listed_derivatives.insert(u.index);
  std::vector<std::size_t> expected_outputs, expected_initial, expected_derivatives;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t index = i + 1;
    const auto& v = md.variables[i];
    if (caus[i] == Causality::output) expected_outputs.push_back(index);
    if (v.derivative) expected_derivatives.push_back(index);
    const bool calc_or_approx = init[i] == Initial::approx || init[i] == Initial::calculated;
    const bool state_or_derivative =
        v.derivative || state_indices.count(static_cast<unsigned>(index)) || listed_derivatives.count(index);
    if ((caus[i] == Causality::output && calc_or_approx) || caus[i] == Causality::calculated_parameter ||
        (state_or_derivative && calc_or_approx))
      expected_initial.push_back(index);
  }
  check_list("Outputs", md.outputs, expected_outputs, true);
  check_list("Derivatives", md.derivatives, expected_derivatives, true);
  check_list("InitialUnknowns", md.initial_unknowns, expected_initial, false);
  return findings;
}

bool has_errors(const std::vector<Finding>& findings) {
  return std::any_of(findings.begin(), findings.end(),
                     [](const Finding& f) { return f.severity == Finding::Severity::error; });
}

std::string format_findings(const std::vector<Finding>& findings) {
  std::ostringstream os;
  for (const auto& f : findings)
    os << (f.severity == Finding::Severity::error ? "error: " : "warning: ") << f.where << ": "
       << f.message << '\n';
  return os.str();
}

std::string format_finding(const std::string& file, const Finding& f) {
  return file + (f.line > 0 ? ":" + std::to_string(f.line) : "") + ": " +
         (f.severity == Finding::Severity::error ? "error" : "warning") + " [" + f.rule + "]: " + f.where + ": " +
         f.message;
}

}  // namespace dieselmpc::md
