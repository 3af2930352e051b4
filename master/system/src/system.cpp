#include "dieselmpc/system/system.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <set>

namespace fs = std::filesystem;

namespace dieselmpc::master {

std::optional<std::pair<double, double>> unit_conversion(const Unit& from, const Unit& to) {
  if (!from.base_unit || !to.base_unit) return std::nullopt;
  const BaseUnit &a = *from.base_unit, &b = *to.base_unit;
  if (a.kg != b.kg || a.m != b.m || a.s != b.s || a.A != b.A || a.K != b.K || a.mol != b.mol || a.cd != b.cd ||
      a.rad != b.rad || b.factor == 0.0)
    return std::nullopt;
  return std::make_pair(a.factor / b.factor, (a.offset - b.offset) / b.factor);
}

std::optional<std::size_t> System::find_component(const std::string& name) const {
  for (std::size_t i = 0; i < components_.size(); ++i)
    if (components_[i].name == name) return i;
  return std::nullopt;
}

std::pair<std::size_t, const ScalarVariable*> System::resolve(const std::string& dotted) const {
  auto dot = dotted.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == dotted.size())
    throw SystemError("'" + dotted + "': expected component.variable");
  std::string comp = dotted.substr(0, dot), var = dotted.substr(dot + 1);
  auto c = find_component(comp);
  if (!c) {
    std::string known;
    for (const auto& k : components_) known += (known.empty() ? "" : ", ") + k.name;
    throw SystemError("'" + dotted + "': no component named '" + comp + "' in " + spec_.file.string() +
                      " (components: " + known + ")");
  }
  try {
    return {*c, &components_[*c].fmu->variable(var)};
  } catch (const ImportError& e) {
    throw SystemError("'" + dotted + "': component '" + comp + "': " + e.what());
  }
}

Parameter System::make_parameter(const std::string& dotted, const std::string& value, const std::string& origin) const {
  auto [c, v] = resolve(dotted);
  const auto& md = components_[c].fmu->model_description();
  const std::string init = md.effective_initial(*v);
  // SSP 1.0 / FMI 2.0: settable before initialization = not constant, and initial exact or approx
  // (inputs have no initial and are settable too).
  bool settable = v->variability != "constant" && (v->causality == "input" || init == "exact" || init == "approx");
  if (!settable)
    throw SystemError(origin + ": '" + dotted + "' cannot be set (causality=\"" + v->causality + "\", variability=\"" +
                      v->variability + "\", initial=\"" + init + "\"; only parameters, inputs and exact/approx start values can)");
  if (v->type == VarType::Real || v->type == VarType::Integer || v->type == VarType::Enumeration) {
    char* end = nullptr;
    double x = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0' || std::isnan(x))
      throw SystemError(origin + ": '" + dotted + "' = '" + value + "' is not a number");
    if (!std::isfinite(x)) throw SystemError(origin + ": '" + dotted + "' = '" + value + "' is not finite");
    if (v->type != VarType::Real && x != std::nearbyint(x))
      throw SystemError(origin + ": '" + dotted + "' = '" + value + "' is not an integer");
  } else if (v->type == VarType::Boolean && value != "true" && value != "false" && value != "1" && value != "0") {
    throw SystemError(origin + ": '" + dotted + "' = '" + value + "' is not a boolean (true/false)");
  }
  return Parameter{c, v, value, origin};
}

