// `dieselmpc calibrate`: full-load curve, torque<->fuel map and baseline EGR/VGT calibration from the plant
// at steady state, written as the three tables (tables.hpp) into a folder. docs/calibration.md.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/calibrate/calibration.hpp"
#include "dieselmpc/calibrate/fmi_plant.hpp"

namespace dieselmpc::calibrate {

struct CalibrateOptions {
  CalibrateOptions();  // the shipped inputs, grids, limits and objective
  std::string out_dir = "resources/calibration";
  std::string parameters_file, fuel_maps_file, smoke_limiter_file;  // the source tree's resources/dieselairpath
  // A plant FMU instead of the DieselAirpath library (through master/import; fmi_plant.hpp): the grids, the fuel
  // limit and the actuator ranges not given explicitly (`given`) follow the plant's input ranges.
  std::string plant_fmu;
  std::vector<std::pair<std::string, std::string>> plant_parameters;  // NAME=VALUE on the plant FMU
  FmiPlantOptions plant_options;                                      // settling (parameters: plant_parameters)
  struct Given {
    bool curve_speeds = false, grid_speeds = false, grid_fuels = false, map_fuels = false, fuel_max = false;
    bool egr_max = false, vgt_range = false;
  } given;  // set by the command line: an explicit value is kept as it is on a plant FMU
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
// The defaults of `options` adapted to a plant's input ranges where not `given`: the shipped grids are
// DieselAirpath's 500..2000 rpm, 1..250 mg; on another range they keep their relative positions (speeds rounded
// to 1 rpm), and the actuator search ranges are clipped to the plant's. Identity on DieselAirpath's ranges.
void adapt_to_plant(CalibrateOptions& options, const FmiPlant& plant);
std::vector<double> parse_grid(const std::string& option, const std::string& text);

}  // namespace dieselmpc::calibrate
