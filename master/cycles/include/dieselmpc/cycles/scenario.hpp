// Scenarios: what drives a system over time — engine speed, fuel demand and reference torque on the
// simulation's step, after a warm-up that holds the first operating point.
//
//  * cycle_scenario(): a denormalized cycle. Record t of the schedule sits at warm-up + t; the
//    warm-up [0, warm-up + t_first] holds the first record (both schedules start at idle, and
//    neither has a t = 0 record). Between records speed and torque demand are interpolated linearly,
//    as a test bench's set-point generator ramps its 1 Hz set-points; the fuel demand is then the
//    torque -> fuel map at each step's speed and torque (the map is not linear, so interpolating the
//    1 Hz fuel would not give the torque the bench asks for). Zero fuel where the demand is at or
//    below the closed-throttle torque, and between two motoring records.
//  * step_ramp_scenario(): the paper's Sec. 4.1 case, defined in fuel and speed breakpoints
//    (cycles/step_ramp.csv); the reference torque is the map's torque at that fuel.
// Default warm-ups are the paper's: 100 s before each cycle, 30 s before the step/ramp case.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/algorithm/exogenous.hpp"
#include "dieselmpc/cycles/denormalize.hpp"
#include "dieselmpc/cycles/engine_curves.hpp"

namespace dieselmpc::cycles {

inline constexpr double kCycleWarmup_s = 100.0;
inline constexpr double kStepRampWarmup_s = 30.0;
inline constexpr double kDefaultStep = 0.05;  // [s] a 20 Hz communication step

struct Scenario {
  std::string name;
  double warmup_s = 0;  // [0, warmup_s) is the warm-up: KPIs start at warmup_s
  double step_s = 0;
  std::vector<double> t_s;           // 0, step, 2 step, ..., end
  std::vector<double> N_e_rpm;       // speed demand
  std::vector<double> w_inj_trg_mg;  // fuel demand [mg/stroke]
  std::vector<double> M_ref_Nm;      // reference torque
  std::vector<std::uint8_t> motoring;  // 1 = zero fuel by closed throttle
  std::vector<std::string> notes;      // how it was made (written as '#' lines in the CSV)

  std::size_t size() const { return t_s.size(); }
  double end_s() const { return t_s.empty() ? 0.0 : t_s.back(); }
  // The signals as the master's exogenous inputs (Execution::set_inputs), named as in the CSV.
  std::vector<std::pair<std::string, master::TimeSeries>> as_inputs() const;
};

struct ScenarioOptions {
  double step_s = kDefaultStep;     // the simulation's communication step
  double warmup_s = kCycleWarmup_s;
};

Scenario cycle_scenario(const ReferenceCycle& cycle, const EngineCurves& engine, const FuelMap& map,
                        const ScenarioOptions& options = {});

// The step/ramp case: breakpoints of speed and fuel over time from 0 (the end of the warm-up),
// linear in between; a time written twice is a step (the second row applies from that time on).
struct StepRampCase {
  std::string source;
  std::vector<double> t_s, N_e_rpm, w_inj_mg;
  double duration_s() const { return t_s.back(); }
};

// File: '#' comments, header time_s,N_e,w_inj_trg, optional unit row s,rpm,mg/stroke, numeric rows.
// Checks (errors name file:line:column): first time 0, non-decreasing, at most two rows per time,
// speed inside [n_min, n_max], fuel >= 0, finite numbers.
StepRampCase load_step_ramp(const std::filesystem::path& file, double n_min_rpm = 500, double n_max_rpm = 2000);
StepRampCase parse_step_ramp(const std::string& text, const std::string& source, double n_min_rpm = 500,
                             double n_max_rpm = 2000);

Scenario step_ramp_scenario(const StepRampCase& sr, const FuelMap& map, ScenarioOptions options = {kDefaultStep, kStepRampWarmup_s});

// Exogenous input CSV for `dieselmpc simulate --input`: columns time [s], N_e [rpm],
// w_inj_trg [mg/stroke], M_e_ref [N.m]; the notes and `comments` as '#' lines.
void write_scenario_csv(const std::filesystem::path& file, const Scenario& s,
                        const std::vector<std::string>& comments = {});

}  // namespace dieselmpc::cycles
