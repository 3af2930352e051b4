// The study's tables, from per-run KPI results (scenario x tuning):
//  - the paper's Tables 2-5: each KPI's % change against the scenario's baseline run, with the
//    paper's reported change beside it and whether our direction (up/down) agrees with the paper's;
//  - a per-run table: the absolute KPIs, the soot-limit violation time and the airpath tracking error
//    (RMS, steady state) of p_im and chi_egr;
//  - the physics emissions model's second opinion on the same runs, when the runs carry it.
// Each as Markdown (for people and the README) and as a numeric csv::Table (read back with dmpc_csv;
// scenario and tuning appear as codes explained in the file's comment lines).
#pragma once

#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/kpi/idle.hpp"
#include "dieselmpc/kpi/kpi.hpp"
#include "dieselmpc/paper/paper_results.hpp"

namespace dieselmpc::study {

class StudyError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct RunResult {
  Scenario scenario;
  Tuning tuning;
  kpi::EmissionsKpi emissions;                // from the loop's emissions model (EmissionsNN)
  std::optional<kpi::EmissionsKpi> physics;   // EmissionsPhysics on the same closed loop (second opinion)
  std::optional<kpi::TrackingKpi> p_im_kPa;   // actual vs EMPC-adjusted target
  std::optional<kpi::TrackingKpi> chi_egr_pct;
  std::optional<kpi::DriveKpi> drive;         // torque deficit against the scenario's reference, smoke limiter time
  std::optional<kpi::IdleOscillationKpi> idle_egr;  // cycles: the EGR command's sustained oscillation at idle
};

double metric_value(const kpi::EmissionsKpi& k, Metric m);

// +1 (up), -1 (down), 0 (no change) for a % change.
int direction(double change_pct);

enum class Agreement {
  Reference,    // the baseline row
  Agrees,       // our change has the paper's sign
  Disagrees,
  NotReported,  // the paper has no value for this cell (EMPC-A on the cycles)
  NoRun,        // the cell's run is not in the results
};
std::string_view name(Agreement a);  // "reference", "yes", "no", "not reported", "no run"

struct Cell {
  Scenario scenario;
  Tuning tuning;
  Metric metric;
  double value;       // our KPI (NaN: no run)
  double baseline;    // the scenario's baseline KPI
  double change_pct;  // 100 (value - baseline) / |baseline|; 0 in the baseline row; NaN: no run
  std::optional<PaperValue> paper;
  Agreement agreement;
};

struct PaperTable {
  int number;  // 2..5, as in the paper
  std::string caption;
  std::vector<Tuning> tunings;       // rows: the baseline, then every EMPC tuning with a run
  std::vector<Metric> metrics;       // two per table, as in the paper
  std::vector<Scenario> scenarios;   // those of the table's scenarios that have runs
  std::vector<Cell> cells;           // row-major: tuning, then metric, then scenario
  const Cell& at(Tuning t, Metric m, Scenario s) const;
};

// Table 2 (step/ramp NOx), 3 (step/ramp soot), 4 (cycles NOx), 5 (cycles soot). Throws StudyError
// when none of the table's scenarios has a run, when a scenario with runs lacks its baseline, when a
// (scenario, tuning) appears twice, or when a baseline KPI is 0 (no % change).
PaperTable paper_table(int number, std::span<const RunResult> runs);
// Every table that has runs, in number order.
std::vector<PaperTable> paper_tables(std::span<const RunResult> runs);

std::string to_markdown(const PaperTable& table);
csv::Table to_csv(const PaperTable& table);

std::string runs_markdown(std::span<const RunResult> runs);
csv::Table runs_csv(std::span<const RunResult> runs);

// Physics model's KPIs and their % change against the physics baseline of the same scenario, and
// whether each change has the direction of the NN's change. Throws StudyError when no run carries
// physics KPIs or a run with physics has no baseline with physics.
std::string physics_markdown(std::span<const RunResult> runs);
csv::Table physics_csv(std::span<const RunResult> runs);

// The comment lines written at the top of every CSV: what the codes mean.
std::vector<std::string> csv_legend();

// Writes tables.md (Tables 2-5, the per-run table, the physics table when available, and issue 12 item 5's
// targets, targets.hpp) and table<N>.csv, runs.csv, physics.csv, targets.csv into `dir` (created). Returns the files written.
std::vector<std::filesystem::path> write_tables(const std::filesystem::path& dir, std::span<const RunResult> runs);

}  // namespace dieselmpc::study
