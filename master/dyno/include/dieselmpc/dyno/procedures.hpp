// The two test procedures of the virtual test cell (docs/dyno.md) on a TestCell:
//  - steady state: each site is one run of the cell; at each of its points the commands ramp to the new
//    values, the cell waits until every monitored channel is stable (drift over a window below a limit),
//    then averages the measured channels over the averaging time, as a test-cell automation system does;
//  - transient: the program's commands at every communication step, the channels sampled at 10 Hz.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/dyno/design.hpp"
#include "dieselmpc/dyno/sensors.hpp"
#include "dieselmpc/dyno/test_cell.hpp"

namespace dieselmpc::dyno {

struct SteadyStateSettings {
  double ramp_s = 3;           // command ramp from the previous point
  double settle_min_s = 15;    // after the ramp, before the first stability check
  double settle_max_s = 300;   // not stable by then: the point fails (a low-speed, high-load point with the EGR
                               // open settles in 137 s: the turbocharger at little exhaust energy)
  double stability_window_s = 5;   // drift measured over this window (10 Hz samples of the clean readings)
  double stability_rel = 0.002;    // allowed drift over the window: rel * |mean| + abs (per channel, below)
  double average_s = 30;       // averaging window
  double sample_hz = 10;       // acquisition rate of the averaging and the stability check
  unsigned threads = 2;
};

// Stability channels and their absolute drift floors.
struct StabilityChannel {
  std::string column;  // a channel column, "NOx" or "soot"
  double abs;          // in the column's unit
};
std::vector<StabilityChannel> stability_channels();

struct SteadyResult {
  SteadyPoint point;
  std::vector<double> mean;        // measured, averaged (MeasurementChain order)
  std::vector<double> sd;          // standard deviation of the measured samples
  std::vector<double> clean_mean;  // without noise
  double settle_s = 0;             // time from the end of the ramp to stability
  double stability = 0;            // max over channels of drift / allowed drift at the start of averaging (<= 1)
  std::string worst_channel;       // the channel that set `stability`
};

struct SteadyFailure {
  SteadyPoint point;
  std::string message;
};

struct SteadyOutcome {
  std::vector<SteadyResult> results;    // ordered by point index
  std::vector<SteadyFailure> failures;  // ordered by point index
  double wall_s = 0;
};

// Runs the points (grouped by site; sites in parallel on `threads`). A failing point is recorded with its
// label and message and its site continues from the next point in a fresh run, so nothing computed is lost.
// `progress` (optional) is called after each point, from the worker threads (serialised).
SteadyOutcome run_steady_state(const TestCell& cell, const std::vector<SteadyPoint>& points,
                               const SensorSettings& sensors, const SteadyStateSettings& s, std::uint64_t seed,
                               const std::function<void(const std::string&)>& progress = {});

struct TransientSettings {
  double sample_hz = 10;
  double stop_s = 0;  // > 0: stop there (the first part of the program, same numbers); 0: the whole program
  // Readings time-aligned by alignment_shifts (the cell runs on past the end by the largest shift, holding
  // the program's last command, so every exported sample has its aligned readings). false: as read.
  bool time_align = true;
  // Added to the samples' times (a segment appended to an earlier one in the same file).
  double time_offset_s = 0;
  // "comp.var" values set before the run (the tuning of a controller in the cell).
  std::vector<std::pair<std::string, std::string>> parameters;
};

// One sample row of the transient set.
struct TransientSample {
  double t_s;
  Command cmd;
  Reading reading;
  std::vector<double> raw;  // the sources at t before the instruments (chain_sources order)
};

// Runs the program; each sample goes to `sink` as soon as its (aligned) readings exist, so a file keeps what
// was computed up to a few samples before a failure.
// Throws std::runtime_error naming the time and the running event when the co-simulation fails.
void run_transient(const TestCell& cell, const TransientProgram& program, const SensorSettings& sensors,
                   const TransientSettings& s, std::uint64_t seed, const std::function<void(const TransientSample&)>& sink);

// The closed-loop segments of the transient set (docs/dyno.md): one per controller tuning (each .ssv of
// `tuning_dir`, in name order), a drive program of `segment_s` without actuator moves, seeded from `seed` (its
// own program and noise streams), its samples from `start_s` on: right after the open-loop program's
// `open_loop_s` and the previous segment, one sample period apart. Throws std::runtime_error when the folder
// holds no tuning.
struct ClosedLoopSegment {
  std::string tuning;                                           // the .ssv's stem, e.g. "empc_b"
  std::vector<std::pair<std::string, std::string>> parameters;  // "mpc.<name>" = value
  TransientOptions options;
  std::uint64_t noise_seed = 0;
  double start_s = 0;
};
std::vector<ClosedLoopSegment> closed_loop_segments(const std::filesystem::path& tuning_dir, std::uint64_t seed,
                                                    double open_loop_s, double segment_s, double sample_hz = 10);

// The signals read from the cell: channel sources, then NOx [ppm], soot [mg/m3], opacity [%] (cylinder-out).
std::vector<std::string> chain_sources(const SensorSettings& s);

}  // namespace dieselmpc::dyno
