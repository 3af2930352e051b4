// `dieselmpc retarget`: the whole pipeline on another plant FMU, into one folder (docs/retarget.md).
//   1. the plant FMU copied into DIR/plant/;
//   2. calibrate through FMI (master/calibrate, FmiPlant)            -> DIR/calibration/
//   3. unless keep_nn: dyno on the test cell with the plant swapped  -> DIR/systems/test_cell.ssd, DIR/dyno/
//      and train the NN on those datasets (the FMU's 10 inputs kept)  -> DIR/nn/
//   4. identify the LPV models on the plant + the loop's NN           -> DIR/lpv/lpv_tables.txt
//   5. the tunings (the shipped five, bound to DIR's LPV table and targets; engine-relative quantities
//      rescaled by stated rules)                                      -> DIR/tunings/*.ssv
//   6. the step/ramp case at the same relative operating point        -> DIR/cycles/step_ramp.csv
//   7. the ready closed loop (resources/systems/closed_loop.ssd with the plant swapped; the physics second
//      opinion left out on another engine, kept on DieselAirpath)     -> DIR/closed_loop.ssd
//   8. what was done, the rules and the command that runs the study   -> DIR/retarget.md
// Every file the system, the tunings and the NN binding name is inside DIR, by a relative path (SSP sources,
// "file:" parameter values), so DIR can move as a whole. Nothing is written outside DIR.
#pragma once

#include <filesystem>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace dieselmpc::retarget {

struct RetargetOptions {
  std::filesystem::path plant_fmu;      // the new plant (FMI 2.0 Co-Simulation, DieselAirpath's interface)
  std::filesystem::path out_dir;        // DIR (created; existing files of the same names are replaced)
  bool keep_nn = false;                 // keep the shipped NN weights: no dyno, no training
  std::filesystem::path fmu_dir;        // the project's FMUs (NN, controller, physics); empty: the build's
  std::vector<std::pair<std::string, std::string>> plant_parameters;  // NAME=VALUE on the plant FMU, every step
  // The engine limits of the calibration (calibrate --lambda-min/--p-em-max/--n-t-max); NaN: calibrate's
  // defaults, which are DieselAirpath's (a plant FMU does not declare them).
  double lambda_min = std::numeric_limits<double>::quiet_NaN();
  double p_em_max_kPa = std::numeric_limits<double>::quiet_NaN();
  double n_t_max_rpm = std::numeric_limits<double>::quiet_NaN();
  // A shortened run (tests, a first look): a 5-speed x 4-fuel calibration grid plus the cycles' idle speed and a
  // two light-load fuels (6 x 6, so 36 identification points), 11 full-load speeds, short identification records and holds, a 60-point dyno and a 300 s transient.
  bool coarse = false;
  std::size_t epochs = 0;               // NN training epochs; 0: the train command's default (TrainCommandOptions)
  unsigned threads = 2;
  bool quiet = false;
  std::string command_line = "dieselmpc retarget";
};

// Exit status 0 when every step succeeded, 1 when one failed (the message names the step; what was written
// so far stays in DIR); refused options are thrown as UsageError.
int run(const RetargetOptions& options);

// The rules, exposed for the tests.
// The step/ramp case at the same relative operating point: speeds at the same fraction of the speed range,
// fuels at the same fraction of the full-load fuel at that speed (from the shipped case on the shipped
// calibration to the new calibration). Returns the CSV text.
std::string retarget_step_ramp(const std::filesystem::path& shipped_case, const std::filesystem::path& shipped_calibration,
                               const std::filesystem::path& new_calibration);
// The ratio of the mean steady soot [%] over the new LPV table's grid points to the shipped table's at the
// same relative positions (fraction of the speed range, fraction of the largest grid fuel): the soot limit of
// the tunings is the shipped one times this ratio.
double soot_level_ratio(const std::filesystem::path& new_lpv, const std::filesystem::path& shipped_lpv);

}  // namespace dieselmpc::retarget
