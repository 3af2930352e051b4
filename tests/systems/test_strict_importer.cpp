// The shipped closed loop as a strict third-party importer runs it, without our master's algorithm: every
// input set to its declared start value before initialization, the units ordered by their declared
// dependencies (FMI 2.0 section 3.3.1/4.2.4: no `dependencies` attribute = depends on every input; the
// InitialUnknowns likewise), and communication steps a tool picks itself (0.02 and 0.16 s, neither a
// divisor nor a multiple of the controller's 0.05 / 0.1 s samples). docs/importing.md.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/system/ssp.hpp"

namespace fs = std::filesystem;
namespace ms = dieselmpc::master;

namespace {

const fs::path kFmuDir = DMPC_TEST_FMU_DIR;
const fs::path kSsd = fs::path(DMPC_TEST_SOURCE_DIR) / "resources/systems/closed_loop.ssd";

struct Loop {
  ms::SystemSpec spec = ms::parse_ssd(kSsd);
  std::map<std::string, std::shared_ptr<ms::Fmu>> fmus;  // by component name
  // `plant`: another plant FMU in the `plant` component (the README's "Swap the plant"), else ours.
  explicit Loop(const fs::path& plant = {}) {
    for (const auto& c : spec.components)
      fmus[c.name] = ms::Fmu::load(c.name == "plant" && !plant.empty() ? plant : kFmuDir / c.source_text);
  }
  const ms::ModelDescription& md(const std::string& comp) const { return fmus.at(comp)->model_description(); }
};

// Inputs of `comp` that the unknown with 1-based index `index` depends on, read the FMI 2.0 way.
std::set<std::string> dependencies(const ms::ModelDescription& md, const std::vector<ms::Unknown>& unknowns,
                                   std::size_t index) {
  std::set<std::string> inputs;
  for (const auto& u : unknowns) {
    if (u.index != index) continue;
    if (!u.dependencies) {  // absent: depends on every input
      for (const auto& v : md.variables)
        if (v.causality == "input") inputs.insert(v.name);
    } else {
      for (unsigned d : *u.dependencies)
        if (md.variables.at(d - 1).causality == "input") inputs.insert(md.variables.at(d - 1).name);
    }
    return inputs;
  }
  ADD_FAILURE() << md.model_name << ": variable " << index << " is no unknown";
  return inputs;
}

// The component graph an importer derives: an edge a -> b when a connection a.out -> b.in exists and some
// output of b connected onward depends on b.in (feedthrough). A topological order of it, or the cycle.
struct Order {
  std::vector<std::string> order;
  std::string cycle;  // empty when there is none
};

Order dependency_order(const Loop& loop, bool initialization) {
  // Node = "comp.var" of every connected port; edges along connections and along feedthrough.
  std::map<std::string, std::set<std::string>> next;
  std::set<std::string> nodes;
  for (const auto& c : loop.spec.connections) {
    if (c.start_element.empty() || c.end_element.empty()) continue;  // system inputs lead into the loop only
    next[c.start_name()].insert(c.end_name());
    nodes.insert(c.start_name());
    nodes.insert(c.end_name());
  }
  for (const auto& [comp, fmu] : loop.fmus) {
    const auto& md = fmu->model_description();
    for (std::size_t i = 0; i < md.variables.size(); ++i) {
      if (md.variables[i].causality != "output") continue;
      const std::string out = comp + "." + md.variables[i].name;
      if (!nodes.count(out)) continue;
      const auto& unknowns = initialization ? md.initial_unknowns : md.outputs;
      for (const auto& in : dependencies(md, unknowns, i + 1)) next[comp + "." + in].insert(out);
    }
  }
  // Depth-first search with colours; the first back edge is the loop.
  std::map<std::string, int> colour;
  std::vector<std::string> post, stack;
  Order r;
  std::function<bool(const std::string&)> visit = [&](const std::string& n) {
    colour[n] = 1;
    stack.push_back(n);
    for (const auto& m : next[n]) {
      if (colour[m] == 1) {
        for (auto it = std::find(stack.begin(), stack.end(), m); it != stack.end(); ++it) r.cycle += *it + " -> ";
        r.cycle += m;
        return false;
      }
      if (colour[m] == 0 && !visit(m)) return false;
    }
    colour[n] = 2;
    stack.pop_back();
    post.push_back(n);
    return true;
  };
  for (const auto& n : nodes)
    if (colour[n] == 0 && !visit(n)) return r;
  // Components in the order their first port finishes last-to-first (reverse post-order, outputs first).
  std::set<std::string> seen;
  for (auto it = post.rbegin(); it != post.rend(); ++it) {
    const std::string comp = it->substr(0, it->find('.'));
    const std::string var = it->substr(it->find('.') + 1);
    const auto& md = loop.md(comp);
    const bool is_output = md.find(var) && md.find(var)->causality == "output";
    if (is_output && seen.insert(comp).second) r.order.push_back(comp);
  }
  for (const auto& c : loop.spec.components)  // sinks (nothing connected from them, e.g. physics) last
    if (seen.insert(c.name).second) r.order.push_back(c.name);
  return r;
}

TEST(StrictImporter, DeclaredDependenciesGiveTheShippedClosedLoopNoAlgebraicLoop) {
  Loop loop;
  for (bool init : {false, true}) {
    const Order o = dependency_order(loop, init);
    EXPECT_TRUE(o.cycle.empty()) << (init ? "InitialUnknowns" : "Outputs") << ": algebraic loop " << o.cycle;
    EXPECT_EQ(o.order.size(), 4u) << (init ? "InitialUnknowns" : "Outputs");
  }
  // Every output of every unit declares its dependencies (none is left to "depends on everything").
  for (const auto& [comp, fmu] : loop.fmus) {
    const auto& md = fmu->model_description();
    for (const auto& u : md.outputs) EXPECT_TRUE(u.dependencies.has_value()) << comp << " output " << u.index;
    for (const auto& u : md.initial_unknowns)
      EXPECT_TRUE(u.dependencies.has_value()) << comp << " initial unknown " << md.variables[u.index - 1].name;
  }
}

TEST(StrictImporter, EveryInputDeclaresARangeAndEveryRealAUnit) {
  Loop loop;
  for (const auto& [comp, fmu] : loop.fmus)
    for (const auto& v : fmu->model_description().variables) {
      if (v.type != ms::VarType::Real) continue;
      const auto* t = v.declared_type.empty() ? nullptr : fmu->model_description().find_type(v.declared_type);
      EXPECT_FALSE(v.unit.empty() && !(t && !t->unit.empty())) << comp << "." << v.name << " has no unit";
      if (v.causality == "input") {
        EXPECT_TRUE(v.min.has_value() && v.max.has_value()) << comp << "." << v.name << " declares no [min, max]";
      }
    }
}

// Runs the loop at constant system inputs with step h: start values, initialization, then exchange and
// step in the dependency order. Returns the controller's u_egr at the end.
double run_as_strict_importer(const Loop& loop, double h, double stop_s) {
  const Order o = dependency_order(loop, false);
  EXPECT_TRUE(o.cycle.empty());
  std::map<std::string, std::unique_ptr<ms::Instance>> in;
  for (const auto& c : o.order) in[c] = std::make_unique<ms::Instance>(loop.fmus.at(c), c);
  const std::map<std::string, double> system_inputs{{"N_e", 1300}, {"w_inj_trg", 100}};
  auto set_inputs_of = [&](const std::string& comp) {  // from the sources' current values
    for (const auto& c : loop.spec.connections) {
      if (c.end_element != comp) continue;
      const double v = c.start_element.empty() ? system_inputs.at(c.start_connector)
                                                : in.at(c.start_element)->get_real(c.start_connector);
      EXPECT_TRUE(std::isfinite(v)) << c.start_name();
      in.at(c.end_element)->set_real(c.end_connector, v);
    }
  };
  for (const auto& c : o.order) {
    auto& i = *in.at(c);
    for (const auto& v : i.model_description().variables)  // inputs at their start values first
      if (v.causality == "input") {
        EXPECT_TRUE(v.start.has_value()) << c << "." << v.name << " has no start value";
        i.set_from_text(v.name, v.start.value_or("0"));
      }
    i.setup_experiment(0, stop_s);
    i.enter_initialization_mode();
  }
  for (const auto& c : o.order) set_inputs_of(c);
  for (const auto& c : o.order) in.at(c)->exit_initialization_mode();
  const int steps = static_cast<int>(std::lround(stop_s / h));
  for (int k = 0; k < steps; ++k) {
    for (const auto& c : o.order) {  // Gauss-Seidel in the dependency order
      set_inputs_of(c);
      const fmi2Status s = in.at(c)->do_step(k * h, h);
      EXPECT_LE(s, fmi2Warning) << c << " at t = " << k * h << " with h = " << h;
      if (s > fmi2Warning) return NAN;
    }
  }
  return in.at("mpc")->get_real("u_egr");
}

TEST(StrictImporter, RunsTheClosedLoopAtStepsAToolPicks) {
  Loop loop;
  for (double h : {0.02, 0.16}) {
    const double u_egr = run_as_strict_importer(loop, h, 4.8);
    EXPECT_TRUE(std::isfinite(u_egr)) << h;
    EXPECT_GE(u_egr, 0.0);
    EXPECT_LE(u_egr, 100.0);
  }
}

// The same for the loop with the second plant (tests/vendor_plant, a vendor-style FMU in plain C) swapped in.
TEST(StrictImporter, TheLoopWithTheVendorPlantHasNoAlgebraicLoopAndRunsAtStepsAToolPicks) {
  Loop loop(DMPC_TEST_VENDOR_FMU);
  for (bool init : {false, true}) {
    const Order o = dependency_order(loop, init);
    EXPECT_TRUE(o.cycle.empty()) << (init ? "InitialUnknowns" : "Outputs") << ": algebraic loop " << o.cycle;
  }
  for (const auto& v : loop.md("plant").variables)
    if (v.causality == "input") {
      EXPECT_TRUE(v.min.has_value() && v.max.has_value() && v.start.has_value()) << v.name;
    }
  for (double h : {0.02, 0.16}) {
    const double u_egr = run_as_strict_importer(loop, h, 4.8);
    EXPECT_TRUE(std::isfinite(u_egr)) << h;
    EXPECT_GE(u_egr, 0.0);
    EXPECT_LE(u_egr, 100.0);
  }
}

}  // namespace
