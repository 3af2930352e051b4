// `dieselmpc calibrate`: full-load curve, torque<->fuel map and baseline EGR/VGT calibration from the plant
// at steady state, written as the three tables (tables.hpp) into a folder. docs/calibration.md.
#pragma once

#include <string>
#include <vector>

#include "calibrate/calibration.hpp"

namespace dieselmpc::calibrate {

struct CalibrateOptions {
  CalibrateOptions();  // the shipped inputs, grids, limits and objective
  std::string out_dir = "resources/calibration";
  std::string parameters_file, fuel_maps_file, smoke_limiter_file;  // the source tree's resources/dieselairpath
  std::vector<double> curve_speeds_rpm, map_fuels_mg;
  FullLoadSettings full_load;   // limits (its speeds are curve_speeds_rpm)
  BaselineSettings baseline;    // grid and objective
  unsigned threads = 2;
  bool quiet = false;
  std::string command_line = "dieselmpc calibrate";  // written into the tables' headers
};

// Exit status 0, or 1 on a calibration or file error (the message names the operating point or
// file:line, on stderr); refused options are thrown as UsageError.
int run(const CalibrateOptions& options);

// The option values' grammar: a finite number, and a grid "a,b,c" or "first:step:last" (mixed, strictly
// increasing, at least 2 values); a mistake is a UsageError naming the option.
double parse_number(const std::string& option, const std::string& text);
std::vector<double> parse_grid(const std::string& option, const std::string& text);

}  // namespace dieselmpc::calibrate
