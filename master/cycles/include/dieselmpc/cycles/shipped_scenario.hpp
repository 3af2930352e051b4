// The three scenarios of the paper (step/ramp case, WHTC, FTP) made from the shipped files: the cycle
// tables in cycles/ and the calibration's full-load curve and torque<->fuel map. One place for what
// `dieselmpc cycle` writes and what `dieselmpc paper` runs in-process. Link dmpc_cycles.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "dieselmpc/cycles/denormalize.hpp"
#include "dieselmpc/cycles/scenario.hpp"

namespace dieselmpc::cycles {

enum class ShippedScenario { StepRamp, Whtc, Ftp };

// "step-ramp" (also "step_ramp"), "whtc", "ftp"; throws std::invalid_argument naming the accepted names.
ShippedScenario parse_shipped_scenario(std::string_view name);
std::string_view file_key(ShippedScenario s);  // "step_ramp", "whtc", "ftp" (file names)

struct ShippedScenarioOptions {
  std::filesystem::path calibration_dir;  // full_load_curve.csv, torque_fuel_map.csv
  double idle_rpm = 600.0;                // n_idle = f_nidle
  double step_s = kDefaultStep;
  double warmup_s = -1;                   // < 0: the paper's (100 s cycles, 30 s step/ramp)
  WhtcMotoring whtc_motoring = WhtcMotoring::MotoringCurve;
  std::filesystem::path file;             // the cycle / step-ramp table; empty: the shipped one in cycles/
};

// Errors name the file (and line) that is wrong: csv::CsvError or std::runtime_error.
Scenario make_shipped_scenario(ShippedScenario which, const ShippedScenarioOptions& options);

}  // namespace dieselmpc::cycles
