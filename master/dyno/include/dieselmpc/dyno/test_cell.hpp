// The test cell as a co-simulation: the system file (default resources/dyno/test_cell.ssd: the plant FMU on
// the dynamometer and the emissions FMU) loaded through the master, and one run of it (an Execution) whose
// four system inputs follow a command the dyno procedure changes between communication steps.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/dyno/design.hpp"
#include "dieselmpc/system/system.hpp"

namespace dieselmpc::dyno {

struct CellConfig {
  std::filesystem::path system_file;       // .ssd
  std::filesystem::path fmu_dir;           // where component sources are looked up when not next to the .ssd
  std::vector<std::string> params;         // "comp.var=value", after the file's bindings
  double step_s = 0.01;                    // communication step
};

class TestCell {
public:
  explicit TestCell(const CellConfig& cfg);
  const master::System& system() const { return sys_; }
  const CellConfig& config() const { return cfg_; }
  // "plant=/path/DieselAirpath.fmu (guid {...}), cell=..." for the file headers.
  std::string describe() const;
  // The cell commands EGR and VGT (system inputs u_egr, u_vgt); false: a controller in the system sets them
  // (resources/dyno/test_cell_closed_loop.ssd) and the commands' positions are not used.
  bool actuator_commands() const { return actuator_commands_; }

private:
  CellConfig cfg_;
  master::System sys_;
  bool actuator_commands_ = true;
};

// One Execution of the cell. The system inputs N_e, w_inj (and u_egr, u_vgt when the cell commands them) read
// command() at every step.
class CellRun {
public:
  // `signals`: "comp.var" names to read after each step (the channels' and analysers' sources); `parameters`:
  // "comp.var" values set before initialisation (a controller's tuning).
  CellRun(const TestCell& cell, const Command& initial, double stop_s, const std::vector<std::string>& signals,
          const std::vector<std::pair<std::string, std::string>>& parameters = {});
  Command& command() { return *cmd_; }
  void step();  // one communication step; throws master::SimulationError/StepError (or others) on failure
  double time() const { return exe_->time(); }
  std::uint64_t steps() const { return exe_->steps_done(); }
  // Values of the signals given to the constructor, in that order, at time().
  const std::vector<double>& values();
  void finish();

private:
  std::shared_ptr<Command> cmd_;
  std::unique_ptr<master::Execution> exe_;
  std::vector<std::size_t> idx_;
  std::vector<double> values_;
  std::uint64_t n_total_ = 0;
  std::shared_ptr<std::string> clamped_ = std::make_shared<std::string>();  // the first clamped emissions input
}; 

}  // namespace dieselmpc::dyno