namespace {

// An SSV value element must be the variable's type (SSP 1.0: <ssv:Integer> sets an Integer or
// Enumeration); a mismatch is a fault in the parameter file, not something to convert silently.
void check_declared_type(const ParameterValue& p, const ScalarVariable& v) {
  const auto base = [](VarType t) { return t == VarType::Enumeration ? VarType::Integer : t; };
  if (base(p.type) != base(v.type))
    throw SystemError(p.origin + ": parameter '" + p.name + "' is given as <ssv:" + to_string(p.type) +
                      "> but the variable is " + to_string(v.type) + " (write <ssv:" + to_string(v.type) + ">)");
}

const Unit* find_unit(const SystemSpec& spec, const ModelDescription* md, const std::string& name) {
  if (md)
    if (const Unit* u = md->find_unit(name)) return u;
  auto it = spec.units.find(name);
  return it == spec.units.end() ? nullptr : &it->second;
}

// Inputs of component `md` that output `out` depends on directly (declared ModelStructure).
std::vector<const ScalarVariable*> feedthrough_inputs(const ModelDescription& md, const ScalarVariable& out) {
  std::vector<const ScalarVariable*> result;
  const Unknown* u = nullptr;
  for (const auto& k : md.outputs)
    if (k.index == out.index) u = &k;
  if (u && u->dependencies) {
    for (std::size_t i = 0; i < u->dependencies->size(); ++i) {
      std::size_t d = (*u->dependencies)[i];
      if (d == 0 || d > md.variables.size()) continue;
      const auto& kind = i < u->dependencies_kind.size() ? u->dependencies_kind[i] : std::string("dependent");
      if (kind == "constant" || kind == "fixed" || kind == "tunable" || kind == "discrete" || kind == "dependent")
        if (md.variables[d - 1].causality == "input") result.push_back(&md.variables[d - 1]);
    }
  } else {
    for (const auto& v : md.variables)  // not declared: assume it depends on every input
      if (v.causality == "input") result.push_back(&v);
  }
  return result;
}

}  // namespace

