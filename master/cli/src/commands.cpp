// The one table of commands. Keep the help to one line; details go in `dieselmpc <name> --help` (each
// command's file beside this one, binding its options to the step's typed options).
#include "command_line.hpp"

namespace dieselmpc::cli {

Command simulate_command(CLI::App& root);
Command check_command(CLI::App& root);
Command calibrate_command(CLI::App& root);
Command dyno_command(CLI::App& root);
Command identify_command(CLI::App& root);
Command train_command(CLI::App& root);
Command paper_command(CLI::App& root);
std::vector<Command> sweep_commands(CLI::App& root);  // sweep, sweep collect, sweep task
Command cycle_command(CLI::App& root);
Command retarget_command(CLI::App& root);

const std::vector<CommandLine>& command_lines() {
  static const std::vector<CommandLine> table{
      {"simulate", "run a system (.ssd) or a single FMU with fixed communication steps; results to CSV"},
      {"check", "check an FMI 2.0 Co-Simulation FMU as a strict importer would; non-zero exit on any problem"},
      {"calibrate", "full-load curve, torque<->fuel map and baseline EGR/VGT calibration from the plant (NLopt)"},
      {"dyno", "virtual test cell: steady-state and transient datasets (plant + emissions FMUs, sensors)"},
      {"identify", "LPV emissions and airpath models at the calibration grid from plant + emissions FMU co-simulation"},
      {"train", "the paper's NN training procedure on test-cell CSVs: weights file + error report"},
      {"paper", "the paper's study: step/ramp, WHTC, FTP x baseline, EMPC-A..D; Tables 2-5, figures, KPIs, run summary"},
      {"sweep", "tuning sweeps (grid, list, Latin hypercube) in threads or as a SLURM job array, resumable; collect: CSV + Pareto front"},
      {"cycle", "cycle/step-ramp exogenous inputs (WHTC GTR 4, FTP 40 CFR 1065) from the calibration; prints n_lo..f_ntest"},
      {"retarget", "the pipeline on another plant FMU into one folder: calibrate, dyno + train, identify, tunings, ready system"},
  };
  return table;
}

std::vector<Command> make_commands(CLI::App& root) {
  std::vector<Command> commands{simulate_command(root), check_command(root), calibrate_command(root),
                                dyno_command(root),     identify_command(root), train_command(root),
                                paper_command(root)};
  for (auto& c : sweep_commands(root)) commands.push_back(std::move(c));
  commands.push_back(cycle_command(root));
  commands.push_back(retarget_command(root));
  return commands;
}

}  // namespace dieselmpc::cli
