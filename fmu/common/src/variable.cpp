#include "dieselmpc/fmu/variable.hpp"

#include <cctype>
#include <cmath>
#include <set>

namespace dieselmpc::fmu {

const char* to_string(VarType t) {
  switch (t) {
    case VarType::real: return "Real";
    case VarType::integer: return "Integer";
    case VarType::boolean: return "Boolean";
    case VarType::string: return "String";
  }
  return "?";
}

const char* to_string(Causality c) {
  switch (c) {
    case Causality::parameter: return "parameter";
    case Causality::calculated_parameter: return "calculatedParameter";
    case Causality::input: return "input";
    case Causality::output: return "output";
    case Causality::local: return "local";
    case Causality::independent: return "independent";
  }
  return "?";
}

const char* to_string(Variability v) {
  switch (v) {
    case Variability::constant: return "constant";
    case Variability::fixed: return "fixed";
    case Variability::tunable: return "tunable";
    case Variability::discrete: return "discrete";
    case Variability::continuous: return "continuous";
  }
  return "?";
}

const char* to_string(Initial i) {
  switch (i) {
    case Initial::none: return "";
    case Initial::exact: return "exact";
    case Initial::approx: return "approx";
    case Initial::calculated: return "calculated";
  }
  return "?";
}

// FMI 2.0 section 2.2.7, the causality x variability table and the initial sets A..E.
bool is_legal_combination(Causality c, Variability v, Initial i) {
  using C = Causality;
  using V = Variability;
  using I = Initial;
  const bool set_A_B = (i == I::exact);
  const bool set_C = (i == I::calculated || i == I::approx);
  const bool set_D = (i == I::none);
  const bool set_E = (i == I::calculated || i == I::exact || i == I::approx);
  switch (c) {
    case C::parameter:
      return (v == V::fixed || v == V::tunable) && set_A_B;
    case C::calculated_parameter:
      return (v == V::fixed || v == V::tunable) && set_C;
    case C::input:
      return (v == V::discrete || v == V::continuous) && set_D;
    case C::output:
      if (v == V::constant) return set_A_B;
      return (v == V::discrete || v == V::continuous) && set_E;
    case C::local:
      if (v == V::constant) return set_A_B;
      if (v == V::fixed || v == V::tunable) return set_C;
      return set_E;
    case C::independent:
      return v == V::continuous && set_D;
  }
  return false;
}

Initial default_initial(Causality c, Variability v) {
  using C = Causality;
  using V = Variability;
  switch (c) {
    case C::parameter: return Initial::exact;
    case C::calculated_parameter: return Initial::calculated;
    case C::input:
    case C::independent: return Initial::none;
    case C::output:
    case C::local:
      if (v == V::constant) return Initial::exact;
      return Initial::calculated;
  }
  return Initial::none;
}

VariableInfo& VariableBuilder::info() { return decl_->vars_.at(index_).info; }

VariableBuilder& VariableBuilder::parameter() {
  return causality(Causality::parameter).variability(Variability::fixed).initial(Initial::exact);
}
VariableBuilder& VariableBuilder::tunable_parameter() {
  return causality(Causality::parameter).variability(Variability::tunable).initial(Initial::exact);
}
VariableBuilder& VariableBuilder::calculated_parameter() {
  return causality(Causality::calculated_parameter)
      .variability(Variability::fixed)
      .initial(Initial::calculated);
}
VariableBuilder& VariableBuilder::input() {
  const bool real = info().type == VarType::real;
  return causality(Causality::input)
      .variability(real ? Variability::continuous : Variability::discrete)
      .initial(Initial::none);
}
VariableBuilder& VariableBuilder::output() {
  const bool real = info().type == VarType::real;
  return causality(Causality::output)
      .variability(real ? Variability::continuous : Variability::discrete)
      .initial(Initial::calculated);
}
VariableBuilder& VariableBuilder::local() {
  const bool real = info().type == VarType::real;
  return causality(Causality::local)
      .variability(real ? Variability::continuous : Variability::discrete)
      .initial(Initial::calculated);
}
VariableBuilder& VariableBuilder::causality(Causality c) { info().causality = c; return *this; }
VariableBuilder& VariableBuilder::variability(Variability v) { info().variability = v; return *this; }
VariableBuilder& VariableBuilder::initial(Initial i) { info().initial = i; return *this; }
VariableBuilder& VariableBuilder::description(std::string text) {
  info().description = std::move(text);
  return *this;
}
VariableBuilder& VariableBuilder::unit(std::string u) { info().unit = std::move(u); return *this; }
VariableBuilder& VariableBuilder::display_unit(std::string u) {
  info().display_unit = std::move(u);
  return *this;
}
VariableBuilder& VariableBuilder::declared_type(std::string type_name) {
  info().declared_type = std::move(type_name);
  return *this;
}
VariableBuilder& VariableBuilder::min(double v) { info().min = v; return *this; }
VariableBuilder& VariableBuilder::max(double v) { info().max = v; return *this; }
VariableBuilder& VariableBuilder::nominal(double v) { info().nominal = v; return *this; }
VariableBuilder& VariableBuilder::depends_on(std::vector<std::string> input_names) {
  info().depends_on = std::move(input_names);
  return *this;
}
VariableBuilder& VariableBuilder::initial_depends_on(std::vector<std::string> names) {
  info().initial_depends_on = std::move(names);
  return *this;
}

VariableBuilder Declaration::add(std::string name, VarType t, VariableRef ref) {
  if (finalized_) throw DeclarationError("variable '" + name + "' declared after finalize()");
  BoundVariable bv;
  bv.info.name = std::move(name);
  bv.info.type = t;
  bv.info.value_reference = static_cast<unsigned>(vars_.size());
  bv.ref = ref;
  vars_.push_back(std::move(bv));
  VariableBuilder b(*this, vars_.size() - 1);
  b.local();  // a safe default; units normally call a shorthand next
  return b;
}

VariableBuilder Declaration::real(std::string name, double& member) {
  return add(std::move(name), VarType::real, &member);
}
VariableBuilder Declaration::integer(std::string name, std::int32_t& member) {
  return add(std::move(name), VarType::integer, &member);
}
VariableBuilder Declaration::boolean(std::string name, bool& member) {
  return add(std::move(name), VarType::boolean, &member);
}
VariableBuilder Declaration::string(std::string name, std::string& member) {
  return add(std::move(name), VarType::string, &member);
}

void Declaration::real_type(RealTypeDefinition type) { types_.push_back(std::move(type)); }

std::size_t Declaration::find(const std::string& name) const {
  for (std::size_t i = 0; i < vars_.size(); ++i)
    if (vars_[i].info.name == name) return i;
  return npos;
}

namespace {

// Flat names: a C-like identifier, optionally with dots and [index] (the "structured" grammar
// restricted to what this project uses), so every importer accepts them unquoted.
bool is_structured_name(const std::string& n) {
  if (n.empty()) return false;
  bool expect_ident_start = true;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char ch = n[i];
    if (expect_ident_start) {
      if (!(std::isalpha(static_cast<unsigned char>(ch)) || ch == '_')) return false;
      expect_ident_start = false;
    } else if (ch == '.') {
      expect_ident_start = true;
    } else if (ch == '[') {
      const auto close = n.find(']', i);
      if (close == std::string::npos || close == i + 1) return false;
      for (std::size_t k = i + 1; k < close; ++k)
        if (!std::isdigit(static_cast<unsigned char>(n[k]))) return false;
      i = close;
      if (i + 1 < n.size() && n[i + 1] != '.' && n[i + 1] != '[') return false;
    } else if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_')) {
      return false;
    }
  }
  return !expect_ident_start;
}

