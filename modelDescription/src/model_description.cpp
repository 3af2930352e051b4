#include "dieselmpc/md/model_description.hpp"

namespace dieselmpc::md {

const char* to_string(VarType t) {
  switch (t) {
    case VarType::Real: return "Real";
    case VarType::Integer: return "Integer";
    case VarType::Boolean: return "Boolean";
    case VarType::String: return "String";
    case VarType::Enumeration: return "Enumeration";
  }
  return "?";
}

const ScalarVariable* ModelDescription::find(const std::string& name) const {
  if (!by_name.empty()) {
    auto it = by_name.find(name);
    return it == by_name.end() || it->second >= variables.size() ? nullptr : &variables[it->second];
  }
  for (const auto& v : variables)
    if (v.name == name) return &v;
  return nullptr;
}
const UnitDefinition* ModelDescription::find_unit(const std::string& name) const {
  for (const auto& u : unit_definitions)
    if (u.name == name) return &u;
  return nullptr;
}
const SimpleType* ModelDescription::find_type(const std::string& name) const {
  for (const auto& t : type_definitions)
    if (t.name == name) return &t;
  return nullptr;
}
std::string ModelDescription::effective_unit(const ScalarVariable& v) const {
  if (!v.unit.empty()) return v.unit;
  if (!v.declared_type.empty())
    if (const auto* t = find_type(v.declared_type)) return t->unit;
  return "";
}

std::string default_initial(const std::string& causality, const std::string& variability) {
  // FMI 2.0 section 2.2.7, the table of defaults for `initial` ("" = the attribute's default).
  const std::string& c = causality.empty() ? std::string("local") : causality;
  const std::string& v = variability.empty() ? std::string("continuous") : variability;
  if (c == "parameter") return "exact";
  if (c == "calculatedParameter") return "calculated";
  if (c == "input" || c == "independent") return "";
  if (v == "constant") return "exact";  // output or local
  if (c == "output" || c == "local") return "calculated";
  return "";
}

std::string ModelDescription::effective_initial(const ScalarVariable& v) const {
  return v.initial.empty() ? default_initial(v.causality, v.variability) : v.initial;
}

}  // namespace dieselmpc::md
