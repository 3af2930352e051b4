// `dieselmpc identify`: parses the command line into a GridConfig (+ validation settings), runs, writes.
#pragma once

#include <string>
#include <vector>

#include "identify/grid_identify.hpp"

namespace dieselmpc::identify {

// Loads the baseline from a calibration folder (baseline_calibration.csv, master/calibrate/tables.hpp) when it
// exists and the calibration library is built; otherwise the provisional baseline. `speeds`/`fuels`, when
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

}  // namespace dieselmpc::identify