std::string where(const VariableInfo& v) { return "variable '" + v.name + "'"; }

}  // namespace

void Declaration::finalize() {
  if (finalized_) return;
  std::set<std::string> names;
  std::set<std::string> type_names;
  for (const auto& t : types_) {
    if (t.name.empty()) throw DeclarationError("a TypeDefinition has an empty name");
    if (!type_names.insert(t.name).second)
      throw DeclarationError("TypeDefinition '" + t.name + "' declared twice");
  }
  for (auto& bv : vars_) {
    auto& v = bv.info;
    if (!is_structured_name(v.name))
      throw DeclarationError(where(v) + ": name is not a legal identifier (letters, digits, '_', "
                             "'.', '[n]'; not starting with a digit)");
    if (!names.insert(v.name).second) throw DeclarationError(where(v) + ": declared twice");
    if (v.variability == Variability::continuous && v.type != VarType::real)
      throw DeclarationError(where(v) + ": only Real variables may be continuous (it is " +
                             to_string(v.type) + ")");
    if (!is_legal_combination(v.causality, v.variability, v.initial))
      throw DeclarationError(where(v) + ": causality=" + to_string(v.causality) +
                             " variability=" + to_string(v.variability) + " initial=" +
                             (v.initial == Initial::none ? "(none)" : to_string(v.initial)) +
                             " is not a legal FMI 2.0 combination");
    if (v.causality == Causality::independent && v.type != VarType::real)
      throw DeclarationError(where(v) + ": the independent variable must be Real");
    if (v.type != VarType::real && (!v.unit.empty() || !v.display_unit.empty() ||
                                    !v.declared_type.empty() || v.nominal))
      throw DeclarationError(where(v) + ": unit/displayUnit/declaredType/nominal are Real-only");
    if ((v.type == VarType::boolean || v.type == VarType::string) && (v.min || v.max))
      throw DeclarationError(where(v) + ": min/max are only for Real and Integer");
    if (!v.declared_type.empty() && !type_names.count(v.declared_type))
      throw DeclarationError(where(v) + ": declaredType '" + v.declared_type +
                             "' is not declared with Declaration::real_type");
    if (v.min && v.max && *v.min > *v.max)
      throw DeclarationError(where(v) + ": min > max");
    if (v.nominal && !(*v.nominal > 0.0 || *v.nominal < 0.0))
      throw DeclarationError(where(v) + ": nominal must be non-zero");
    if (v.type == VarType::integer) {
      for (auto lim : {v.min, v.max})
        if (lim && (*lim != std::floor(*lim) || std::fabs(*lim) > 2147483647.0))
          throw DeclarationError(where(v) + ": Integer min/max must be 32-bit integers");
    }
    if ((v.depends_on || v.initial_depends_on) && v.causality != Causality::output &&
        v.causality != Causality::calculated_parameter)
      throw DeclarationError(where(v) + ": dependencies are only declared for outputs and "
                             "calculated parameters");
    if (v.depends_on && v.causality != Causality::output)
      throw DeclarationError(where(v) + ": depends_on is for outputs (use initial_depends_on)");

    // Start values: required for exact/approx and inputs, forbidden for calculated/independent.
    v.has_start = v.causality == Causality::input || v.initial == Initial::exact ||
                  v.initial == Initial::approx;
    std::visit(
        [&](auto* p) {
          using T = std::remove_pointer_t<decltype(p)>;
          if (p == nullptr) throw DeclarationError(where(v) + ": bound to a null member");
          if constexpr (std::is_same_v<T, double>) {
            v.start_real = *p;
            if (v.has_start && !std::isfinite(*p))
              throw DeclarationError(where(v) + ": start value is not finite");
            if (v.has_start && ((v.min && *p < *v.min) || (v.max && *p > *v.max)))
              throw DeclarationError(where(v) + ": start value outside [min, max]");
          } else if constexpr (std::is_same_v<T, std::int32_t>) {
            v.start_integer = *p;
            if (v.has_start && ((v.min && *p < *v.min) || (v.max && *p > *v.max)))
              throw DeclarationError(where(v) + ": start value outside [min, max]");
          } else if constexpr (std::is_same_v<T, bool>) {
            v.start_boolean = *p;
          } else {
            v.start_string = *p;
          }
        },
        bv.ref);
    const bool ref_type_ok =
        (v.type == VarType::real && std::holds_alternative<double*>(bv.ref)) ||
        (v.type == VarType::integer && std::holds_alternative<std::int32_t*>(bv.ref)) ||
        (v.type == VarType::boolean && std::holds_alternative<bool*>(bv.ref)) ||
        (v.type == VarType::string && std::holds_alternative<std::string*>(bv.ref));
    if (!ref_type_ok) throw DeclarationError(where(v) + ": member type does not match");
  }
  // Dependencies must name inputs (outputs) or inputs/exact-approx parameters (initial unknowns).
  for (auto& bv : vars_) {
    auto& v = bv.info;
    auto check = [&](const std::vector<std::string>& deps, bool initial) {
      std::set<std::string> seen;
      for (const auto& d : deps) {
        const auto k = find(d);
        if (k == npos)
          throw DeclarationError(where(v) + ": depends on unknown variable '" + d + "'");
        if (!seen.insert(d).second)
          throw DeclarationError(where(v) + ": dependency '" + d + "' listed twice");
        const auto& dv = vars_[k].info;
        const bool is_input = dv.causality == Causality::input;
        const bool is_known_param = dv.causality == Causality::parameter ||
                                    (dv.causality == Causality::local &&
                                     dv.variability == Variability::constant);
        if (!is_input && !(initial && is_known_param))
          throw DeclarationError(where(v) + ": dependency '" + d + "' must be an input" +
                                 (initial ? " or a parameter" : ""));
      }
    };
    if (v.depends_on) check(*v.depends_on, false);
    if (v.initial_depends_on) check(*v.initial_depends_on, true);
  }
  finalized_ = true;
}

}  // namespace dieselmpc::fmu