System build_system(SystemSpec spec, const std::vector<std::string>& params, const LoadOptions& fmu_options,
                    bool break_algebraic_loops) {
  System sys;
  sys.spec_ = std::move(spec);
  const SystemSpec& s = sys.spec_;
  const std::string file = s.file.string();
  auto at = [&](int line) { return file + ":" + std::to_string(line) + ": "; };
  sys.warnings_ = s.warnings;

  // Components: one FMU load per distinct source file, shared by components using it.
  std::map<fs::path, std::shared_ptr<const Fmu>> loaded;
  for (const auto& c : s.components) {
    auto key = fs::weakly_canonical(c.source);
    auto it = loaded.find(key);
    if (it == loaded.end()) {
      if (!fs::exists(c.source))
        throw SystemError(at(c.line) + "<Component>: component '" + c.name + "': FMU '" + c.source_text +
                          "' not found (looked for " + c.source.string() + ")");
      try {
        it = loaded.emplace(key, Fmu::load(c.source, fmu_options)).first;
        for (const auto& w : it->second->warnings()) sys.warnings_.push_back(w);
      } catch (const ImportError& e) {
        throw SystemError(at(c.line) + "<Component>: component '" + c.name + "': " + e.what());
      }
    } else if (it->second->caps().can_be_instantiated_only_once_per_process) {
      throw SystemError(at(c.line) + "<Component>: component '" + c.name + "': " + c.source_text +
                        " declares canBeInstantiatedOnlyOncePerProcess and is used twice");
    }
    sys.components_.push_back(Component{c.name, it->second, c.line});
    // Declared connectors must exist in the FMU and match its causality (SSP 1.0, Connector kind).
    const auto& md = it->second->model_description();
    for (const auto& k : c.connectors) {
      const ScalarVariable* v = md.find(k.name);
      if (!v)
        throw SystemError(at(k.line) + "<Connector>: component '" + c.name + "': connector '" + k.name +
                          "' is not a variable of " + c.source_text);
      if (k.kind != "inout" && k.kind != v->causality)
        throw SystemError(at(k.line) + "<Connector>: component '" + c.name + "': connector '" + k.name + "' has kind=\"" +
                          k.kind + "\" but the FMU variable has causality=\"" + v->causality + "\"");
      if (k.type && *k.type != v->type)
        throw SystemError(at(k.line) + "<Connector>: component '" + c.name + "': connector '" + k.name + "' is " +
                          to_string(*k.type) + ", the FMU variable is " + to_string(v->type));
    }
  }
  for (const auto& k : s.connectors) {
    if (k.kind == "input") sys.inputs_.push_back({k.name, k.type.value_or(VarType::Real), k.unit});
    else if (k.kind == "output") sys.outputs_.push_back({k.name, k.type.value_or(VarType::Real), k.unit});
    else
      sys.warnings_.push_back(at(k.line) + "system connector '" + k.name + "' of kind " + k.kind + " is ignored");
  }
  auto find_port = [](const std::vector<SystemPort>& ports, const std::string& n) -> std::optional<std::size_t> {
    for (std::size_t i = 0; i < ports.size(); ++i)
      if (ports[i].name == n) return i;
    return std::nullopt;
  };

  // Connections.
  std::map<std::string, int> input_fed_at;  // "comp.var" or system output -> line
  for (const auto& k : s.connections) {
    Connection c;
    const std::string here = at(k.line) + "<Connection> " + k.start_name() + " -> " + k.end_name() + ": ";
    c.text = k.start_name() + " -> " + k.end_name() + " (" + s.file.filename().string() + ":" + std::to_string(k.line) + ")";
    std::string from_unit, to_unit;
    const ModelDescription *from_md = nullptr, *to_md = nullptr;
    VarType from_type = VarType::Real, to_type = VarType::Real;
    if (k.start_element.empty()) {
      auto p = find_port(sys.inputs_, k.start_connector);
      if (!p) throw SystemError(here + "'" + k.start_connector + "' is not an input connector of the system");
      c.from_input = *p;
      from_unit = sys.inputs_[*p].unit;
      from_type = sys.inputs_[*p].type;
    } else {
      auto ci = sys.find_component(k.start_element);
      if (!ci) throw SystemError(here + "unknown element '" + k.start_element + "'");
      from_md = &sys.components_[*ci].fmu->model_description();
      c.from_component = *ci;
      c.from = from_md->find(k.start_connector);
      if (!c.from)
        throw SystemError(here + "unknown variable '" + k.start_connector + "' in component '" + k.start_element + "'");
      if (c.from->causality != "output" && c.from->causality != "calculatedParameter")
        throw SystemError(here + "'" + k.start_name() + "' has causality=\"" + c.from->causality +
                          "\"; a connection starts at an output");
      from_unit = from_md->effective_unit(*c.from);
      from_type = c.from->type;
    }
    if (k.end_element.empty()) {
      auto p = find_port(sys.outputs_, k.end_connector);
      if (!p) throw SystemError(here + "'" + k.end_connector + "' is not an output connector of the system");
      if (c.from_component == kSystemSide) throw SystemError(here + "a system input cannot feed a system output directly");
      c.to_output = *p;
      to_unit = sys.outputs_[*p].unit;
      to_type = sys.outputs_[*p].type;
    } else {
      auto ci = sys.find_component(k.end_element);
      if (!ci) throw SystemError(here + "unknown element '" + k.end_element + "'");
      to_md = &sys.components_[*ci].fmu->model_description();
      c.to_component = *ci;
      c.to = to_md->find(k.end_connector);
      if (!c.to) throw SystemError(here + "unknown variable '" + k.end_connector + "' in component '" + k.end_element + "'");
      if (c.to->causality != "input")
        throw SystemError(here + "'" + k.end_name() + "' has causality=\"" + c.to->causality +
                          "\"; a connection ends at an input");
      to_unit = to_md->effective_unit(*c.to);
      to_type = c.to->type;
    }
    if (from_type == VarType::String || to_type == VarType::String)
      throw SystemError(here + "String variables cannot be connected");
    if (to_type != VarType::Real && from_type == VarType::Real)
      throw SystemError(here + "a Real output cannot drive a " + std::string(to_string(to_type)) + " input");
    if (auto [it, fresh] = input_fed_at.emplace(k.end_name(), k.line); !fresh)
      throw SystemError(here + "'" + k.end_name() + "' is already fed by the connection at line " +
                        std::to_string(it->second));
    if (k.factor) {
      if (to_type != VarType::Real) throw SystemError(here + "a LinearTransformation needs a Real end");
      c.factor = *k.factor;
      c.offset = k.offset.value_or(0.0);
    } else if (!from_unit.empty() && !to_unit.empty() && from_unit != to_unit && !k.suppress_unit_conversion) {
      const Unit* fu = find_unit(s, from_md, from_unit);
      const Unit* tu = find_unit(s, to_md, to_unit);
      std::optional<std::pair<double, double>> conv;
      if (fu && tu) conv = unit_conversion(*fu, *tu);
      if (!conv)
        throw SystemError(here + "unit mismatch: '" + k.start_name() + "' is in '" + from_unit + "', '" + k.end_name() +
                          "' in '" + to_unit + "'" + (fu && tu ? " (different dimensions)" : " (no BaseUnit to convert)") +
                          "; add an <ssc:LinearTransformation> or fix the units");
      c.factor = conv->first;
      c.offset = conv->second;
      c.text += " [unit conversion " + from_unit + " -> " + to_unit + "]";
    }
    sys.connections_.push_back(c);
  }
  // Every system output must be fed.
  for (const auto& o : sys.outputs_)
    if (!input_fed_at.count(o.name)) sys.warnings_.push_back(file + ": system output '" + o.name + "' is not connected");

  // Algebraic loops: a cycle through connections and direct feedthrough (declared dependencies).
  // Nodes are numbered in connection order so that the loop reported (or broken) is deterministic.
  for (;;) {
    using Node = std::pair<std::size_t, const ScalarVariable*>;
    std::vector<Node> nodes;
    std::map<Node, int> id;
    std::vector<std::vector<int>> next;
    std::vector<Connection*> via;  // the connection feeding an input node
    auto node = [&](const Node& n) {
      auto [it, fresh] = id.emplace(n, static_cast<int>(nodes.size()));
      if (fresh) {
        nodes.push_back(n);
        next.emplace_back();
        via.push_back(nullptr);
      }
      return it->second;
    };
    for (auto& c : sys.connections_) {
      if (c.from_component == kSystemSide || c.to_component == kSystemSide || c.delayed) continue;
      int a = node({c.from_component, c.from}), b = node({c.to_component, c.to});
      next[a].push_back(b);
      via[b] = &c;
      const auto& md = sys.components_[c.to_component].fmu->model_description();
      for (const auto& v : md.variables) {
        if (v.causality != "output") continue;
        auto ins = feedthrough_inputs(md, v);
        if (std::find(ins.begin(), ins.end(), c.to) != ins.end()) {
          int o = node({c.to_component, &v});
          next[b].push_back(o);
        }
      }
    }
    std::vector<int> color(nodes.size(), 0), path, cycle;
    std::function<bool(int)> dfs = [&](int n) {
      color[n] = 1;
      path.push_back(n);
      for (int m : next[n]) {
        if (color[m] == 1) {
          cycle.assign(std::find(path.begin(), path.end(), m), path.end());
          return true;
        }
        if (color[m] == 0 && dfs(m)) return true;
      }
      path.pop_back();
      color[n] = 2;
      return false;
    };
    for (int n = 0; n < static_cast<int>(nodes.size()) && cycle.empty(); ++n)
      if (color[n] == 0) dfs(n);
    if (cycle.empty()) break;
    std::string cyc, lines;
    Connection* last = nullptr;
    for (int n : cycle) {
      cyc += sys.components_[nodes[n].first].name + "." + nodes[n].second->name + " -> ";
      if (via[n]) {
        lines += (lines.empty() ? "" : "; ") + via[n]->text;
        last = via[n];
      }
    }
    cyc += sys.components_[nodes[cycle.front()].first].name + "." + nodes[cycle.front()].second->name;
    if (!break_algebraic_loops || !last)
      throw SystemError(file + ": algebraic loop (direct feedthrough all the way round): " + cyc + "; connections: " + lines +
                        ". Break it with a component that has no direct feedthrough, declare the dependencies in the "
                        "FMU's ModelStructure, or allow a one-step delay (--break-loops)");
    last->delayed = true;
    sys.warnings_.push_back(file + ": algebraic loop " + cyc + " broken by a one-step delay on " + last->text);
  }

  // Gauss–Seidel order: upstream first (Kahn); on a cycle, step first the earliest-declared
  // component none of whose outputs depends directly on an input fed from the remaining ones.
  {
    const std::size_t n = sys.components_.size();
    std::vector<std::set<std::size_t>> preds(n);
    for (const auto& c : sys.connections_)
      if (c.from_component != kSystemSide && c.to_component != kSystemSide && c.from_component != c.to_component &&
          !c.delayed)
        preds[c.to_component].insert(c.from_component);
    std::vector<bool> done(n, false);
    auto has_feedthrough_from_remaining = [&](std::size_t i) {
      const auto& md = sys.components_[i].fmu->model_description();
      for (const auto& c : sys.connections_) {
        if (c.to_component != i || c.from_component == kSystemSide || done[c.from_component] || c.delayed) continue;
        for (const auto& v : md.variables)
          if (v.causality == "output") {
            auto ins = feedthrough_inputs(md, v);
            if (std::find(ins.begin(), ins.end(), c.to) != ins.end()) return true;
          }
      }
      return false;
    };
    while (sys.order_.size() < n) {
      std::optional<std::size_t> pick;
      for (std::size_t i = 0; i < n && !pick; ++i)
        if (!done[i] && std::all_of(preds[i].begin(), preds[i].end(), [&](std::size_t p) { return done[p]; })) pick = i;
      for (std::size_t i = 0; i < n && !pick; ++i)
        if (!done[i] && !has_feedthrough_from_remaining(i)) pick = i;
      for (std::size_t i = 0; i < n && !pick; ++i)
        if (!done[i]) pick = i;
      done[*pick] = true;
      sys.order_.push_back(*pick);
    }
  }

  // Parameters: component bindings, then system bindings (higher level wins, SSP 1.0), then params.
  for (std::size_t i = 0; i < s.components.size(); ++i)
    for (const auto& p : s.components[i].parameters) {
      if (!sys.components_[i].fmu->model_description().find(p.name)) {
        sys.warnings_.push_back(p.origin + ": parameter '" + p.name + "' is not a variable of component '" +
                                s.components[i].name + "' (ignored, as SSP 1.0 prescribes)");
        continue;
      }
      check_declared_type(p, *sys.components_[i].fmu->model_description().find(p.name));
      sys.parameters_.push_back(sys.make_parameter(s.components[i].name + "." + p.name, p.value, p.origin));
    }
  for (const auto& p : s.parameters) {
    try {
      sys.resolve(p.name);
    } catch (const SystemError&) {
      sys.warnings_.push_back(p.origin + ": parameter '" + p.name + "' names no component variable (ignored, as SSP 1.0 prescribes)");
      continue;
    }
    check_declared_type(p, *sys.resolve(p.name).second);
    sys.parameters_.push_back(sys.make_parameter(p.name, p.value, p.origin));
  }
  for (const auto& text : params) {
    auto eq = text.find('=');
    if (eq == std::string::npos) throw SystemError("--param '" + text + "': expected component.variable=value");
    sys.parameters_.push_back(sys.make_parameter(text.substr(0, eq), text.substr(eq + 1), "--param " + text));
  }
  return sys;
}

System load_ssd(const fs::path& ssd, const std::vector<std::string>& params, const LoadOptions& fmu_options,
                bool break_algebraic_loops) {
  return build_system(parse_ssd(ssd), params, fmu_options, break_algebraic_loops);
}

}  // namespace dieselmpc::master
