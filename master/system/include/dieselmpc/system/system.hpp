// A system ready to run: the .ssd resolved against the FMUs it names — components loaded,
// connections checked (variables exist, causality, types, units), parameters validated, algebraic
// loops detected, and the Gauss–Seidel order derived. A System is immutable after loading and can
// be shared by several Executions running in parallel threads (each creates its own instances).
#pragma once

#include <cstddef>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/system/ssp.hpp"

namespace dieselmpc::master {

inline constexpr std::size_t kSystemSide = std::numeric_limits<std::size_t>::max();

struct Component {
  std::string name;
  std::shared_ptr<const Fmu> fmu;
  int line = 0;
};

// One value to set before initialization: `component.variable = value`.
struct Parameter {
  std::size_t component = 0;
  const ScalarVariable* variable = nullptr;
  std::string value;   // text, parsed by the variable's type when applied
  std::string origin;  // "file.ssv:12" or "--param"
};

struct Connection {
  std::size_t from_component = kSystemSide;  // kSystemSide: from system input `from_input`
  const ScalarVariable* from = nullptr;
  std::size_t from_input = 0;
  std::size_t to_component = kSystemSide;  // kSystemSide: to system output `to_output`
  const ScalarVariable* to = nullptr;
  std::size_t to_output = 0;
  double factor = 1.0, offset = 0.0;  // end = factor * start + offset (LinearTransformation or unit conversion)
  std::string text;                   // "gain.y -> integrator.u (system.ssd:31)"
  // Breaks an algebraic loop: the input receives the source's value of the previous communication
  // point (Gauss–Seidel), so the loop is solved with a one-step delay instead of iterations.
  bool delayed = false;
};

struct SystemPort {
  std::string name;
  VarType type = VarType::Real;
  std::string unit;
};

class System {
public:
  const SystemSpec& spec() const { return spec_; }
  const std::vector<Component>& components() const { return components_; }
  const std::vector<Connection>& connections() const { return connections_; }
  const std::vector<SystemPort>& inputs() const { return inputs_; }
  const std::vector<SystemPort>& outputs() const { return outputs_; }
  const std::vector<Parameter>& parameters() const { return parameters_; }
  const std::vector<std::size_t>& gauss_seidel_order() const { return order_; }
  const std::vector<std::string>& warnings() const { return warnings_; }

  std::optional<std::size_t> find_component(const std::string& name) const;
  // "comp.var" -> (component, variable); throws SystemError naming what is unknown.
  std::pair<std::size_t, const ScalarVariable*> resolve(const std::string& dotted) const;
  // Validates and resolves "comp.var" = value (the variable must be settable before initialization).
  Parameter make_parameter(const std::string& dotted, const std::string& value, const std::string& origin) const;

private:
  friend System build_system(SystemSpec, const std::vector<std::string>&, const LoadOptions&, bool);
  SystemSpec spec_;
  std::vector<Component> components_;
  std::vector<Connection> connections_;
  std::vector<SystemPort> inputs_, outputs_;
  std::vector<Parameter> parameters_;
  std::vector<std::size_t> order_;
  std::vector<std::string> warnings_;
};

// Loads an .ssd: parses it, loads every component's FMU (relative to the .ssd), applies
// ParameterBindings then `params` ("comp.var=value", later ones win). Throws SystemError or
// ImportError naming file, line and element. An algebraic loop is an error, unless
// break_algebraic_loops: then, per loop, the connection that closes it (in .ssd order) is delayed
// by one communication step and a warning names it.
System load_ssd(const std::filesystem::path& ssd, const std::vector<std::string>& params = {},
                const LoadOptions& fmu_options = {}, bool break_algebraic_loops = false);
// The same from a SystemSpec built in code (components' sources must be set).
System build_system(SystemSpec spec, const std::vector<std::string>& params = {}, const LoadOptions& fmu_options = {},
                    bool break_algebraic_loops = false);

// Conversion factor/offset from unit `from` to unit `to` (value_to = f * value_from + o) when both
// are defined with BaseUnits of the same dimension; nullopt otherwise.
std::optional<std::pair<double, double>> unit_conversion(const Unit& from, const Unit& to);

}  // namespace dieselmpc::master
