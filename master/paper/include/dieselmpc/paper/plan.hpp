// The paper study's plan (Sec. 4 of the paper): which scenarios and tunings, which system file and FMUs,
// and the closed loop's component names. A StudyPlan is checked before anything runs, so an unknown
// tuning, a missing .ssv or FMU, or a system without the signals the study reads is an error naming the
// file (and line) up front — not a failure an hour into the study.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "dieselmpc/cycles/scenario.hpp"
#include "dieselmpc/paper/fmu_resources.hpp"
#include "dieselmpc/paper/paper_results.hpp"
#include "dieselmpc/system/system.hpp"

namespace dieselmpc::paper {

class PaperError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// The closed loop's components as named in the system file (resources/systems/closed_loop.ssd).
struct LoopNames {
  std::string plant = "plant";          // p_im, chi_egr, w_inj_used
  std::string emissions = "nn";         // NOx, soot: the loop's emissions model (the tables)
  std::string physics = "physics";      // NOx, soot: second opinion; optional in the system
  std::string controller = "mpc";       // the tuning is bound here; targets and fuel command
};

struct StudyOptions {
  std::filesystem::path out_dir = "out";
  std::vector<study::Scenario> scenarios{study::Scenario::StepRamp, study::Scenario::Whtc, study::Scenario::Ftp};
  std::vector<study::Tuning> tunings{study::kTunings, study::kTunings + 5};
  unsigned jobs = 0;                       // parallel runs; 0 = the machine's cores
  std::optional<double> duration_s;        // shortened study: this long after each warm-up
  std::filesystem::path system_file;       // .ssd
  std::optional<std::filesystem::path> fmu_dir;  // FMU sources looked up here first
  std::filesystem::path tuning_dir;        // <tuning>.ssv: baseline.ssv, empc_a.ssv, ...
  std::filesystem::path calibration_dir;   // full-load curve and torque<->fuel map (denormalization)
  // The source tree's resources folder the FMUs' packed resources are compared with (report.md "FMU resources");
  // empty: listed, not compared.
  std::filesystem::path resources_dir;
  std::filesystem::path step_ramp_file;    // the step/ramp case; empty: the shipped cycles/step_ramp.csv
  LoopNames names;
  // "component.variable=value" (paper --param): a start value or parameter of any component, set after the
  // .ssd's bindings and after each run's tuning (so it wins over both); parsed by master::build_system.
  std::vector<std::string> params;
  std::uint64_t record_every = 1;          // time-series CSV: one communication point in N
  bool figures = true;
  // Steady-state tracking: the target must have stayed inside this band for steady_min_s.
  double steady_band_p_im_kPa = 1.0, steady_band_chi_egr_pct = 0.5, steady_min_s = 5.0;
};

// "step_ramp,whtc,ftp" / "baseline,empc_a,...": throws PaperError naming the unknown entry and the
// accepted names; duplicates are refused.
std::vector<study::Scenario> parse_scenarios(std::string_view list);
std::vector<study::Tuning> parse_tunings(std::string_view list);
std::string_view file_key(study::Scenario s);  // "step_ramp", "ftp", "whtc"
std::string_view file_key(study::Tuning t);    // "baseline", "empc_a", ...

struct TuningFile {
  study::Tuning tuning;
  std::filesystem::path file;
  std::vector<master::ParameterValue> values;  // as written in the .ssv, names without the component
};

struct ScenarioInputs {
  study::Scenario scenario;
  cycles::Scenario inputs;  // exogenous inputs over the whole scenario
  double stop_s;            // end of the run: the scenario's end, or warm-up + duration
};

// What every run shares: the system (loaded once, read-only, shared by the runs' threads), the tunings
// and the scenarios' inputs.
struct StudyPlan {
  StudyOptions options;
  std::unique_ptr<master::System> system;
  double step_s = 0;
  bool has_physics = false;
  bool has_drive = false;  // the plant's torque M_e is recorded and every scenario has a reference torque
  std::vector<TuningFile> tunings;
  // options.params as the system resolved them ("component.variable", value), set again after each tuning.
  std::vector<std::pair<std::string, std::string>> param_overrides;
  std::vector<ScenarioInputs> scenarios;
  std::vector<std::string> recorded;  // the time-series CSV's columns (after time)
  ResourceProvenance fmu_resources;   // what the loaded FMU files carry in resources/, against options.resources_dir
  const TuningFile& tuning(study::Tuning t) const;
  const ScenarioInputs& scenario(study::Scenario s) const;
};

// Loads and checks everything. The controller component's own parameter bindings in the .ssd are
// replaced by each run's tuning (applied per run after the system's bindings, so the tuning wins).
StudyPlan make_plan(StudyOptions options);

}  // namespace dieselmpc::paper
