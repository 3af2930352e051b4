// `dieselmpc dyno`: the virtual test cell's two datasets (steady state, transient) into a folder.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/dyno/procedures.hpp"

namespace dieselmpc::dyno {

// The source tree's test-cell system and calibration, the build's FMUs.
std::filesystem::path default_system_file();
std::filesystem::path default_fmu_dir();
std::filesystem::path default_calibration_dir();
std::filesystem::path default_closed_loop_system_file();
std::filesystem::path default_tuning_dir();

struct DynoOptions {
  std::filesystem::path out = "resources/dyno";
  unsigned long long seed = 1;
  unsigned long long points = 306;          // steady-state points
  unsigned long long threads = 2;           // steady-state sites in parallel
  double duration_s = 1200;                 // transient
  // Closed-loop segments appended to the transient set: per tuning (each .ssv of tuning_dir, name order) a drive
  // program of this length with the controller in the loop (0: none).
  double closed_loop_s = 0;
  // The closed-loop segments' drive program (docs/dyno.md): the band of its start speed and speed-ramp targets
  // (0: the envelope's lowest / highest speed) and its share of idle events (TransientOptions::idle_share).
  double closed_loop_speed_min_rpm = 0, closed_loop_speed_max_rpm = 0;
  double closed_loop_idle_share = TransientOptions{}.idle_share;
  // Share of the transient program's tip-ins and tip-outs that step the actuators with the fuel
  // (TransientOptions::coupled_step_share; 0 gives the program before issue 12's coupled load steps).
  double coupled_step_share = TransientOptions{}.coupled_step_share;
  std::filesystem::path closed_loop_system_file = default_closed_loop_system_file();
  std::filesystem::path tuning_dir = default_tuning_dir();
  std::string only;                         // "", steady or transient
  std::filesystem::path system_file = default_system_file();
  std::filesystem::path fmu_dir = default_fmu_dir();
  std::filesystem::path calibration_dir = default_calibration_dir();
  bool calibration_given = false;           // --calibration: its tables must exist
  std::vector<std::string> params;          // comp.var=V
  bool provisional_baseline = false;
  SteadyStateSettings steady;               // ramp, settle, average (threads from `threads`)
  bool noise = true, align = true, truth = false, quiet = false;
  std::string command_line = "dieselmpc dyno";  // written into the files' headers
};

// Exit status 0, or 1 when a point or the transient failed (the files keep what was computed); refused
// options are thrown as UsageError.
int run(const DynoOptions& options);

}  // namespace dieselmpc::dyno
