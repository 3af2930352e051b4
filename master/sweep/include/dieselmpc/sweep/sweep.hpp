// A sweep ready to run: the spec, its runs, the paper step's plan (the system loaded once, the
// scenarios' inputs) and the fingerprints that tie results to this spec and this binary.
//
// Every run goes through paper::run_one, the in-process path of `dieselmpc paper`: the system's own
// bindings, then the base tuning (or a reference tuning) on the controller, then the swept values, then
// the seed parameter. Every name and value is checked against the system before anything runs.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/kpi/named.hpp"
#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/run.hpp"
#include "dieselmpc/sweep/spec.hpp"

namespace dieselmpc::sweep {

struct PrepareOptions {
  std::optional<std::filesystem::path> fmu_dir;  // FMU sources looked up here first
  std::filesystem::path calibration_dir;         // for the cycles' denormalization
  std::filesystem::path binary;                  // the dieselmpc executable (hashed; SLURM tasks run it)
  paper::LoopNames names;
};

struct Sweep {
  Spec spec;
  PrepareOptions options;
  paper::StudyPlan plan;
  std::vector<RunPoint> runs;
  std::vector<std::string> outputs;   // KPI names kept per run (spec `outputs`, or all)
  std::string spec_hash;              // spec text, tuning files, system file, scenario inputs
  std::string binary_hash;            // the dieselmpc binary and every FMU it loads
  std::vector<std::pair<std::string, std::string>> parameters(const RunPoint& r) const;  // in the order set
  const RunPoint* find(const std::string& id) const;

private:
  friend Sweep prepare(Spec, PrepareOptions);
  std::vector<std::pair<std::string, std::string>> base_;
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> references_;
};

// Loads the system, the tunings and the scenarios and checks every parameter. Throws SweepError (or the
// paper step's PaperError) naming file and line.
Sweep prepare(Spec spec, PrepareOptions options);

// Every KPI of one run by name (kpi/named.hpp), in a fixed order: the loop's emissions model, the
// physics model's second opinion (physics_*), the airpath tracking errors, the drive KPIs (torque deficit).
std::vector<kpi::NamedValue> named_kpis(const study::RunResult& r);
// The names named_kpis gives for a plan (with or without the physics model and the drive KPIs).
std::vector<std::string> kpi_names(bool has_physics, bool has_drive);

study::Scenario scenario_of(const std::string& file_key);

}  // namespace dieselmpc::sweep
