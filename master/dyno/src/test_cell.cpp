#include "dieselmpc/dyno/test_cell.hpp"
#include "dieselmpc/signals/signals.hpp"

#include <cmath>
#include <set>
#include <system_error>

namespace dieselmpc::dyno {

namespace fs = std::filesystem;

namespace {
master::System load(const CellConfig& cfg) {
  master::SystemSpec spec = master::parse_ssd(cfg.system_file);
  for (auto& c : spec.components) {
    std::error_code ec;
    if (fs::exists(c.source, ec)) continue;
    const fs::path alt = cfg.fmu_dir / fs::path(c.source_text).filename();
    if (!cfg.fmu_dir.empty() && fs::exists(alt, ec)) c.source = alt;
    else
      throw master::SystemError(cfg.system_file.string() + ":" + std::to_string(c.line) + ": component '" + c.name +
                                "': FMU '" + c.source_text + "' is neither next to the system file nor in " +
                                (cfg.fmu_dir.empty() ? std::string("the FMU folder (none given)") : cfg.fmu_dir.string()) +
                                " (build the FMUs, or pass --fmu-dir)");
  }
  return master::build_system(std::move(spec), cfg.params);
}
}  // namespace

TestCell::TestCell(const CellConfig& cfg) : cfg_(cfg), sys_(load(cfg)) {
  auto has = [&](const char* in) {
    for (const auto& p : sys_.inputs())
      if (p.name == in) return true;
    return false;
  };
  for (const char* in : {signals::N_e, signals::w_inj})
    if (!has(in))
      throw master::SystemError(cfg.system_file.string() + ": the test-cell system needs an input connector '" + in +
                                "' (dyno speed, fuel demand, and EGR and VGT commands unless a controller sets them)");
  // Both actuator commands are the cell's, or neither is (a controller in the system sets them).
  actuator_commands_ = has(signals::u_egr);
  if (actuator_commands_ != has(signals::u_vgt))
    throw master::SystemError(cfg.system_file.string() + ": the test-cell system has an input connector '" +
                              (actuator_commands_ ? signals::u_egr : signals::u_vgt) + "' but not '" +
                              (actuator_commands_ ? signals::u_vgt : signals::u_egr) +
                              "' (both actuator commands come from the cell, or both from a controller in the system)");
}

std::string TestCell::describe() const {
  std::string s;
  for (const auto& c : sys_.components()) {
    if (!s.empty()) s += ", ";
    const auto& md = c.fmu->model_description();
    s += c.name + "=";
    for (const auto& sc : sys_.spec().components)
      if (sc.name == c.name) s += sc.source.filename().string();
    s += " (" + md.model_name + ", guid " + md.guid + ")";
  }
  return s;
}

CellRun::CellRun(const TestCell& cell, const Command& initial, double stop_s, const std::vector<std::string>& signals,
                 const std::vector<std::pair<std::string, std::string>>& parameters)
    : cmd_(std::make_shared<Command>(initial)) {
  master::ExecutionOptions o;
  o.start = 0.0;
  const double h = cell.config().step_s;
  n_total_ = static_cast<std::uint64_t>(std::ceil(stop_s / h - 1e-9));
  o.stop = static_cast<double>(n_total_) * h;
  o.step = h;
  // An emissions model whose input (from the plant) left its declared range gets it clamped by the FMU
  // (fmi2Warning): a reading there would be the model at its range's edge, not a measurement, so the run
  // fails. The plant's own inputs are the cell's commands; clamping them is the plant's documented policy.
  // Only the components the cell reads count: a model in the controller's loop that nothing records (the
  // network of test_cell_closed_loop_nn.ssd) clamps as it does in the study's closed loop.
  auto clamped = clamped_;
  auto recorded = std::make_shared<std::set<std::string>>();
  for (const auto& s : signals) recorded->insert(s.substr(0, s.find('.')));
  recorded->erase("plant");
  o.log_sink = [clamped, recorded](const std::string& instance, fmi2Status st, const std::string&, const std::string& msg) {
    if (st == fmi2Warning && recorded->count(instance) != 0 && clamped->empty() &&
        msg.find("is outside its declared range") != std::string::npos)
      *clamped = "component '" + instance + "': " + msg;
  };
  exe_ = std::make_unique<master::Execution>(cell.system(), o);
  auto c = cmd_;
  exe_->set_input(signals::N_e, std::function<double(double)>([c](double) { return c->N_e_rpm; }));
  exe_->set_input(signals::w_inj, std::function<double(double)>([c](double) { return c->w_inj_mg; }));
  if (cell.actuator_commands()) {
    exe_->set_input(signals::u_egr, std::function<double(double)>([c](double) { return c->u_egr_pct; }));
    exe_->set_input(signals::u_vgt, std::function<double(double)>([c](double) { return c->u_vgt_pct; }));
  }
  for (const auto& [name, value] : parameters) exe_->set_parameter(name, value);
  for (const auto& s : signals) idx_.push_back(exe_->add_signal(s));
  values_.resize(idx_.size());
  exe_->initialize();
}

void CellRun::step() {
  if (exe_->steps_done() >= n_total_)
    throw master::SimulationError("dyno: the cell run reached its stop time " + std::to_string(exe_->stop_time()) +
                                  " s (internal limit)");
  exe_->step();
  if (!clamped_->empty())
    throw master::SimulationError("dyno: at t = " + std::to_string(exe_->time()) + " s: " + *clamped_ +
                                  " (the emissions model left its valid range)");
}

const std::vector<double>& CellRun::values() {
  for (std::size_t i = 0; i < idx_.size(); ++i) values_[i] = exe_->value(idx_[i]);
  return values_;
}

void CellRun::finish() { exe_->finish(); }

}  // namespace dieselmpc::dyno
