// `dieselmpc identify`: the LPV tables at the calibration grid (GridConfig), optionally validated on the WHTC.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "identify/grid_identify.hpp"

namespace dieselmpc::identify {

// Loads the baseline from a calibration folder (baseline_calibration.csv, master/calibrate/tables.hpp) when it
// exists; otherwise the provisional baseline. `speeds`/`fuels`, when
// non-empty, replace the grid (positions interpolated bilinearly from the calibration, clamped).
Baseline load_baseline(const std::string& calibration_dir, const std::vector<double>& speeds,
                       const std::vector<double>& fuels, bool force_provisional);

// Defaults of the command: the FMUs of the build tree.
std::string default_plant_fmu();
std::string default_emissions_fmu();
std::string default_controller_fmu();     // the validation's closed loop
std::string default_controller_tuning();  // its baseline tuning (empc_enabled = false)
std::string default_calibration_dir();
std::string default_table_path();

struct IdentifyOptions {
  GridConfig grid = default_grid();         // system (FMUs, mappings, parameters), excitation, fit, threads, points
  std::string calibration_dir = default_calibration_dir();
  bool provisional = false;                 // ignore the calibration
  std::vector<double> speeds, fuels;        // replace the grid's axes (empty: the calibration's)
  std::string out = default_table_path();   // the table file
  bool quiet = false;
  // Validation on the WHTC (paper Fig. 8).
  bool validate = false, validate_only = false, open_loop = false;
  std::string controller = default_controller_fmu(), tuning = default_controller_tuning();
  std::string plot, trace;                  // plot empty: <out folder>/whtc_validation.png
  double warmup_s = 20;
  std::string command_line = "dieselmpc identify";  // written into the table file
  static GridConfig default_grid();         // the build's plant and emissions FMUs
};

// Exit status 0 when every point was identified (flags are reported, not errors), 1 when any failed;
// refused options are thrown as UsageError.
int run(const IdentifyOptions& options);

// The option values' grammar: "a,b,c" increasing ("--grid-speeds '...': not a number list") and
// "i:j,i:j" grid indices; a mistake is a UsageError naming the option.
std::vector<double> parse_axis(const std::string& option, const std::string& text);
std::vector<std::pair<int, int>> parse_points(const std::string& option, const std::string& text);

}  // namespace dieselmpc::identify
