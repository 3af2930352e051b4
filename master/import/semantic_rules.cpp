#include "import/semantic_rules.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <regex>
#include <set>
#include <unordered_map>

namespace dieselmpc::master {

std::string format_problem(const std::string& file, const Problem& p) {
  return file + (p.line > 0 ? ":" + std::to_string(p.line) : "") + ": " +
         (p.severity == Problem::Severity::Error ? "error" : "warning") + " [" + p.rule + "]: " + p.message;
}

namespace {

const std::set<std::string> kCausality{"parameter", "calculatedParameter", "input", "output", "local", "independent"};
const std::set<std::string> kVariability{"constant", "fixed", "tunable", "discrete", "continuous"};
const std::set<std::string> kInitial{"exact", "approx", "calculated"};

// FMI 2.0 section 2.2.7: which causality/variability pairs are legal, and which `initial` each allows.
bool legal_pair(const std::string& c, const std::string& v) {
  if (v == "constant") return c == "output" || c == "local";
  if (v == "fixed" || v == "tunable") return c == "parameter" || c == "calculatedParameter" || c == "local";
  if (v == "discrete") return c == "input" || c == "output" || c == "local";
  if (v == "continuous") return c == "input" || c == "output" || c == "local" || c == "independent";
  return false;
}
std::set<std::string> allowed_initial(const std::string& c, const std::string& v) {
  if (c == "parameter") return {"exact"};
  if (c == "calculatedParameter") return {"calculated", "approx"};
  if (c == "input" || c == "independent") return {};
  if (v == "constant") return {"exact"};
  if (c == "local" && (v == "fixed" || v == "tunable")) return {"calculated", "approx"};
  return {"calculated", "exact", "approx"};
}

bool parses_as(VarType t, const std::string& s) {
  const char* b = s.c_str();
  char* end = nullptr;
  switch (t) {
    case VarType::Real: std::strtod(b, &end); return !s.empty() && *end == '\0';
    case VarType::Integer:
    case VarType::Enumeration: std::strtoll(b, &end, 10); return !s.empty() && *end == '\0';
    case VarType::Boolean: return s == "true" || s == "false" || s == "1" || s == "0";
    case VarType::String: return true;
  }
  return false;
}

}  // namespace

std::vector<Problem> check_semantics(const ModelDescription& md) {
  std::vector<Problem> out;
  auto err = [&](int line, const char* rule, std::string msg) {
    out.push_back({Problem::Severity::Error, line, rule, std::move(msg)});
  };
  auto warn = [&](int line, const char* rule, std::string msg) {
    out.push_back({Problem::Severity::Warning, line, rule, std::move(msg)});
  };

  if (!md.co_simulation) err(0, "co-simulation", "no <CoSimulation> element");
  if (md.variable_naming_convention != "flat" && md.variable_naming_convention != "structured")
    err(0, "naming-convention", "variableNamingConvention=\"" + md.variable_naming_convention + "\"");
  if (!md.generation_date_and_time.empty()) {
    static const std::regex dt(R"(^-?\d{4,}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d+)?(Z|[+-]\d{2}:\d{2})?$)");
    if (!std::regex_match(md.generation_date_and_time, dt))
      err(0, "date-time", "generationDateAndTime=\"" + md.generation_date_and_time + "\" is not an xs:dateTime");
  }
  if (md.number_of_event_indicators < 0) err(0, "event-indicators", "numberOfEventIndicators is negative");
  {
    std::set<std::string> cats;
    for (const auto& c : md.log_categories)
      if (!cats.insert(c).second) err(0, "log-categories", "LogCategories lists '" + c + "' twice");
  }

  // Units and types.
  std::set<std::string> unit_names;
  for (const auto& u : md.units) {
    if (!unit_names.insert(u.name).second) err(u.line, "unit-unique", "unit '" + u.name + "' defined twice");
    if (!u.base_unit) warn(u.line, "unit-base", "unit '" + u.name + "' has no BaseUnit (importers cannot convert it)");
  }
  auto unit_ok = [&](int line, const std::string& who, const std::string& unit, const std::string& display) {
    if (unit.empty()) {
      if (!display.empty()) err(line, "display-unit", who + ": displayUnit=\"" + display + "\" without a unit");
      return;
    }
    const Unit* u = md.find_unit(unit);
    if (!u) {
      err(line, "unit-defined", who + ": unit '" + unit + "' is not defined in UnitDefinitions");
      return;
    }
    if (!display.empty() &&
        std::none_of(u->display_units.begin(), u->display_units.end(), [&](const DisplayUnit& d) { return d.name == display; }))
      err(line, "display-unit", who + ": displayUnit '" + display + "' is not a DisplayUnit of unit '" + unit + "'");
  };
  std::set<std::string> type_names;
  for (const auto& t : md.types) {
    if (!type_names.insert(t.name).second) err(t.line, "type-unique", "SimpleType '" + t.name + "' defined twice");
    unit_ok(t.line, "SimpleType '" + t.name + "'", t.unit, t.display_unit);
  }

  // Variables.
  const std::size_t n = md.variables.size();
  std::unordered_map<std::string, std::size_t> names;
  int independents = 0;
  std::set<std::size_t> states;  // 1-based indices of continuous states (targets of derivative=)
  for (const auto& v : md.variables) {
    const std::string who = "variable '" + v.name + "'";
    if (v.name.empty()) err(v.line, "name", "variable with an empty name");
    if (auto [it, fresh] = names.emplace(v.name, v.index); !fresh)
      err(v.line, "name-unique", who + " is declared twice (first at index " + std::to_string(it->second) + ")");
    bool c_ok = kCausality.count(v.causality) > 0, v_ok = kVariability.count(v.variability) > 0;
    if (!c_ok) err(v.line, "causality", who + ": causality=\"" + v.causality + "\" is not an FMI 2.0 causality");
    if (!v_ok) err(v.line, "variability", who + ": variability=\"" + v.variability + "\" is not an FMI 2.0 variability");
    if (!v.initial.empty() && !kInitial.count(v.initial))
      err(v.line, "initial", who + ": initial=\"" + v.initial + "\" is not exact, approx or calculated");
    if (c_ok && v_ok) {
      if (!legal_pair(v.causality, v.variability)) {
        err(v.line, "causality-variability",
            who + ": causality=\"" + v.causality + "\" with variability=\"" + v.variability + "\" is not allowed");
      } else if (!v.initial.empty() && kInitial.count(v.initial)) {
        auto allowed = allowed_initial(v.causality, v.variability);
        if (!allowed.count(v.initial)) {
          std::string a;
          for (const auto& s : allowed) a += (a.empty() ? "" : ", ") + s;
          err(v.line, "initial",
              who + ": initial=\"" + v.initial + "\" is not allowed for causality=\"" + v.causality +
                  "\", variability=\"" + v.variability + "\" (" + (a.empty() ? "no initial attribute allowed" : "allowed: " + a) + ")");
        }
      }
    }
    if (v.variability == "continuous" && v.type != VarType::Real)
      err(v.line, "continuous-real", who + ": only Real variables may be continuous (" + to_string(v.type) +
                                         " needs variability=\"discrete\", \"fixed\", \"tunable\" or \"constant\")");
    const std::string init = md.effective_initial(v);
    const bool needs_start = init == "exact" || init == "approx" || v.causality == "input" ||
                             (v.causality == "parameter");
    const bool forbids_start = init == "calculated" || v.causality == "independent";
    if (needs_start && !v.start)
      err(v.line, "start-required", who + ": a start value is required (" +
                                        (v.causality == "input" ? std::string("input") : "initial=\"" + init + "\"") + ")");
    if (forbids_start && v.start)
      err(v.line, "start-forbidden", who + ": a start value is not allowed (" +
                                         (v.causality == "independent" ? std::string("independent") : "initial=\"calculated\"") + ")");
    if (v.start && !parses_as(v.type, *v.start))
      err(v.line, "start-type", who + ": start=\"" + *v.start + "\" is not a valid " + to_string(v.type));
    if (v.causality == "independent") {
      ++independents;
      if (v.type != VarType::Real) err(v.line, "independent", who + ": the independent variable must be Real");
    }
    if (v.type == VarType::Enumeration && v.declared_type.empty())
      err(v.line, "declared-type", who + ": an Enumeration needs declaredType");
    if (!v.declared_type.empty()) {
      const SimpleType* t = md.find_type(v.declared_type);
      if (!t) err(v.line, "declared-type", who + ": declaredType '" + v.declared_type + "' is not in TypeDefinitions");
      else if (t->type != v.type)
        err(v.line, "declared-type", who + ": declaredType '" + v.declared_type + "' is " + to_string(t->type) +
                                         ", the variable is " + to_string(v.type));
    }
    if (v.type == VarType::Real) {
      std::string display = v.display_unit;
      if (display.empty() && v.unit.empty() && !v.declared_type.empty())
        if (const auto* t = md.find_type(v.declared_type)) display = t->display_unit;
      unit_ok(v.line, who, md.effective_unit(v), display);
    }
    if (v.min && v.max && *v.min > *v.max) err(v.line, "min-max", who + ": min > max");
    if (v.start && (v.type == VarType::Real || v.type == VarType::Integer) && parses_as(v.type, *v.start)) {
      double s = std::strtod(v.start->c_str(), nullptr);
      if ((v.min && s < *v.min) || (v.max && s > *v.max))
        err(v.line, "start-range", who + ": start=\"" + *v.start + "\" is outside [min, max]");
    }
    if (v.derivative) {
      if (*v.derivative > n) err(v.line, "derivative", who + ": derivative=\"" + std::to_string(*v.derivative) + "\" is out of range");
      else if (md.variables[*v.derivative - 1].type != VarType::Real)
        err(v.line, "derivative", who + ": derivative refers to a non-Real variable");
      else states.insert(*v.derivative);
    }
  }
  if (independents > 1) err(0, "independent", "more than one variable has causality=\"independent\"");

  // ModelStructure.
  if (!md.has_model_structure) err(0, "model-structure", "missing <ModelStructure>");
  auto check_list = [&](const std::vector<Unknown>& list, const char* what, const std::vector<std::size_t>& expected,
                        bool outputs_deps) {
    std::size_t prev = 0;
    std::set<std::size_t> seen;
    for (const auto& u : list) {
      const std::string who = std::string(what) + " Unknown index=\"" + std::to_string(u.index) + "\"";
      if (u.index > n) { err(u.line, "model-structure", who + " is out of range (" + std::to_string(n) + " variables)"); continue; }
      if (!seen.insert(u.index).second) err(u.line, "model-structure", who + " is listed twice");
      else if (u.index < prev) err(u.line, "model-structure", who + " is out of order (indices must be ascending)");
      prev = std::max(prev, u.index);
      if (u.dependencies) {
        if (!u.dependencies_kind.empty() && u.dependencies_kind.size() != u.dependencies->size())
          err(u.line, "dependencies", who + ": dependencies and dependenciesKind differ in length");
        for (std::size_t d : *u.dependencies) {
          if (d > n) { err(u.line, "dependencies", who + ": dependency " + std::to_string(d) + " is out of range"); continue; }
          const auto& dv = md.variables[d - 1];
          if (outputs_deps && !(dv.causality == "input" || dv.causality == "independent" || states.count(d)))
            err(u.line, "dependencies", who + ": depends on '" + dv.name +
                                            "', which is not an input, a continuous state or the independent variable");
          // InitialUnknowns depend on the knowns of Initialization Mode: inputs, the independent
          // variable, and variables with initial="exact" (FMI 2.0, fmi2VariableDependency / 2.2.8).
          if (!outputs_deps && !(dv.causality == "input" || dv.causality == "independent" ||
                                 md.effective_initial(dv) == "exact"))
            err(u.line, "dependencies", who + ": depends on '" + dv.name +
                                            "', which is not known in Initialization Mode (an input, the independent "
                                            "variable or initial=\"exact\")");
        }
      } else if (!u.dependencies_kind.empty()) {
        err(u.line, "dependencies", who + ": dependenciesKind without dependencies");
      }
      static const std::set<std::string> kinds{"dependent", "constant", "fixed", "tunable", "discrete"};
      for (const auto& k : u.dependencies_kind)
        if (!kinds.count(k)) err(u.line, "dependencies", who + ": dependenciesKind \"" + k + "\" is not an FMI 2.0 kind");
    }
    std::set<std::size_t> want(expected.begin(), expected.end());
    for (std::size_t i : want)
      if (!seen.count(i))
        err(0, "model-structure", std::string(what) + " must list '" + md.variables[i - 1].name + "' (index " + std::to_string(i) + ")");
    for (std::size_t i : seen)
      if (i <= n && !want.count(i))
        err(0, "model-structure", std::string(what) + " lists '" + md.variables[i - 1].name + "' (index " +
                                      std::to_string(i) + "), which does not belong there");
  };
  std::vector<std::size_t> outputs, derivs, initial_unknowns;
  for (const auto& v : md.variables) {
    if (v.causality == "output") outputs.push_back(v.index);
    if (v.derivative && *v.derivative <= n) derivs.push_back(v.index);
  }
  std::set<std::size_t> listed_derivs;
  for (const auto& u : md.derivatives) listed_derivs.insert(u.index);
  for (const auto& v : md.variables) {
    const std::string init = md.effective_initial(v);
    const bool calc = init == "approx" || init == "calculated";
    if ((v.causality == "output" && calc) || v.causality == "calculatedParameter" ||
        ((states.count(v.index) || listed_derivs.count(v.index)) && calc))
      initial_unknowns.push_back(v.index);
  }
  check_list(md.outputs, "Outputs", outputs, true);
  check_list(md.derivatives, "Derivatives", derivs, true);
  check_list(md.initial_unknowns, "InitialUnknowns", initial_unknowns, false);
  return out;
}

}  // namespace dieselmpc::master
