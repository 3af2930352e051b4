// A sweep spec (docs/sweep.md): a versioned, human-editable text file naming the base system and tuning,
// the swept parameters and how they are sampled (grid, list, or a seeded Latin hypercube), the
// scenarios, repeat seeds, the paper's reference tunings to run beside the sweep, the KPIs to keep and
// the Pareto objectives and constraint. It expands into a list of independent runs with stable ids.
//
//   dieselmpc-sweep 1                      <- first non-comment line: format and version
//   # comment
//   system = ../systems/closed_loop.ssd    <- paths relative to the spec file's folder
//   tuning = ../hierarchicalmpc/empc_d.ssv <- the fixed part: an SSP parameter file for the controller
//   scenarios = step_ramp, whtc
//   duration_s = 40                        <- optional: this long after each warm-up
//   design = lhs                           <- grid | list | lhs
//   samples = 12                           <- lhs only
//   design_seed = 1                        <- lhs only
//   param mpc.alpha = range 0.0005 0.004   <- lhs: range LO HI [log]
//   param mpc.zeta = range 1 30 log
//   param mpc.soot_max = list 3 5 7        <- grid / list: list V1 V2 ... | linspace LO HI N | logspace LO HI N
//   param plant.parameter_file = files nominal.txt hot.txt   <- grid / list: file-valued (plant variation)
//   seeds = 1, 2                           <- optional repeat seeds, each a run ...
//   seed_parameter = physics.noise_seed    <- ... with this integer parameter set to the seed
//   references = baseline, empc_a, empc_b, empc_c, empc_d   <- optional
//   reference_dir = ../hierarchicalmpc     <- where <reference>.ssv are (default: the tuning's folder)
//   outputs = all                          <- or a list of KPI names (kpi/named.hpp)
//   pareto = cumulative_NOx_ppm_s, average_soot_pct   <- x, y: both minimised
//   constraint = torque_deficit_rms_Nm <= 25          <- optional; see collect.hpp
//
// Every error names the spec file and line.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace dieselmpc::sweep {

class SweepError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kSpecVersion = 1;

enum class Design { Grid, List, LatinHypercube };

struct SweptParameter {
  std::string name;                 // dotted: component.variable
  std::vector<double> levels;       // grid / list (for `files`: the indices 0, 1, ... into texts)
  std::vector<std::string> texts;   // `files`: the values as set (absolute paths)
  double lo = 0, hi = 0;            // lhs range
  bool log_scale = false;           // lhs: sample log(value) uniformly
  std::string origin;               // "spec.sweep:12"
};

struct Constraint {
  std::string kpi;
  double max = 0;  // feasible when kpi <= max
  std::string origin;
};

struct Spec {
  std::filesystem::path file;       // the spec itself (absolute)
  std::string text;                 // as read (hashed into the manifest)
  std::filesystem::path system;
  std::filesystem::path tuning;
  std::vector<std::string> scenarios;        // file keys: step_ramp, whtc, ftp
  std::optional<double> duration_s;
  Design design = Design::Grid;
  std::size_t samples = 0;                   // lhs
  std::uint64_t design_seed = 1;             // lhs
  std::vector<SweptParameter> parameters;
  std::vector<std::int64_t> seeds;           // empty: one run per point, no seed parameter set
  std::string seed_parameter;
  std::vector<std::string> references;       // tuning file keys
  std::filesystem::path reference_dir;
  std::vector<std::string> outputs;          // empty: all
  std::string pareto_x = "cumulative_NOx_ppm_s", pareto_y = "average_soot_pct";
  std::optional<Constraint> constraint;
  bool keep_series = false;                  // keep every run's time-series CSV (large)
};

// Reads and checks a spec (syntax, ranges, duplicates); names file and line in every error.
Spec load_spec(const std::filesystem::path& file);
Spec parse_spec(const std::string& text, const std::filesystem::path& file);

struct RunPoint {
  std::string id;                    // stable: the same spec gives the same ids (docs/sweep.md)
  std::string scenario;              // file key
  std::optional<std::int64_t> seed;
  std::string tuning;                // "sweep" or a reference's file key
  std::size_t point = 0;             // design point index (references: 0)
  std::vector<std::pair<std::string, std::string>> values;  // swept parameter values as set (empty for references)
};

// The design points (one value per swept parameter, in spec order), before scenarios and seeds.
std::vector<std::vector<double>> design_points(const Spec& spec);

// Every run of the sweep: design points x scenarios x seeds, then references x scenarios x seeds.
std::vector<RunPoint> expand(const Spec& spec);

// Shortest text that reads back to the same double (what a parameter value is set to).
std::string value_text(double v);

}  // namespace dieselmpc::sweep
